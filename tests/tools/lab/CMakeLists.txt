# End-to-end tests of the meshae-lab binary: run it as a user would and check its output and exit codes.
add_executable(meshae_lab_test meshae_lab_test.cc)
target_include_directories(meshae_lab_test PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(meshae_lab_test PRIVATE nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
target_compile_definitions(meshae_lab_test PRIVATE MESHAE_LAB_BINARY="$<TARGET_FILE:meshae-lab>")
add_dependencies(meshae_lab_test meshae-lab)
gtest_discover_tests(meshae_lab_test PROPERTIES LABELS "unit;cli" DISCOVERY_TIMEOUT 60)

# match and match-eval on a small synthetic collection (separate binary: they take a few seconds each).
add_executable(match_commands_test match_commands_test.cc)
target_include_directories(match_commands_test PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(match_commands_test PRIVATE nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
target_compile_definitions(match_commands_test PRIVATE MESHAE_LAB_BINARY="$<TARGET_FILE:meshae-lab>")
add_dependencies(match_commands_test meshae-lab)
gtest_discover_tests(match_commands_test PROPERTIES LABELS "unit;cli" DISCOVERY_TIMEOUT 60)
