// Fuzz target: STL files (core/mesh/format_stl.cc), through DecodeMesh as ReadMesh reads a .stl file, then the round
// trips in ascii and binary (fuzz/mesh_round_trip.h). Ascii and binary are one reader that tells them apart by the size
// and the first keyword, so one target whose seeds hold both.
#include <cstddef>
#include <cstdint>

#include "fuzz/mesh_round_trip.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  meshae::fuzz::QuietLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  meshae::fuzz::FuzzMeshFormat(data, size, meshae::MeshFormat::kStl);
  return 0;
}
