# Every third-party package meshae uses, found once here. Why each one is needed: README.md.
find_package(Threads REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Eigen3 3.4 CONFIG REQUIRED)
find_package(OpenMesh CONFIG REQUIRED)
find_package(draco CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
# libpng (libpng-dev): PNG output of the offscreen figure renderer (core/render).
find_package(PNG REQUIRED)
# gRPC + protobuf: the service API (proto/, server/, client/). Protobuf through CMake's FindProtobuf (Debian 12
# ships no protobuf CMake config), which also provides protobuf_generate.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
# The server's Prometheus metrics endpoint (server/metrics.h): the exposition format and its HTTP server.
find_package(prometheus-cpp CONFIG REQUIRED)
# LibTorch (libtorch-dev): DiffusionNet and the autoencoder (core/nn, core/model's autoencoder). Wrapped in one
# interface target so that only the libraries that need it pay for its headers and flags.
find_package(Torch CONFIG REQUIRED)
add_library(meshae_torch INTERFACE)
target_link_libraries(meshae_torch INTERFACE ${TORCH_LIBRARIES})
add_library(meshae::torch ALIAS meshae_torch)

# Spectra is header-only and ships no CMake config in Debian 12.
find_path(SPECTRA_INCLUDE_DIR Spectra/SymEigsShiftSolver.h REQUIRED)
add_library(meshae_spectra INTERFACE)
target_include_directories(meshae_spectra SYSTEM INTERFACE ${SPECTRA_INCLUDE_DIR})
target_link_libraries(meshae_spectra INTERFACE Eigen3::Eigen)
add_library(Spectra::Spectra ALIAS meshae_spectra)

# CHOLMOD (SuiteSparse) for the sparse Cholesky factorisation behind the eigensolver.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
add_library(meshae_cholmod INTERFACE)
target_include_directories(meshae_cholmod SYSTEM INTERFACE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(meshae_cholmod INTERFACE ${CHOLMOD_LIBRARY})
add_library(SuiteSparse::CHOLMOD ALIAS meshae_cholmod)

# xxHash: fast, stable content hashes for the operator cache keys.
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
find_library(XXHASH_LIBRARY xxhash REQUIRED)
add_library(meshae_xxhash INTERFACE)
target_include_directories(meshae_xxhash SYSTEM INTERFACE ${XXHASH_INCLUDE_DIR})
target_link_libraries(meshae_xxhash INTERFACE ${XXHASH_LIBRARY})
add_library(xxHash::xxhash ALIAS meshae_xxhash)

# Qhull (reentrant C API): convex hulls of sphere samples tessellate the synthetic shapes.
find_path(QHULL_INCLUDE_DIR libqhull_r/libqhull_r.h REQUIRED)
find_library(QHULL_R_LIBRARY qhull_r REQUIRED)
add_library(meshae_qhull INTERFACE)
target_include_directories(meshae_qhull SYSTEM INTERFACE ${QHULL_INCLUDE_DIR})
target_link_libraries(meshae_qhull INTERFACE ${QHULL_R_LIBRARY})
add_library(Qhull::qhull_r ALIAS meshae_qhull)

if(MESHAE_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  include(GoogleTest)
endif()
if(MESHAE_BUILD_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
endif()

# BLAS / LAPACK (OpenBLAS at run time via Debian's alternatives) for the block eigensolver's GEMM, QR and small
# symmetric eigenproblems (core/spectral/eigensolver_block.cc, eigensolver_gemm.cc).
find_library(BLAS_LIBRARY blas REQUIRED)
find_library(LAPACK_LIBRARY lapack REQUIRED)
add_library(meshae_lapack INTERFACE)
target_link_libraries(meshae_lapack INTERFACE ${LAPACK_LIBRARY} ${BLAS_LIBRARY})
add_library(meshae::lapack ALIAS meshae_lapack)

# Faiss (libfaiss-dev): exact nearest-neighbour search in 30-120 dimensions, the hot loop of fmap -> p2p and
# ZoomOut. Its config needs OpenMP.
find_package(OpenMP REQUIRED)
find_package(faiss CONFIG REQUIRED)
