meshae_core_module(store DEPS meshae::model meshae::common nlohmann_json::nlohmann_json spdlog::spdlog)
