meshae_test_suite(fmap_test DEPS meshae::fmap meshae::data)
