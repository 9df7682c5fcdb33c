add_subdirectory(core)
add_subdirectory(tools)
add_subdirectory(server)
add_subdirectory(client)
