// The body of the OFF, OBJ, PLY and STL fuzz targets, with the promises of core/mesh/mesh_io.h they check beyond
// "no crash": a mesh that was read can be written in its format, and what was written reads back as the same mesh
// (exactly, for the formats and encodings that hold doubles); and it can be sent as Draco, as the client sends it.
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "core/mesh/draco_codec.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/tri_mesh.h"
#include "fuzz/fuzz_check.h"

namespace meshae::fuzz {

inline bool SameMesh(const TriMesh& a, const TriMesh& b) {
  return a.V.rows() == b.V.rows() && a.F.rows() == b.F.rows() && a.V == b.V && a.F == b.F;
}

// True when every coordinate is a float32 value, so that binary STL holds the mesh exactly.
inline bool HoldsInFloat(const TriMesh& mesh) {
  return (mesh.V.cast<float>().cast<double>().array() == mesh.V.array()).all();
}

// `mesh` was just read as `format`: writing it in that format (ascii or binary) must succeed, and reading the
// result back must give the same mesh. Binary STL may refuse coordinates beyond float range and, when the mesh
// has coordinates that are not floats, fuse vertices on reading back, so there only the read is checked.
inline void CheckRoundTrip(const TriMesh& mesh, MeshFormat format, bool binary) {
  MeshWriteOptions write;
  write.binary = binary;
  const std::string what = absl::StrCat(MeshFormatName(format), binary ? " binary" : " ascii");
  const absl::StatusOr<std::string> bytes = EncodeMesh(mesh, format, write);
  if (!bytes.ok()) {
    FuzzCheck(format == MeshFormat::kStl && binary && absl::IsInvalidArgument(bytes.status()),
              absl::StrCat(what, ": a mesh just read cannot be written: ", bytes.status().ToString()));
    return;
  }
  const absl::StatusOr<TriMesh> again = DecodeMesh(*bytes, format);
  FuzzCheck(again.ok(), absl::StrCat(what, ": what was written does not read back: ", again.status().ToString()));
  const bool exact = !(format == MeshFormat::kStl && binary) || HoldsInFloat(mesh);
  if (exact) {
    FuzzCheck(SameMesh(mesh, *again), absl::StrCat(what, ": the mesh read back differs from the one written"));
  }
}

// What the client does with a mesh file before uploading it, and `meshae-lab convert` with a .drc output: Draco,
// sequential as on the wire. EncodeDraco may refuse a mesh (InvalidArgument: coordinates beyond a quarter of float's
// range); what it writes must decode again with the same counts. Except for a mesh with more vertices than face
// corners (unreferenced vertices, which the readers accept): Draco 1.5.5's sequential decoder refuses such a
// stream, and so does DecodeDraco's pre-check, although EncodeDraco writes it (fuzz/README.md, "Findings").
inline void CheckDracoEncoding(const TriMesh& mesh) {
  if (mesh.num_vertices() > 3 * mesh.num_faces()) return;
  DracoEncodeOptions wire;
  wire.compression_level = 0;
  const absl::StatusOr<std::string> bytes = EncodeDraco(mesh, wire);
  if (absl::IsInvalidArgument(bytes.status())) return;
  FuzzCheck(bytes.ok(), absl::StrCat("Draco: a mesh just read cannot be encoded: ", bytes.status().ToString()));
  const absl::StatusOr<TriMesh> again = DecodeDraco(*bytes);
  FuzzCheck(again.ok(), absl::StrCat("Draco: what was encoded does not decode: ", again.status().ToString()));
  FuzzCheck(again->num_vertices() == mesh.num_vertices() && again->num_faces() == mesh.num_faces(),
            "Draco: a sequential encoding changed the vertex or face count");
}

// The body of the OFF, OBJ, PLY and STL targets: the read of ReadMesh (default options: caps, lenient
// validation), then the round trips and the Draco encoding.
inline void FuzzMeshFormat(const uint8_t* data, size_t size, MeshFormat format) {
  const absl::StatusOr<TriMesh> mesh = DecodeMesh(AsBytes(data, size), format);
  if (!mesh.ok()) return;
  CheckRoundTrip(*mesh, format, /*binary=*/false);
  if (format == MeshFormat::kPly || format == MeshFormat::kStl) CheckRoundTrip(*mesh, format, /*binary=*/true);
  CheckDracoEncoding(*mesh);
}

}  // namespace meshae::fuzz
