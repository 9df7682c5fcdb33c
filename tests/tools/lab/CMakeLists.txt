# End-to-end tests of the meshae-lab binary: run it as a user would and check its output and exit codes. One
# binary per file (the slower command groups separately): meshae_lab_test, match_commands_test, ...
file(GLOB lab_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(source ${lab_tests})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE MESHAE_LAB_BINARY="$<TARGET_FILE:meshae-lab>")
  add_dependencies(${name} meshae-lab)
  gtest_discover_tests(${name} PROPERTIES LABELS "unit;cli" DISCOVERY_TIMEOUT 60)
endforeach()
