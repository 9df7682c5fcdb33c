meshae_test_suite(data_test DEPS meshae::data meshae::spectral)
