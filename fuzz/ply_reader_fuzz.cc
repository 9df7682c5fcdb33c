// Fuzz target: PLY files (core/mesh/format_ply.cc), through DecodeMesh as ReadMesh reads a .ply file, then the round
// trips in ascii and binary (fuzz/mesh_round_trip.h). Ascii, binary little- and big-endian are one reader told apart by
// the header, so one target whose seeds hold all three.
#include <cstddef>
#include <cstdint>

#include "fuzz/mesh_round_trip.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  meshae::fuzz::QuietLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  meshae::fuzz::FuzzMeshFormat(data, size, meshae::MeshFormat::kPly);
  return 0;
}
