meshae_test_suite(mesh_test DEPS meshae::mesh meshae::data)
