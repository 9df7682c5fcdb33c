meshae_core_module(model DEPS meshae::nn meshae::distributed meshae::fmap meshae::data meshae::spectral meshae::mesh meshae::common nlohmann_json::nlohmann_json)
