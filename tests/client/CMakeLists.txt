# fake_server_test.cc runs an in-process meshae.v1 server, so the suite also needs the generated stubs.
meshae_test_suite(client_test DEPS meshae::client meshae::proto gRPC::grpc++)
