meshae_test_suite(server_test DEPS meshae::server)
