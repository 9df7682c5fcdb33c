add_subdirectory(common)
add_subdirectory(mesh)
add_subdirectory(spectral)
add_subdirectory(data)
