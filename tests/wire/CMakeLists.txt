meshae_test_suite(wire_test DEPS meshae::wire)
