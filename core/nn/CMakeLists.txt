meshae_core_module(nn DEPS meshae::spectral meshae::common meshae::torch)
