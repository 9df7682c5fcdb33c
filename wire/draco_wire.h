// The Draco options of meshes on the meshae.v1 wire (Mesh.draco), the same whichever side encodes: the client for
// its uploads, the server for its replies.
//
// Meshes travel with Draco's sequential method (compression level 0), which keeps the vertex and face order of the
// encoded mesh: vertex i of a mesh the server decodes is vertex i of its template, and a vertex map returned by
// Match (target_to_source) refers to the order of the caller's files. Edgebreaker (levels 1-10) reorders vertices
// and faces, drops unreferenced vertices and splits non-manifold ones.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "core/mesh/draco_codec.h"
#include "core/mesh/tri_mesh.h"

namespace meshae::wire {

// Position quantisation a request may ask for (DracoOptions.position_bits; 0: the default). 14 is Draco's own
// default for positions. Draco 1.5.5's encoder allocates about 4 bytes per grid step (2^bits) whatever the mesh
// size (70 MB at 24 bits, 4 GB at 30), so no request gets more than 24 from the server. The floor keeps at least
// 256 steps across the mesh's bounding cube.
constexpr int kDefaultPositionBits = 14;
constexpr int kMinPositionBits = 8;
constexpr int kMaxPositionBits = 24;

// A request's position_bits: 0 -> kDefaultPositionBits; kMinPositionBits..kMaxPositionBits as they are; anything
// else InvalidArgument "draco.position_bits N is outside 8..24 (0: the default, 14)".
absl::StatusOr<int> ResolvePositionBits(int requested);

// Sequential (compression level 0, see above) with position_bits of quantisation.
DracoEncodeOptions WireDracoEncodeOptions(int position_bits);

// mesh -> Mesh.draco bytes with WireDracoEncodeOptions: vertex and face order kept. position_bits is used as given
// (EncodeDraco refuses values outside 1..30); resolve a request's value with ResolvePositionBits first.
absl::StatusOr<std::string> EncodeWireMesh(const TriMesh& mesh, int position_bits);

}  // namespace meshae::wire
