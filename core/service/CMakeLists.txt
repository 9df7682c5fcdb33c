meshae_core_module(service DEPS meshae::store meshae::model meshae::fmap nlohmann_json::nlohmann_json spdlog::spdlog)
