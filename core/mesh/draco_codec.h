// Draco (.drc) encoding and decoding of triangle meshes, hardened for untrusted bytes.
//
// Draco 1.5.5 as packaged in Debian does not check face indices against the vertex count, lets NaN coordinates
// through, and can be driven to allocate gigabytes by inputs of a few hundred bytes. DecodeDraco therefore
//   1. refuses inputs over a byte cap,
//   2. pre-checks the header before the decoder runs (magic, supported bitstream version, triangular mesh,
//      supported encoder method and flags, declared counts under caps and consistent with the bytes that follow),
//   3. stops the decoder before it sizes the attribute buffers when the declared attributes would need more memory
//      than DracoDecodeOptions::max_decoder_bytes, and turns any exception it throws into a status,
//   4. validates the decoded mesh fully (core/mesh/validation.h).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/mesh/tri_mesh.h"
#include "core/mesh/validation.h"

namespace meshae {

struct DracoEncodeOptions {
  // 1..30 (Draco's limits); 14 is Draco's own default for positions. Draco 1.5.5's encoder allocates memory in
  // proportion to the quantisation grid whatever the mesh size, gigabytes at the top of the range
  // (docs/benchmarks.md, "Figures recorded from earlier measurements"), so take high values from no client.
  int position_quantization_bits = 14;
  // 0 (fastest) .. 10 (smallest), Draco's speed 10 - level: 0 selects the sequential method, the rest edgebreaker.
  int compression_level = 7;
};

// Upper bound on the per-coordinate error of an EncodeDraco / DecodeDraco round trip. Draco quantises each
// coordinate on a grid over the mesh's bounding cube, of side max_extent, with 2^bits - 1 steps, rounding to the
// nearest grid point (Quantizer::QuantizeFloat: floor(x / step + 0.5)), so quantisation moves a coordinate by at
// most half a step: max_extent / (2^bits - 1) / 2. Draco also stores positions and does all of this arithmetic in
// float, which adds a few float roundings of the coordinates and the extent; the bound adds
// (max_extent + max |coordinate|) * 2^-20 for them (16 float unit roundoffs, about twice the worst case), which
// dominates from about 20 bits on: no bit count gets closer than float precision. Infinity for bits outside 1..30.
double DracoQuantizationErrorBound(const TriMesh& mesh, int position_quantization_bits);

// Positions only. Refuses meshes ValidateMesh finds always-fatal issues in (default limits included) and
// coordinates beyond a quarter of float's range, about 8.5e37 (draco_codec.cc says why). Level 0 (sequential) keeps
// vertices and faces in order; edgebreaker (levels 1-10) reorders both, drops unreferenced vertices and faces with a
// repeated vertex, and splits non-manifold vertices.
absl::StatusOr<std::string> EncodeDraco(const TriMesh& mesh, const DracoEncodeOptions& options = {});

struct DracoDecodeOptions {
  int64_t max_bytes = int64_t{64} << 20;  // whole encoded buffer
  MeshLimits limits;                      // caps on declared and decoded vertex/face counts
  // Cap on the memory Draco's decoder is estimated to need, from the declared counts (corner tables, attribute
  // seam tables, attribute buffers), checked before it allocates them. The estimate is about twice what Draco
  // 1.5.5 was measured to use (docs/benchmarks.md, "Figures recorded from earlier measurements"): the default
  // admits every positions-only mesh within the default limits (what EncodeDraco writes), and meshes with one more
  // attribute, such as normals, up to about 3.5M faces.
  int64_t max_decoder_bytes = int64_t{1} << 30;
  ValidationPolicy validation;            // applied to the decoded mesh
};

absl::StatusOr<TriMesh> DecodeDraco(std::string_view bytes, const DracoDecodeOptions& options = {},
                                    MeshReport* report = nullptr);

// The header pre-check on its own (step 2 above), exposed for tests and for the server's early rejection. It takes
// the whole stream, not a prefix: some declared counts are checked against the bytes that follow them. Reads only
// the header and the connectivity counts; the attribute declarations are checked by DecodeDraco, once Draco has
// decoded the connectivity they follow.
absl::Status PrecheckDracoHeader(std::string_view bytes, const DracoDecodeOptions& options = {});

}  // namespace meshae
