# meshae.v1 API: C++ messages (protoc) and gRPC stubs (grpc_cpp_plugin), as one library, meshae::proto. Only
# server/ and client/ link it: core/ never sees protobuf (docs/design.md section 9).
set(meshae_protos ${CMAKE_CURRENT_SOURCE_DIR}/meshae/v1/meshae.proto)
set(generated_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${generated_dir})

add_library(meshae_proto STATIC)
add_library(meshae::proto ALIAS meshae_proto)
target_include_directories(meshae_proto PUBLIC ${generated_dir})
target_link_libraries(meshae_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
protobuf_generate(TARGET meshae_proto LANGUAGE cpp PROTOS ${meshae_protos}
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR} PROTOC_OUT_DIR ${generated_dir})
protobuf_generate(TARGET meshae_proto LANGUAGE grpc PROTOS ${meshae_protos}
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR} PROTOC_OUT_DIR ${generated_dir}
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=\$<TARGET_FILE:gRPC::grpc_cpp_plugin>")
# Generated code is not ours to warn about.
target_compile_options(meshae_proto PRIVATE -w)
