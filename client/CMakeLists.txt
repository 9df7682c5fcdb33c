# meshae::client (the C++ client library: plain types in its public header, gRPC + protobuf inside) and the
# `meshae` CLI (docs/design.md section 9). Links mesh I/O and dataset reading, and meshae::wire for the status mapping
# and Draco options it shares with the server; never LibTorch or core/service.
file(GLOB client_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(meshae_client STATIC ${client_sources})
add_library(meshae::client ALIAS meshae_client)
target_include_directories(meshae_client PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(meshae_client PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(meshae_client PUBLIC meshae::mesh meshae::data absl::status absl::statusor
                                     PRIVATE meshae::wire meshae::proto gRPC::grpc++ nlohmann_json::nlohmann_json)

file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cc)
add_executable(meshae ${cli_sources})
target_compile_options(meshae PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(meshae PRIVATE meshae::client CLI11::CLI11 nlohmann_json::nlohmann_json)
