# meshae-lab: the offline tool (no server involved). One file per subcommand.
file(GLOB lab_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(lab_sources)
  add_executable(meshae-lab ${lab_sources})
  target_link_libraries(meshae-lab PRIVATE meshae::spectral meshae::data meshae::fmap meshae::model meshae::service meshae::nn meshae::render CLI11::CLI11 nlohmann_json::nlohmann_json)
endif()
