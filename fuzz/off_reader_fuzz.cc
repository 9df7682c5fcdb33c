// Fuzz target: OFF files (core/mesh/format_off.cc), through DecodeMesh as ReadMesh reads a .off file, then the
// OFF round trip (fuzz/mesh_round_trip.h).
#include <cstddef>
#include <cstdint>

#include "fuzz/mesh_round_trip.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  meshae::fuzz::QuietLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  meshae::fuzz::FuzzMeshFormat(data, size, meshae::MeshFormat::kOff);
  return 0;
}
