// wire/draco_wire.h: the position-bits range a request may ask for, and wire meshes keeping vertex and face order.
#include "wire/draco_wire.h"

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/mesh/draco_codec.h"
#include "core/mesh/primitives.h"

namespace meshae::wire {
namespace {

TEST(ResolvePositionBitsTest, ZeroIsTheDefault) {
  absl::StatusOr<int> bits = ResolvePositionBits(0);
  ASSERT_TRUE(bits.ok()) << bits.status();
  EXPECT_EQ(*bits, kDefaultPositionBits);
  EXPECT_EQ(*bits, 14);
}

TEST(ResolvePositionBitsTest, TheRangeIsKeptAsAsked) {
  EXPECT_EQ(kMinPositionBits, 8);
  EXPECT_EQ(kMaxPositionBits, 24);
  for (int bits = kMinPositionBits; bits <= kMaxPositionBits; ++bits) {
    absl::StatusOr<int> resolved = ResolvePositionBits(bits);
    ASSERT_TRUE(resolved.ok()) << bits << ": " << resolved.status();
    EXPECT_EQ(*resolved, bits);
  }
}

TEST(ResolvePositionBitsTest, OutsideTheRangeIsInvalidArgument) {
  for (int bad : {7, 25, -1, -14, 1, 30, 1000}) {
    const absl::Status status = ResolvePositionBits(bad).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  // The server's message as it stands: clients and scripts may match on it.
  EXPECT_EQ(ResolvePositionBits(7).status().message(), "draco.position_bits 7 is outside 8..24 (0: the default, 14)");
  EXPECT_EQ(ResolvePositionBits(25).status().message(),
            "draco.position_bits 25 is outside 8..24 (0: the default, 14)");
  EXPECT_EQ(ResolvePositionBits(-3).status().message(),
            "draco.position_bits -3 is outside 8..24 (0: the default, 14)");
}

TEST(WireDracoEncodeOptionsTest, SequentialWithTheBitsAsked) {
  const DracoEncodeOptions options = WireDracoEncodeOptions(17);
  EXPECT_EQ(options.compression_level, 0);
  EXPECT_EQ(options.position_quantization_bits, 17);
}

// The vertices of `mesh` in a shuffled order, its faces renumbered to match and shuffled too: an order no
// traversal of the connectivity would produce, so that a reordering encoder could not keep it by chance.
TriMesh Shuffled(const TriMesh& mesh, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<int> new_index(mesh.num_vertices());
  std::iota(new_index.begin(), new_index.end(), 0);
  std::shuffle(new_index.begin(), new_index.end(), rng);
  std::vector<int> face_order(mesh.F.rows());
  std::iota(face_order.begin(), face_order.end(), 0);
  std::shuffle(face_order.begin(), face_order.end(), rng);
  TriMesh out;
  out.V.resize(mesh.V.rows(), 3);
  out.F.resize(mesh.F.rows(), 3);
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) out.V.row(new_index[v]) = mesh.V.row(v);
  for (int f = 0; f < static_cast<int>(face_order.size()); ++f) {
    for (int k = 0; k < 3; ++k) out.F(f, k) = new_index[mesh.F(face_order[f], k)];
  }
  return out;
}

TEST(EncodeWireMeshTest, KeepsVertexAndFaceOrder) {
  const std::vector<TriMesh> meshes = {MakeIcosphere(2), MakeGrid(7, 5, 2.0, 1.0), Shuffled(MakeIcosphere(2), 1),
                                       Shuffled(MakeGrid(6, 6), 2)};
  for (size_t m = 0; m < meshes.size(); ++m) {
    const TriMesh& mesh = meshes[m];
    for (int bits : {kMinPositionBits, kDefaultPositionBits, kMaxPositionBits}) {
      absl::StatusOr<std::string> bytes = EncodeWireMesh(mesh, bits);
      ASSERT_TRUE(bytes.ok()) << m << " " << bits << ": " << bytes.status();
      absl::StatusOr<TriMesh> decoded = DecodeDraco(*bytes);
      ASSERT_TRUE(decoded.ok()) << m << " " << bits << ": " << decoded.status();
      ASSERT_EQ(decoded->num_vertices(), mesh.num_vertices()) << m << " " << bits;
      EXPECT_EQ(decoded->F, mesh.F) << m << " " << bits;
      EXPECT_LE((decoded->V - mesh.V).cwiseAbs().maxCoeff(), DracoQuantizationErrorBound(mesh, bits))
          << m << " " << bits;
    }
  }
}

// Unresolved bits go to EncodeDraco as they are: 0 is not the default there.
TEST(EncodeWireMeshTest, RefusesBitsDracoRefuses) {
  EXPECT_EQ(EncodeWireMesh(MakeIcosphere(1), 0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodeWireMesh(MakeIcosphere(1), 31).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace meshae::wire
