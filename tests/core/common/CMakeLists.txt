meshae_test_suite(common_test DEPS meshae::common)
