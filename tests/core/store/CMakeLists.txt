meshae_test_suite(store_test DEPS meshae::store)
