meshae_core_module(mesh DEPS meshae::common Eigen3::Eigen draco::draco)
