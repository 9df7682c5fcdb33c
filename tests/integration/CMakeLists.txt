# Integration tests on loopback (issue 4, "Tests"): Python 3 scripts that start the real meshae-server on a free
# port with a temporary store and drive it through the meshae CLI and an independent Python grpcio client.
# Needs Debian's python3-grpcio (no pip packages); the Python stubs are generated here, at build time, by protoc and
# grpc_python_plugin. grpc_health is not packaged with python3-grpcio: harness.py calls the health check raw.
#   ctest -L integration      (run them; each script takes well under 2 minutes on 2 cores)

foreach(target meshae-server meshae meshae-lab)
  if(NOT TARGET ${target})
    message(STATUS "integration tests disabled: no ${target} target")
    return()
  endif()
endforeach()

set(MESHAE_INTEGRATION_PYTHON "/usr/bin/python3" CACHE FILEPATH
    "Python 3 interpreter with the grpc module (Debian python3-grpcio) for the integration tests")
execute_process(COMMAND ${MESHAE_INTEGRATION_PYTHON} -c "import grpc, google.protobuf"
                RESULT_VARIABLE meshae_python_grpc_rc OUTPUT_QUIET ERROR_QUIET)
if(NOT meshae_python_grpc_rc EQUAL 0)
  message(STATUS "integration tests disabled: ${MESHAE_INTEGRATION_PYTHON} cannot import grpc (apt install python3-grpcio)")
  return()
endif()

if(TARGET protobuf::protoc)
  set(meshae_protoc $<TARGET_FILE:protobuf::protoc>)
else()
  set(meshae_protoc ${Protobuf_PROTOC_EXECUTABLE})
endif()

set(stubs_dir ${CMAKE_CURRENT_BINARY_DIR}/py_stubs)
set(stubs ${stubs_dir}/meshae/v1/meshae_pb2.py ${stubs_dir}/meshae/v1/meshae_pb2_grpc.py)
add_custom_command(
  OUTPUT ${stubs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${stubs_dir}
  COMMAND ${meshae_protoc} -I${PROJECT_SOURCE_DIR}/proto --python_out=${stubs_dir} --grpc_python_out=${stubs_dir}
          --plugin=protoc-gen-grpc_python=$<TARGET_FILE:gRPC::grpc_python_plugin> meshae/v1/meshae.proto
  DEPENDS ${PROJECT_SOURCE_DIR}/proto/meshae/v1/meshae.proto
  COMMENT "Python stubs of meshae.v1 for the integration tests"
  VERBATIM)
add_custom_target(integration_stubs ALL DEPENDS ${stubs})

foreach(script test_cli_flow test_bad_requests test_python_client test_concurrency test_store_reload test_tls
               test_autoencoder test_long_work test_unsupervised test_distributed_training)
  add_test(NAME integration.${script}
           COMMAND ${MESHAE_INTEGRATION_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${script}.py)
  set_tests_properties(integration.${script} PROPERTIES
    LABELS "integration"
    TIMEOUT 300
    # They time real work on the same cores: one at a time.
    RESOURCE_LOCK meshae_integration
    ENVIRONMENT "MESHAE_SERVER=$<TARGET_FILE:meshae-server>;MESHAE_CLI=$<TARGET_FILE:meshae>;MESHAE_LAB=$<TARGET_FILE:meshae-lab>;MESHAE_PY_STUBS=${stubs_dir};PYTHONDONTWRITEBYTECODE=1")
endforeach()

# Opt-in (excluded by scripts/test, run by scripts/soak or ctest -L soak): minutes of mixed load with a publish and
# a restart in the middle; MESHAE_SOAK_SECONDS sets its length (default 180).
add_test(NAME soak.mixed_load COMMAND ${MESHAE_INTEGRATION_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/soak_mixed_load.py)
set_tests_properties(soak.mixed_load PROPERTIES
  LABELS "soak"
  TIMEOUT 1800
  RESOURCE_LOCK meshae_integration
  ENVIRONMENT "MESHAE_SERVER=$<TARGET_FILE:meshae-server>;MESHAE_CLI=$<TARGET_FILE:meshae>;MESHAE_LAB=$<TARGET_FILE:meshae-lab>;MESHAE_PY_STUBS=${stubs_dir};PYTHONDONTWRITEBYTECODE=1")
