# OpenMesh only in the tests: it proves that the files meshae writes are read by a widely used library.
meshae_test_suite(mesh_test DEPS meshae::mesh meshae::data OpenMeshCore)

# The Draco hostile-input corpus a second time, under AddressSanitizer (ctest -L asan). The meshae sources it
# exercises are compiled into the executable with the sanitizer; Draco stays the uninstrumented system library, whose
# allocations still go through ASan's allocator. ASAN_OPTIONS make a memory blowup a failure rather than a slow pass:
# no single allocation over 256 MiB, no more than 1 GiB resident, and a small quarantine so that freed buffers of the
# large-count entries do not count against that.
if(MESHAE_ASAN_TESTS)
  set(asan_flags -fsanitize=address -fno-omit-frame-pointer)
  add_executable(draco_corpus_asan_test
    draco_hostile_corpus_test.cc
    ${PROJECT_SOURCE_DIR}/core/mesh/draco_codec.cc
    ${PROJECT_SOURCE_DIR}/core/mesh/validation.cc
    ${PROJECT_SOURCE_DIR}/core/mesh/primitives.cc)
  target_include_directories(draco_corpus_asan_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_options(draco_corpus_asan_test PRIVATE ${asan_flags})
  target_link_options(draco_corpus_asan_test PRIVATE ${asan_flags})
  target_link_libraries(draco_corpus_asan_test PRIVATE
    draco::draco Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format
    GTest::gtest GTest::gmock GTest::gtest_main)
  add_test(NAME draco_corpus_asan COMMAND draco_corpus_asan_test)

  # The file readers' suite (hostile files, every prefix and thousands of corruptions per format) under ASan too,
  # with every meshae source it can reach compiled instrumented.
  file(GLOB asan_mesh_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/core/mesh/*.cc ${PROJECT_SOURCE_DIR}/core/common/*.cc)
  add_executable(mesh_io_asan_test mesh_io_test.cc validation_test.cc ${asan_mesh_sources})
  target_include_directories(mesh_io_asan_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_options(mesh_io_asan_test PRIVATE ${asan_flags})
  target_link_options(mesh_io_asan_test PRIVATE ${asan_flags})
  target_link_libraries(mesh_io_asan_test PRIVATE
    draco::draco Eigen3::Eigen OpenMeshCore spdlog::spdlog xxHash::xxhash absl::status absl::statusor absl::strings
    absl::str_format GTest::gtest GTest::gmock GTest::gtest_main)
  add_test(NAME mesh_io_asan COMMAND mesh_io_asan_test)
  set(asan_options max_allocation_size_mb=256 hard_rss_limit_mb=1024 quarantine_size_mb=64
                   allocator_may_return_null=0 detect_leaks=1 abort_on_error=1)
  list(JOIN asan_options ":" asan_options)
  set_tests_properties(draco_corpus_asan mesh_io_asan PROPERTIES LABELS asan TIMEOUT 300
                       ENVIRONMENT "ASAN_OPTIONS=${asan_options}")
endif()
