#include "wire/draco_wire.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace meshae::wire {

absl::StatusOr<int> ResolvePositionBits(int requested) {
  if (requested == 0) return kDefaultPositionBits;
  if (requested < kMinPositionBits || requested > kMaxPositionBits) {
    return absl::InvalidArgumentError(absl::StrCat("draco.position_bits ", requested, " is outside ",
                                                   kMinPositionBits, "..", kMaxPositionBits, " (0: the default, ",
                                                   kDefaultPositionBits, ")"));
  }
  return requested;
}

DracoEncodeOptions WireDracoEncodeOptions(int position_bits) {
  DracoEncodeOptions options;
  options.position_quantization_bits = position_bits;
  options.compression_level = 0;  // sequential: keeps vertex and face order (see the header)
  return options;
}

absl::StatusOr<std::string> EncodeWireMesh(const TriMesh& mesh, int position_bits) {
  return EncodeDraco(mesh, WireDracoEncodeOptions(position_bits));
}

}  // namespace meshae::wire
