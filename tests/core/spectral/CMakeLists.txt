meshae_test_suite(spectral_test DEPS meshae::spectral meshae::data)
