meshae_test_suite(distributed_test DEPS meshae::distributed meshae::model)
target_compile_definitions(distributed_test PRIVATE MESHAE_RANK_PROCESS="$<TARGET_FILE:rank_process>")
# A rank of a data-parallel group as its own process, for the tests that kill one.
add_executable(rank_process rank_process.cc)
target_link_libraries(rank_process PRIVATE meshae::distributed)
add_dependencies(distributed_test rank_process)
