meshae_test_suite(model_test DEPS meshae::model meshae::service)
