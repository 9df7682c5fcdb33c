#include "core/mesh/draco_codec.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/mesh/primitives.h"
#include "tests/core/mesh/draco_test_streams.h"

namespace meshae {
namespace {

using ::testing::HasSubstr;

TriMesh Translated(TriMesh mesh, double x, double y, double z) {
  mesh.V.rowwise() += Eigen::RowVector3d(x, y, z);
  return mesh;
}

// Named meshes for the round trips: closed, with boundary, two components, and one far from the origin, where
// float rounding rather than the quantisation grid dominates the error from 14 bits on.
std::vector<std::pair<std::string, TriMesh>> RoundTripMeshes() {
  return {{"icosphere", MakeIcosphere(3)},
          {"grid_with_boundary", MakeGrid(12, 9, 2.0, 1.0)},
          {"two_components", ConcatenateMeshes(MakeIcosphere(2), Translated(MakeGrid(5, 4), 3.0, 0.0, 0.0))},
          {"far_from_origin", Translated(MakeIcosphere(2, 0.5), 1000.0, -2000.0, 500.0)}};
}

// Each face as its vertex triple rotated to start at the smallest index (orientation kept), sorted.
std::vector<std::array<int, 3>> CanonicalFaces(const FaceMatrix& F) {
  std::vector<std::array<int, 3>> faces;
  for (int64_t f = 0; f < F.rows(); ++f) {
    std::array<int, 3> t = {F(f, 0), F(f, 1), F(f, 2)};
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    faces.push_back(t);
  }
  std::sort(faces.begin(), faces.end());
  return faces;
}

struct Comparison {
  double max_error = 0.0;   // over all coordinates, decoded vertex against the original it maps to
  bool bijective = false;   // every decoded vertex maps to a distinct original vertex
  bool same_faces = false;  // the decoded faces, mapped back, are the original faces (as oriented sets)
};

// Draco reorders vertices and faces, so each decoded vertex is matched to its nearest original vertex (the
// quantisation error is far below the edge lengths of these meshes) and the faces are compared through that map.
Comparison CompareToOriginal(const TriMesh& original, const TriMesh& decoded) {
  Comparison result;
  std::vector<int> to_original(decoded.num_vertices());
  std::vector<char> taken(original.num_vertices(), 0);
  result.bijective = decoded.num_vertices() == original.num_vertices();
  for (int64_t v = 0; v < decoded.num_vertices(); ++v) {
    Eigen::Index nearest;
    (original.V.rowwise() - decoded.V.row(v)).rowwise().squaredNorm().minCoeff(&nearest);
    to_original[v] = static_cast<int>(nearest);
    result.max_error = std::max(result.max_error, (original.V.row(nearest) - decoded.V.row(v)).cwiseAbs().maxCoeff());
    if (taken[nearest]++) result.bijective = false;
  }
  FaceMatrix mapped = decoded.F;
  for (int64_t f = 0; f < mapped.rows(); ++f) {
    for (int c = 0; c < 3; ++c) mapped(f, c) = to_original[decoded.F(f, c)];
  }
  result.same_faces = CanonicalFaces(mapped) == CanonicalFaces(original.F);
  return result;
}

class DracoRoundTripTest : public ::testing::TestWithParam<std::tuple<int, int>> {};

TEST_P(DracoRoundTripTest, WithinQuantisationBoundWithIdenticalFaces) {
  const auto [bits, level] = GetParam();
  for (const auto& [name, mesh] : RoundTripMeshes()) {
    SCOPED_TRACE(name);
    absl::StatusOr<std::string> bytes = EncodeDraco(mesh, {bits, level});
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    EXPECT_TRUE(PrecheckDracoHeader(*bytes).ok());
    MeshReport report;
    absl::StatusOr<TriMesh> decoded = DecodeDraco(*bytes, {}, &report);
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    ASSERT_EQ(decoded->num_vertices(), mesh.num_vertices());
    ASSERT_EQ(decoded->num_faces(), mesh.num_faces());
    EXPECT_EQ(report.num_faces, mesh.num_faces());

    const Comparison comparison = CompareToOriginal(mesh, *decoded);
    EXPECT_TRUE(comparison.bijective);
    EXPECT_TRUE(comparison.same_faces);
    EXPECT_LE(comparison.max_error, DracoQuantizationErrorBound(mesh, bits));
  }
}

INSTANTIATE_TEST_SUITE_P(BitsAndLevels, DracoRoundTripTest,
                         ::testing::Combine(::testing::Values(8, 14, 20), ::testing::Values(0, 7, 10)));

TEST(DracoCodecTest, BytesAfterTheMeshAreRefused) {
  const TriMesh mesh = MakeIcosphere(2);
  for (const int level : {0, 7}) {
    DracoEncodeOptions options;
    options.compression_level = level;
    const std::string bytes = EncodeDraco(mesh, options).value();
    ASSERT_TRUE(DecodeDraco(bytes).ok()) << level;  // the stream alone decodes, to its last byte
    const absl::StatusOr<TriMesh> padded = DecodeDraco(bytes + std::string(4096, '\0'));
    EXPECT_EQ(padded.status().code(), absl::StatusCode::kInvalidArgument) << level;
    EXPECT_THAT(std::string(padded.status().message()), ::testing::HasSubstr("4096 bytes follow")) << level;
  }
}

TEST(DracoCodecTest, DefaultOptionsRoundTrip) {
  const TriMesh mesh = MakeIcosphere(2);
  absl::StatusOr<std::string> bytes = EncodeDraco(mesh);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  absl::StatusOr<TriMesh> decoded = DecodeDraco(*bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_LE(CompareToOriginal(mesh, *decoded).max_error, DracoQuantizationErrorBound(mesh, 14));
}

TEST(DracoCodecTest, MoreBitsGiveSmallerErrors) {
  const TriMesh mesh = MakeIcosphere(3);
  double previous = std::numeric_limits<double>::infinity();
  for (int bits : {6, 10, 14, 18}) {
    absl::StatusOr<TriMesh> decoded = DecodeDraco(EncodeDraco(mesh, {bits, 7}).value());
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    const double error = CompareToOriginal(mesh, *decoded).max_error;
    EXPECT_LT(error, previous) << bits << " bits";
    previous = error;
  }
}

TEST(DracoCodecTest, LowBitCountsStayWithinTheBound) {
  // At 1..3 bits many vertices collapse onto the same grid point, so only the error is compared, per vertex.
  const TriMesh mesh = MakeGrid(6, 6);
  for (int bits : {1, 2, 3}) {
    absl::StatusOr<TriMesh> decoded = DecodeDraco(EncodeDraco(mesh, {bits, 0}).value());
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    ASSERT_EQ(decoded->num_vertices(), mesh.num_vertices());  // sequential keeps the vertex order
    EXPECT_LE((decoded->V - mesh.V).cwiseAbs().maxCoeff(), DracoQuantizationErrorBound(mesh, bits)) << bits;
  }
}

TEST(DracoCodecTest, FloatRoundingDominatesFarFromTheOrigin) {
  // Half a grid step alone is no bound: Draco rounds the coordinates to float, whose spacing near 2000 (1.2e-4) is
  // coarser than a 14-bit step over an extent of 1. The bound's float term covers it.
  const TriMesh mesh = Translated(MakeIcosphere(2, 0.5), 1000.0, -2000.0, 500.0);
  absl::StatusOr<TriMesh> decoded = DecodeDraco(EncodeDraco(mesh, {14, 0}).value());
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  const double extent = (mesh.V.colwise().maxCoeff() - mesh.V.colwise().minCoeff()).maxCoeff();
  const double error = (decoded->V - mesh.V).cwiseAbs().maxCoeff();  // sequential keeps the vertex order
  EXPECT_GT(error, extent / 16383.0 / 2.0);
  EXPECT_LE(error, DracoQuantizationErrorBound(mesh, 14));
}

TEST(DracoCodecTest, ErrorBoundFormula) {
  TriMesh mesh = MakeGrid(2, 2, 4.0, 1.0);  // extent 4, largest |coordinate| 4
  const double float_term = (4.0 + 4.0) * std::ldexp(1.0, -20);
  EXPECT_DOUBLE_EQ(DracoQuantizationErrorBound(mesh, 1), 4.0 / 1.0 / 2.0 + float_term);
  EXPECT_DOUBLE_EQ(DracoQuantizationErrorBound(mesh, 14), 4.0 / 16383.0 / 2.0 + float_term);
  EXPECT_EQ(DracoQuantizationErrorBound(mesh, 0), std::numeric_limits<double>::infinity());
  EXPECT_EQ(DracoQuantizationErrorBound(mesh, 31), std::numeric_limits<double>::infinity());
  EXPECT_EQ(DracoQuantizationErrorBound(TriMesh{}, 14), 0.0);
}

TEST(DracoCodecTest, RejectsInvalidOptions) {
  const TriMesh mesh = MakeIcosphere(1);
  for (int bits : {-1, 0, 31, 64}) {
    absl::StatusOr<std::string> bytes = EncodeDraco(mesh, {bits, 7});
    EXPECT_EQ(bytes.status().code(), absl::StatusCode::kInvalidArgument) << bits;
    EXPECT_THAT(bytes.status().message(), HasSubstr("position_quantization_bits"));
  }
  for (int level : {-1, 11}) {
    absl::StatusOr<std::string> bytes = EncodeDraco(mesh, {14, level});
    EXPECT_EQ(bytes.status().code(), absl::StatusCode::kInvalidArgument) << level;
    EXPECT_THAT(bytes.status().message(), HasSubstr("compression_level"));
  }
  // The upper end is left untested: Draco's encoder allocates memory in proportion to the quantisation grid
  // whatever the mesh size, gigabytes at 30 bits (docs/benchmarks.md, "Figures recorded from earlier
  // measurements").
  EXPECT_TRUE(EncodeDraco(mesh, {1, 0}).ok());
  EXPECT_TRUE(EncodeDraco(mesh, {20, 10}).ok());
}

TEST(DracoCodecTest, RefusesMeshesWithFatalIssues) {
  TriMesh bad_index = MakeIcosphere(1);
  bad_index.F(3, 1) = static_cast<int>(bad_index.num_vertices());
  EXPECT_THAT(EncodeDraco(bad_index).status().message(), HasSubstr("index_out_of_range"));

  TriMesh nan = MakeIcosphere(1);
  nan.V(5, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(EncodeDraco(nan).status().message(), HasSubstr("non_finite_coordinate"));

  EXPECT_EQ(EncodeDraco(TriMesh{}).status().code(), absl::StatusCode::kInvalidArgument);

  TriMesh huge = MakeIcosphere(1);
  huge.V(7, 0) = 1e300;  // finite as a double, infinite as Draco's float
  absl::Status status = EncodeDraco(huge).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("vertex 7"));
}

// Coordinates that fit in a float but not in Draco's float arithmetic over their bounding box (found by
// fuzz/draco_reader_fuzz): a side beyond float's range crashed Draco 1.5.5's encoder, and a side within rounding of
// it (-FLT_MAX to 1) decoded to infinities. A quarter of float's range is the limit.
TEST(DracoCodecTest, RefusesCoordinatesBeyondAQuarterOfFloatRange) {
  const double float_max = std::numeric_limits<float>::max();
  for (const auto& [low, high] : {std::pair{-3e38, 3e38}, std::pair{-float_max, 1.0}}) {
    TriMesh mesh = MakeIcosphere(1);
    mesh.V(2, 2) = low;
    mesh.V(9, 2) = high;
    for (int level : {0, 7}) {
      const absl::Status status = EncodeDraco(mesh, {14, level}).status();
      EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << low << " " << level;
      EXPECT_THAT(status.message(), HasSubstr("vertex 2 coordinate 2")) << low << " " << level;
    }
  }
  TriMesh mesh = MakeIcosphere(1);
  mesh.V(2, 2) = -float_max / 4;
  mesh.V(9, 2) = float_max / 4;
  for (int bits : {1, 14, 24}) {
    for (int level : {0, 7, 10}) {
      const absl::StatusOr<std::string> encoded = EncodeDraco(mesh, {bits, level});
      ASSERT_TRUE(encoded.ok()) << encoded.status();
      EXPECT_TRUE(DecodeDraco(*encoded).ok()) << bits << " " << level;
    }
  }
}

TEST(DracoCodecTest, ByteCap) {
  const std::string bytes = EncodeDraco(MakeIcosphere(2)).value();
  DracoDecodeOptions options;
  options.max_bytes = static_cast<int64_t>(bytes.size()) - 1;
  EXPECT_EQ(DecodeDraco(bytes, options).status().code(), absl::StatusCode::kResourceExhausted);
  options.max_bytes = static_cast<int64_t>(bytes.size());
  EXPECT_TRUE(DecodeDraco(bytes, options).ok());
}

TEST(DracoCodecTest, AppliesTheValidationPolicy) {
  const std::string bytes =
      EncodeDraco(ConcatenateMeshes(MakeIcosphere(1), Translated(MakeIcosphere(1), 3.0, 0.0, 0.0))).value();
  MeshReport report;
  EXPECT_TRUE(DecodeDraco(bytes, {}, &report).ok());
  EXPECT_EQ(report.num_components, 2);
  DracoDecodeOptions strict;
  strict.validation = ValidationPolicy::Strict();
  absl::Status status = DecodeDraco(bytes, strict).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("components"));
}

// --- Header pre-check, field by field, on streams of both methods -------------------------------------------

struct Streams {
  std::string sequential = EncodeDraco(MakeIcosphere(1), {14, 0}).value();
  std::string edgebreaker = EncodeDraco(MakeIcosphere(1), {14, 7}).value();
};

absl::Status Precheck(std::string bytes, size_t offset, uint8_t value, const DracoDecodeOptions& options = {}) {
  bytes[offset] = static_cast<char>(value);
  return PrecheckDracoHeader(bytes, options);
}

TEST(DracoPrecheckTest, AcceptsWhatEncodeDracoWrites) {
  const Streams s;
  EXPECT_EQ(s.sequential[8], draco::MESH_SEQUENTIAL_ENCODING);
  EXPECT_EQ(s.edgebreaker[8], draco::MESH_EDGEBREAKER_ENCODING);
  EXPECT_TRUE(PrecheckDracoHeader(s.sequential).ok());
  EXPECT_TRUE(PrecheckDracoHeader(s.edgebreaker).ok());
}

TEST(DracoPrecheckTest, RefusesBadHeaderFields) {
  const Streams s;
  for (const std::string& bytes : {s.sequential, s.edgebreaker}) {
    EXPECT_THAT(Precheck(bytes, 0, 'd').message(), HasSubstr("not a Draco stream"));
    EXPECT_THAT(Precheck(bytes, 5, 1).message(), HasSubstr("version 1.2"));   // older layout
    EXPECT_THAT(Precheck(bytes, 6, 1).message(), HasSubstr("version 2.1"));
    EXPECT_THAT(Precheck(bytes, 6, 3).message(), HasSubstr("version 2.3"));   // newer than Draco knows
    EXPECT_THAT(Precheck(bytes, 7, draco::POINT_CLOUD).message(), HasSubstr("point cloud"));
    EXPECT_THAT(Precheck(bytes, 7, 2).message(), HasSubstr("geometry type 2"));
    EXPECT_THAT(Precheck(bytes, 8, 2).message(), HasSubstr("encoding method 2"));
    EXPECT_THAT(Precheck(bytes, 10, 0x80).message(), HasSubstr("metadata"));
    EXPECT_THAT(Precheck(bytes, 9, 0x01).message(), HasSubstr("flags 0x1"));
    for (size_t length = 0; length < 11; ++length) {
      EXPECT_THAT(PrecheckDracoHeader(bytes.substr(0, length)).message(), HasSubstr("11-byte header")) << length;
    }
  }
  EXPECT_THAT(Precheck(s.edgebreaker, 11, draco::MESH_EDGEBREAKER_PREDICTIVE_ENCODING).message(),
              HasSubstr("edgebreaker traversal 1"));
  EXPECT_THAT(Precheck(s.sequential, 13, 2).message(), HasSubstr("connectivity method 2"));
}

TEST(DracoPrecheckTest, DeclaredCountsAgainstLimits) {
  const Streams s;  // icosphere(1): 42 vertices, 80 faces
  for (const std::string& bytes : {s.sequential, s.edgebreaker}) {
    DracoDecodeOptions options;
    options.limits.max_faces = 80;
    options.limits.max_vertices = 42;
    EXPECT_TRUE(PrecheckDracoHeader(bytes, options).ok());
    EXPECT_TRUE(DecodeDraco(bytes, options).ok());

    options.limits.max_faces = 79;
    absl::Status status = PrecheckDracoHeader(bytes, options);
    EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
    EXPECT_THAT(status.message(), HasSubstr("80 faces, over the cap of 79"));
    EXPECT_EQ(DecodeDraco(bytes, options).status(), status);

    options.limits.max_faces = 80;
    options.limits.max_vertices = 41;
    status = PrecheckDracoHeader(bytes, options);
    EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
    EXPECT_THAT(status.message(), HasSubstr("42 "));
    EXPECT_THAT(status.message(), HasSubstr("over the cap of 41"));
  }
}

TEST(DracoPrecheckTest, DecoderMemoryCap) {
  const Streams s;
  for (const std::string& bytes : {s.sequential, s.edgebreaker}) {
    DracoDecodeOptions options;
    options.max_decoder_bytes = 1000;  // the connectivity of 80 faces alone is estimated above this
    absl::Status status = PrecheckDracoHeader(bytes, options);
    EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
    EXPECT_THAT(status.message(), HasSubstr("bytes to decode"));
    // The smallest cap the connectivity fits under leaves no room for the position values.
    while (!PrecheckDracoHeader(bytes, options).ok()) options.max_decoder_bytes += 100;
    status = DecodeDraco(bytes, options).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
    EXPECT_THAT(status.message(), HasSubstr("1 attributes"));
  }
}

TEST(DracoPrecheckTest, DecodedPointsCountAgainstTheCapToo) {
  // Per-corner attributes make edgebreaker split every vertex: 42 declared vertices decode to 240 points.
  const std::string bytes =
      draco_test::Stream(MakeIcosphere(1), {draco::MESH_EDGEBREAKER_ENCODING, 12, false, 5, 1});
  DracoDecodeOptions options;
  options.limits.max_vertices = 100;
  EXPECT_TRUE(PrecheckDracoHeader(bytes, options).ok());
  const absl::Status status = DecodeDraco(bytes, options).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(status.message(), HasSubstr("240 points"));
}

TEST(DracoPrecheckTest, StreamsFromDracosOwnEncoderPass) {
  using draco_test::StreamOptions;
  const TriMesh mesh = MakeIcosphere(3);  // over 1000 faces: Draco picks the valence traversal at low speeds
  const std::vector<StreamOptions> variants = {
      {draco::MESH_SEQUENTIAL_ENCODING, 0, false},
      {draco::MESH_SEQUENTIAL_ENCODING, 12, true},
      {draco::MESH_EDGEBREAKER_ENCODING, 0, false, 5},
      {draco::MESH_EDGEBREAKER_ENCODING, 12, false, 0},
      {draco::MESH_EDGEBREAKER_ENCODING, 12, false, 0, 2},
      {draco::MESH_SEQUENTIAL_ENCODING, 12, true, 5, 2},
  };
  bool saw_valence = false;
  for (const StreamOptions& variant : variants) {
    const std::string bytes = draco_test::Stream(mesh, variant);
    if (variant.method == draco::MESH_EDGEBREAKER_ENCODING) {
      saw_valence |= bytes[11] == draco::MESH_EDGEBREAKER_VALENCE_ENCODING;
    }
    absl::StatusOr<TriMesh> decoded = DecodeDraco(bytes);
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_EQ(decoded->num_faces(), mesh.num_faces());
  }
  EXPECT_TRUE(saw_valence);
}

}  // namespace
}  // namespace meshae
