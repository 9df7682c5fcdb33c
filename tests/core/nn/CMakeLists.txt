meshae_test_suite(nn_test DEPS meshae::nn meshae::fmap meshae::data meshae::mesh)
