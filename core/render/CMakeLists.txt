meshae_core_module(render DEPS meshae::mesh meshae::common PNG::PNG)
