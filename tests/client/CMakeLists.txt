# fake_server_test.cc runs an in-process meshae.v1 server, so the suite also needs the generated stubs;
# client_test.cc checks the client's defaults against meshae::wire.
meshae_test_suite(client_test DEPS meshae::client meshae::wire meshae::proto gRPC::grpc++)
