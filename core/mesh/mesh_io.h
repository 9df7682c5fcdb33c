// Reading and writing mesh files, chosen by extension (case-insensitive):
//   .off .obj .ply .stl  meshae's own strict parsers and writers (PLY and STL ascii or binary), not OpenMesh's:
//                        OpenMesh 9.0's are float32-only and unsafe on hostile files (mesh_io.cc says how);
//   .drc                 Draco (core/mesh/draco_codec.h).
// A read returns every face of the file or an error: polygons are fan-triangulated (with a warning and a count
// in MeshReadInfo), nothing is dropped or merged silently. The one merge is STL's: STL stores each triangle's
// corners separately, and corners with equal coordinates become one vertex (see format_stl.cc).
// Ascii formats written with ascii_precision 17, and binary PLY (double coordinates), round-trip a mesh exactly;
// binary STL holds float32.
// Every read is followed by ValidateMesh with the caller's policy: a file never yields a mesh with
// out-of-range indices or non-finite coordinates. Errors name the path: NotFound for a missing file,
// InvalidArgument for malformed content (with the line or byte), ResourceExhausted for size caps.
#pragma once

#include <string>
#include <string_view>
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

// `info`, when not null, is filled once the file has been parsed, also when validation then refuses the mesh.
absl::StatusOr<TriMesh> ReadMesh(const std::string& path, const MeshReadOptions& options = {},
                                 MeshReadInfo* info = nullptr);

struct MeshWriteOptions {
  bool binary = false;        // PLY and STL: binary instead of ascii
  DracoEncodeOptions draco;   // for .drc
  int ascii_precision = 17;   // significant digits in text formats, 1..17 (17 = lossless for double)
};

// Refuses (InvalidArgument) meshes that ReadMesh would refuse: empty, non-finite, indices out of range. The file
// is written under a temporary name in the same directory and renamed, so a failure leaves no partial file.
absl::Status WriteMesh(const std::string& path, const TriMesh& mesh, const MeshWriteOptions& options = {});

// ReadMesh and WriteMesh on a file's contents in memory (a mesh received in or sent with a request). The same
// parsing, caps (max_file_bytes) and validation; errors do not name a path.
absl::StatusOr<TriMesh> DecodeMesh(std::string_view bytes, MeshFormat format, const MeshReadOptions& options = {},
                                   MeshReadInfo* info = nullptr);
absl::StatusOr<std::string> EncodeMesh(const TriMesh& mesh, MeshFormat format, const MeshWriteOptions& options = {});

}  // namespace meshae
