// Draco (.drc) encoding and decoding of triangle meshes, hardened for untrusted bytes.
//
// Draco 1.5.5 as packaged in Debian does not check face indices against the vertex count, lets NaN coordinates
// through, and can be driven to allocate gigabytes by inputs of a few hundred bytes. DecodeDraco therefore
//   1. refuses inputs over a byte cap,
//   2. pre-checks the header before the decoder runs (magic, supported bitstream version, triangular mesh,
//      supported encoder method and flags, declared counts under caps),
//   3. validates the decoded mesh fully (core/mesh/validation.h).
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
  int position_quantization_bits = 14;  // 1..30 (Draco's limits); 14 is Draco's own default for positions
  int compression_level = 7;            // 0 (fastest) .. 10 (smallest)
};

// Largest per-coordinate error the position quantisation can introduce: Draco quantises each coordinate on a
// grid over the mesh's bounding cube, of side max_extent, with 2^bits - 1 steps, so a coordinate moves by at
// most half a step: max_extent / (2^bits - 1) / 2. (Draco rounds to the nearest grid point.)
double DracoQuantizationErrorBound(const TriMesh& mesh, int position_quantization_bits);

absl::StatusOr<std::string> EncodeDraco(const TriMesh& mesh, const DracoEncodeOptions& options = {});

struct DracoDecodeOptions {
  int64_t max_bytes = int64_t{64} << 20;  // whole encoded buffer
  MeshLimits limits;                      // caps on declared and decoded vertex/face counts
  ValidationPolicy validation;            // applied to the decoded mesh
};

absl::StatusOr<TriMesh> DecodeDraco(std::string_view bytes, const DracoDecodeOptions& options = {},
                                    MeshReport* report = nullptr);

// The header pre-check on its own (step 2 above), exposed for tests and for the server's early rejection.
absl::Status PrecheckDracoHeader(std::string_view bytes, const DracoDecodeOptions& options = {});

}  // namespace meshae
