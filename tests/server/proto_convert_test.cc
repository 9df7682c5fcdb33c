#include "server/proto_convert.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "core/mesh/draco_codec.h"
#include "core/mesh/primitives.h"

namespace meshae::server {
namespace {

namespace pb = meshae::v1;

pb::LatentCode Code(int rows, int cols, int values) {
  pb::LatentCode code;
  code.set_model("m");
  code.set_model_version(3);
  code.set_rows(rows);
  code.set_cols(cols);
  for (int i = 0; i < values; ++i) code.add_values(static_cast<float>(i));
  return code;
}

TEST(ProtoConvertTest, CodeRoundTripIsRowMajor) {
  auto code = CodeFromProto(Code(2, 3, 6), 100);
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(code->model, "m");
  EXPECT_EQ(code->model_version, 3);
  EXPECT_EQ(code->values(1, 0), 3.0);
  pb::LatentCode back;
  CodeToProto(*code, &back);
  EXPECT_EQ(back.SerializeAsString(), Code(2, 3, 6).SerializeAsString());
}

TEST(ProtoConvertTest, RefusesBadCodes) {
  EXPECT_EQ(CodeFromProto(Code(2, 3, 5), 100).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeFromProto(Code(0, 3, 0), 100).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeFromProto(Code(-1, -3, 3), 100).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeFromProto(Code(20, 10, 200), 100).status().code(), absl::StatusCode::kInvalidArgument);
  // rows * cols overflowing int32 must not wrap around.
  EXPECT_EQ(CodeFromProto(Code(1 << 20, 1 << 12, 0), int64_t{1} << 40).status().code(),
            absl::StatusCode::kInvalidArgument);
  pb::LatentCode nan = Code(1, 2, 2);
  nan.set_values(1, std::numeric_limits<float>::quiet_NaN());
  auto status = CodeFromProto(nan, 100).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("row 0, col 1"), absl::string_view::npos) << status;
}

TEST(ProtoConvertTest, PositionBits) {
  pb::DracoOptions draco;
  EXPECT_EQ(*PositionBits(draco), 14);
  draco.set_position_bits(8);
  EXPECT_EQ(*PositionBits(draco), 8);
  draco.set_position_bits(24);
  EXPECT_EQ(*PositionBits(draco), 24);
  for (int bad : {-1, 1, 7, 25, 30, 1000}) {
    draco.set_position_bits(bad);
    EXPECT_EQ(PositionBits(draco).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}

TEST(ProtoConvertTest, MeshRoundTripAndCaps) {
  const TriMesh sphere = MakeIcosphere(2);
  auto bytes = MeshToDraco(sphere, 14);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  pb::Mesh mesh;
  mesh.set_draco(*bytes);
  ConvertOptions options;
  auto decoded = MeshFromProto(mesh, options);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->num_vertices(), sphere.num_vertices());
  EXPECT_EQ(decoded->F, sphere.F);  // sequential encoding keeps the order
  EXPECT_LT((decoded->V - sphere.V).cwiseAbs().maxCoeff(), DracoQuantizationErrorBound(sphere, 14));

  ConvertOptions small = options;
  small.limits.max_vertices = sphere.num_vertices() - 1;
  EXPECT_FALSE(MeshFromProto(mesh, small).ok());
  ConvertOptions few_bytes = options;
  few_bytes.max_draco_bytes = 16;
  EXPECT_EQ(MeshFromProto(mesh, few_bytes).status().code(), absl::StatusCode::kResourceExhausted);

  pb::Mesh empty;
  auto status = MeshFromProto(empty, options, "source").status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(), "source is empty");
  pb::Mesh garbage;
  garbage.set_draco("DRACO-not-really-a-mesh");
  EXPECT_EQ(MeshFromProto(garbage, options).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ProtoConvertTest, Normalization) {
  SimilarityTransform t;
  t.center = Eigen::RowVector3d(1, 2, 3);
  t.scale = 0.5;
  pb::Normalization n;
  NormalizationToProto(t, &n);
  auto back = NormalizationFromProto(n);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->center, t.center);
  EXPECT_EQ(back->scale, 0.5);
  n.set_scale(0);
  EXPECT_EQ(NormalizationFromProto(n).status().code(), absl::StatusCode::kInvalidArgument);
  n.set_scale(1);
  n.set_center_y(std::numeric_limits<double>::infinity());
  EXPECT_EQ(NormalizationFromProto(n).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ProtoConvertTest, Operation) {
  OperationStatus status;
  status.id = "op-1";
  status.model_name = "m";
  status.state = OperationState::kFailed;
  status.error = absl::NotFoundError("no shape");
  pb::Operation op;
  OperationToProto(status, &op);
  EXPECT_EQ(op.state(), pb::Operation::FAILED);
  EXPECT_TRUE(op.done());
  EXPECT_EQ(op.error_code(), 5);
  EXPECT_EQ(op.error_message(), "no shape");
  EXPECT_EQ(op.eta_seconds(), -1);
  EXPECT_FALSE(op.has_result());

  status.state = OperationState::kSucceeded;
  status.error = absl::OkStatus();
  status.result_version = 4;
  op.Clear();
  OperationToProto(status, &op);
  EXPECT_EQ(op.result().name(), "m");
  EXPECT_EQ(op.result().version(), 4);
  EXPECT_EQ(op.error_code(), 0);
}

}  // namespace
}  // namespace meshae::server
