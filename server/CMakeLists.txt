# meshae-server: the gRPC front end (docs/design.md section 9). The only place that converts proto <-> core types and
# core errors into gRPC statuses (through wire/); everything heavy is in core/service.
file(GLOB server_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(REMOVE_ITEM server_sources ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
add_library(meshae_server_lib STATIC ${server_sources})
add_library(meshae::server ALIAS meshae_server_lib)
target_include_directories(meshae_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(meshae_server_lib PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(meshae_server_lib PUBLIC meshae::service meshae::proto meshae::wire gRPC::grpc++ gRPC::grpc++_reflection
                                               spdlog::spdlog CLI11::CLI11 nlohmann_json::nlohmann_json
                                        PRIVATE prometheus-cpp::core)

add_executable(meshae-server main.cc)
target_compile_options(meshae-server PRIVATE -Wall -Wextra -Wno-unused-parameter)
# meshae::nn: LibTorch's thread settings and the start-up report of the BLAS it runs on.
target_link_libraries(meshae-server PRIVATE meshae::server meshae::nn meshae::common)
