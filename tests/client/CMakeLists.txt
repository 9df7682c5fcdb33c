# fake_server_test.cc and back_pressure_test.cc run an in-process meshae.v1 server, so the suite also needs the
# generated stubs; client_test.cc checks the client's defaults against meshae::wire; retry_policy_test.cc needs no
# server.
meshae_test_suite(client_test DEPS meshae::client meshae::wire meshae::proto gRPC::grpc++)
