# meshae::wire: the decisions client/ and server/ must make alike about the meshae.v1 wire, written once: the
# absl::Status <-> grpc::Status translation and the Draco options of meshes on the wire. No protobuf message and no
# core/service here, so the client links it without the server's dependencies.
file(GLOB wire_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(meshae_wire STATIC ${wire_sources})
add_library(meshae::wire ALIAS meshae_wire)
target_include_directories(meshae_wire PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(meshae_wire PRIVATE -Wall -Wextra -Wno-unused-parameter)
# grpc++ is public: status_convert.h takes and returns grpc::Status.
target_link_libraries(meshae_wire PUBLIC meshae::mesh gRPC::grpc++ absl::status absl::statusor
                                  PRIVATE absl::strings)
