meshae_core_module(common DEPS absl::status absl::statusor absl::strings absl::str_format xxHash::xxhash spdlog::spdlog ${CMAKE_DL_LIBS})
