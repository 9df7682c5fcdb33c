meshae_test_suite(render_test DEPS meshae::render meshae::mesh)
