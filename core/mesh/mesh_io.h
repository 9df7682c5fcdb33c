// Reading and writing mesh files, chosen by extension (case-insensitive):
//   .off .obj .ply .stl  through OpenMesh (PLY and STL ascii or binary; polygons are fan-triangulated with a
//                        warning), and .drc through Draco (core/mesh/draco_codec.h).
// Every read is followed by ValidateMesh with the caller's policy: a file never yields a mesh with
// out-of-range indices or non-finite coordinates.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/mesh/draco_codec.h"
#include "core/mesh/tri_mesh.h"
#include "core/mesh/validation.h"

namespace meshae {

enum class MeshFormat { kOff, kObj, kPly, kStl, kDraco };

// InvalidArgument naming the extension when it is not one of the supported ones.
absl::StatusOr<MeshFormat> MeshFormatFromPath(const std::string& path);
const char* MeshFormatName(MeshFormat format);
std::vector<std::string> SupportedMeshExtensions();  // {".off", ".obj", ".ply", ".stl", ".drc"}

struct MeshReadOptions {
  ValidationPolicy validation;   // applied after the read
  DracoDecodeOptions draco;      // for .drc files (byte cap, header caps)
  int64_t max_file_bytes = int64_t{2} << 30;  // refuse larger files before reading them
};

struct MeshReadInfo {
  int64_t polygons_triangulated = 0;  // input faces with more than 3 corners
  MeshReport report;                  // the validation report of the mesh as read
};

absl::StatusOr<TriMesh> ReadMesh(const std::string& path, const MeshReadOptions& options = {},
                                 MeshReadInfo* info = nullptr);

struct MeshWriteOptions {
  bool binary = false;        // PLY and STL: binary instead of ascii
  DracoEncodeOptions draco;   // for .drc
  int ascii_precision = 17;   // significant digits in text formats (17 = lossless for double)
};

absl::Status WriteMesh(const std::string& path, const TriMesh& mesh, const MeshWriteOptions& options = {});

}  // namespace meshae
