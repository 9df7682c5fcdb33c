meshae_core_module(data DEPS meshae::mesh Qhull::qhull_r nlohmann_json::nlohmann_json)
