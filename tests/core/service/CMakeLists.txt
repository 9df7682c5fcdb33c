meshae_test_suite(service_test DEPS meshae::service meshae::data)
