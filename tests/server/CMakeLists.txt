meshae_test_suite(server_test DEPS meshae::server meshae::nn)
# train_parity_test.cc runs meshae-lab beside the in-process server.
target_include_directories(server_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(server_test PRIVATE MESHAE_LAB_BINARY="$<TARGET_FILE:meshae-lab>")
add_dependencies(server_test meshae-lab)
