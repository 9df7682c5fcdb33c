#include "core/mesh/validation.h"

#include <limits>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/mesh/primitives.h"

namespace meshae {
namespace {

using ::testing::HasSubstr;

// The issues of one kind, as listed.
std::vector<MeshIssue> IssuesOf(const MeshReport& report, MeshIssueKind kind) {
  std::vector<MeshIssue> out;
  for (const MeshIssue& issue : report.issues)
    if (issue.kind == kind) out.push_back(issue);
  return out;
}

// Exactly one issue of `kind`, at `index`, and none of any other kind.
void ExpectOnlyIssue(const MeshReport& report, MeshIssueKind kind, int64_t index) {
  for (int k = 0; k < kNumMeshIssueKinds; ++k) {
    EXPECT_EQ(report.counts[k], k == static_cast<int>(kind) ? 1 : 0)
        << MeshIssueKindName(static_cast<MeshIssueKind>(k)) << "\n"
        << FormatReport(report);
  }
  const std::vector<MeshIssue> issues = IssuesOf(report, kind);
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].index, index);
  EXPECT_FALSE(issues[0].detail.empty());
}

TriMesh WithFace(TriMesh mesh, int a, int b, int c) {
  mesh.F.conservativeResize(mesh.F.rows() + 1, 3);
  mesh.F.row(mesh.F.rows() - 1) << a, b, c;
  return mesh;
}

TriMesh WithVertex(TriMesh mesh, double x, double y, double z) {
  mesh.V.conservativeResize(mesh.V.rows() + 1, 3);
  mesh.V.row(mesh.V.rows() - 1) << x, y, z;
  return mesh;
}

std::string Message(const absl::Status& status) { return std::string(status.message()); }

TEST(ValidationTest, PrimitivesAreClean) {
  const MeshReport sphere = InspectMesh(MakeIcosphere(3));
  EXPECT_TRUE(sphere.clean()) << FormatReport(sphere);
  EXPECT_TRUE(sphere.topology_checked);
  EXPECT_EQ(sphere.num_components, 1);
  EXPECT_EQ(sphere.num_boundary_edges, 0);
  EXPECT_EQ(sphere.num_vertices, 642);
  EXPECT_EQ(sphere.num_faces, 1280);
  EXPECT_TRUE(ValidateMesh(MakeIcosphere(3), ValidationPolicy::Strict()).ok());

  const MeshReport grid = InspectMesh(MakeGrid(7, 4));
  EXPECT_TRUE(grid.clean()) << FormatReport(grid);
  EXPECT_EQ(grid.num_components, 1);
  EXPECT_THAT(FormatReport(grid), HasSubstr("no problems found"));
}

TEST(ValidationTest, GridBoundaryHasTwiceTheSideCounts) {
  for (const auto& [nx, ny] : std::vector<std::pair<int, int>>{{1, 1}, {7, 4}, {10, 30}}) {
    EXPECT_EQ(InspectMesh(MakeGrid(nx, ny)).num_boundary_edges, 2 * (nx + ny)) << nx << " x " << ny;
  }
}

TEST(ValidationTest, ComponentsAreCounted) {
  const TriMesh two = ConcatenateMeshes(MakeIcosphere(2), MakeIcosphere(1, 0.5));
  const MeshReport report = InspectMesh(two);
  EXPECT_EQ(report.num_components, 2);
  EXPECT_TRUE(report.clean());  // several components are not an issue, only a policy choice
  const TriMesh three = ConcatenateMeshes(two, MakeGrid(2, 2));
  EXPECT_EQ(InspectMesh(three).num_components, 3);
}

TEST(ValidationTest, EmptyMesh) {
  ExpectOnlyIssue(InspectMesh(TriMesh{}), MeshIssueKind::kEmptyMesh, -1);
  TriMesh no_faces = MakeIcosphere(0);
  no_faces.F.resize(0, 3);
  const MeshReport report = InspectMesh(no_faces);
  EXPECT_EQ(report.count(MeshIssueKind::kEmptyMesh), 1);
  EXPECT_FALSE(report.topology_checked);
  EXPECT_EQ(ValidateMesh(TriMesh{}).code(), absl::StatusCode::kInvalidArgument);
}

TEST(ValidationTest, SizeCapsAreResourceExhausted) {
  InspectOptions options;
  options.limits.max_vertices = 11;
  ExpectOnlyIssue(InspectMesh(MakeIcosphere(0), options), MeshIssueKind::kTooManyVertices, -1);
  options.limits = {};
  options.limits.max_faces = 19;
  ExpectOnlyIssue(InspectMesh(MakeIcosphere(0), options), MeshIssueKind::kTooManyFaces, -1);

  ValidationPolicy policy;
  policy.inspect = options;
  const absl::Status status = ValidateMesh(MakeIcosphere(0), policy);
  EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(Message(status), HasSubstr("20 faces exceed the limit of 19"));
}

TEST(ValidationTest, NonFiniteCoordinate) {
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    TriMesh mesh = MakeIcosphere(1);
    mesh.V(17, 2) = bad;
    const MeshReport report = InspectMesh(mesh);
    ExpectOnlyIssue(report, MeshIssueKind::kNonFiniteCoordinate, 17);
    EXPECT_THAT(report.issues[0].detail, HasSubstr("vertex 17 has coordinate z"));
    EXPECT_EQ(ValidateMesh(mesh).code(), absl::StatusCode::kInvalidArgument);
  }
}

TEST(ValidationTest, IndexOutOfRange) {
  for (int bad : {-1, 42, std::numeric_limits<int>::max()}) {
    TriMesh mesh = MakeIcosphere(1);  // 42 vertices
    mesh.F(9, 1) = bad;
    const MeshReport report = InspectMesh(mesh);
    ExpectOnlyIssue(report, MeshIssueKind::kIndexOutOfRange, 9);
    EXPECT_FALSE(report.topology_checked);  // nothing else can be looked at safely
    const absl::Status status = ValidateMesh(mesh);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(Message(status), HasSubstr("face 9 refers to vertex"));
  }
}

TEST(ValidationTest, DegenerateFaces) {
  // Zero area: three collinear vertices, appended to a grid (face index 8).
  TriMesh flat = MakeGrid(2, 2);
  flat = WithVertex(WithVertex(WithVertex(flat, 5, 0, 0), 6, 0, 0), 7, 0, 0);
  flat = WithFace(flat, 9, 10, 11);
  MeshReport report = InspectMesh(flat);
  EXPECT_EQ(report.count(MeshIssueKind::kDegenerateFace), 1);
  ASSERT_EQ(IssuesOf(report, MeshIssueKind::kDegenerateFace).size(), 1u);
  EXPECT_EQ(IssuesOf(report, MeshIssueKind::kDegenerateFace)[0].index, 8);

  // A repeated vertex, as face 3 of a grid.
  TriMesh repeated = MakeGrid(2, 2);
  repeated.F.row(3) << repeated.F(3, 0), repeated.F(3, 0), repeated.F(3, 2);
  report = InspectMesh(repeated);
  ASSERT_EQ(IssuesOf(report, MeshIssueKind::kDegenerateFace).size(), 1u);
  EXPECT_EQ(IssuesOf(report, MeshIssueKind::kDegenerateFace)[0].index, 3);
  EXPECT_THAT(IssuesOf(report, MeshIssueKind::kDegenerateFace)[0].detail, HasSubstr("repeats a vertex"));

  // The threshold is relative to the mesh's scale: the same grid scaled by 1e-9 is still clean.
  TriMesh tiny = MakeGrid(4, 4, 1e-9, 1e-9);
  EXPECT_TRUE(InspectMesh(tiny).clean());
}

TEST(ValidationTest, DuplicateFace) {
  const TriMesh grid = MakeGrid(3, 3);
  // Same vertex set in another order and orientation: the later face is the duplicate.
  const TriMesh mesh = WithFace(grid, grid.F(4, 2), grid.F(4, 1), grid.F(4, 0));
  ExpectOnlyIssue(InspectMesh(mesh), MeshIssueKind::kDuplicateFace, grid.num_faces());
}

TEST(ValidationTest, UnreferencedVertex) {
  const TriMesh mesh = WithVertex(MakeIcosphere(1), 3, 3, 3);
  const MeshReport report = InspectMesh(mesh);
  ExpectOnlyIssue(report, MeshIssueKind::kUnreferencedVertex, 42);
  EXPECT_EQ(report.num_components, 1);  // an unreferenced vertex is no component
}

TEST(ValidationTest, NonManifoldEdge) {
  // A third face on the grid's interior edge (v00, v11) of its first cell (faces 0 and 1).
  const TriMesh grid = MakeGrid(2, 2);
  TriMesh mesh = WithVertex(grid, 0.2, 0.2, 1.0);
  mesh = WithFace(mesh, grid.F(0, 0), grid.F(0, 2), static_cast<int>(grid.num_vertices()));
  const MeshReport report = InspectMesh(mesh);
  ExpectOnlyIssue(report, MeshIssueKind::kNonManifoldEdge, 0);  // the first face on the edge
  EXPECT_THAT(IssuesOf(report, MeshIssueKind::kNonManifoldEdge)[0].detail, HasSubstr("shared by 3 faces"));
}

TEST(ValidationTest, NonManifoldVertex) {
  // Two triangles touching at vertex 2 only (a bowtie).
  TriMesh bowtie;
  bowtie.V.resize(5, 3);
  bowtie.V << 0, 0, 0, 1, 0, 0, 0.5, 1, 0, 0, 2, 0, 1, 2, 0;
  bowtie.F.resize(2, 3);
  bowtie.F << 0, 1, 2, 2, 4, 3;
  const MeshReport report = InspectMesh(bowtie);
  ExpectOnlyIssue(report, MeshIssueKind::kNonManifoldVertex, 2);
  EXPECT_EQ(report.num_components, 1);

  // Two cones sharing their apex (vertex 0): each fan is closed, together they are not one.
  TriMesh cones;
  cones.V.resize(7, 3);
  cones.V << 0, 0, 0, 1, 0, 1, -1, 1, 1, -1, -1, 1, 1, 0, -1, -1, 1, -1, -1, -1, -1;
  cones.F.resize(6, 3);
  cones.F << 0, 1, 2, 0, 2, 3, 0, 3, 1, 0, 5, 4, 0, 6, 5, 0, 4, 6;
  ExpectOnlyIssue(InspectMesh(cones), MeshIssueKind::kNonManifoldVertex, 0);
}

TEST(ValidationTest, StrictRefusesWhatLenientTolerates) {
  const TriMesh grid = MakeGrid(3, 3);
  const std::vector<std::pair<TriMesh, std::string>> cases = {
      {WithFace(grid, grid.F(2, 0), grid.F(2, 1), grid.F(2, 2)), "duplicate_face"},
      {WithVertex(grid, 9, 9, 9), "unreferenced_vertex"},
      {WithFace(grid, grid.F(0, 0), grid.F(0, 0), grid.F(0, 1)), "degenerate_face"},
      {ConcatenateMeshes(MakeIcosphere(1), MakeIcosphere(1, 0.5)), "2 connected components"},
  };
  for (const auto& [mesh, expected] : cases) {
    EXPECT_TRUE(ValidateMesh(mesh, ValidationPolicy::Lenient()).ok()) << expected;
    const absl::Status status = ValidateMesh(mesh, ValidationPolicy::Strict());
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << expected;
    EXPECT_THAT(Message(status), HasSubstr(expected));
  }

  // One refusal at a time.
  ValidationPolicy policy;
  policy.allow_duplicate_faces = false;
  EXPECT_FALSE(ValidateMesh(cases[0].first, policy).ok());
  EXPECT_TRUE(ValidateMesh(cases[1].first, policy).ok());
  policy = {};
  policy.allow_non_manifold = false;
  const TriMesh fin =
      WithFace(WithVertex(grid, 0.2, 0.2, 1.0), grid.F(0, 0), grid.F(0, 2), static_cast<int>(grid.num_vertices()));
  EXPECT_THAT(Message(ValidateMesh(fin, policy)), HasSubstr("non_manifold_edge"));
  EXPECT_TRUE(ValidateMesh(cases[0].first, policy).ok());
}

TEST(ValidationTest, AlwaysFatalKindsIgnoreThePolicy) {
  TriMesh mesh = MakeIcosphere(1);
  mesh.V(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(ValidateMesh(mesh, ValidationPolicy::Lenient()).ok());
  for (int k = 0; k < kNumMeshIssueKinds; ++k) {
    const auto kind = static_cast<MeshIssueKind>(k);
    const bool fatal = kind == MeshIssueKind::kEmptyMesh || kind == MeshIssueKind::kTooManyVertices ||
                       kind == MeshIssueKind::kTooManyFaces || kind == MeshIssueKind::kNonFiniteCoordinate ||
                       kind == MeshIssueKind::kIndexOutOfRange;
    EXPECT_EQ(IsAlwaysFatal(kind), fatal) << MeshIssueKindName(kind);
  }
}

TEST(ValidationTest, KindNamesAreDistinct) {
  std::set<std::string> names;
  for (int k = 0; k < kNumMeshIssueKinds; ++k) names.insert(MeshIssueKindName(static_cast<MeshIssueKind>(k)));
  EXPECT_EQ(names.size(), static_cast<size_t>(kNumMeshIssueKinds));
  EXPECT_EQ(names.count("unknown"), 0u);
}

// A million issues: all counted, max_listed_per_kind listed, and the error says how many there are.
TEST(ValidationTest, HostileReportsStaySmall) {
  constexpr int64_t kExtra = 1'000'000;
  TriMesh mesh = MakeIcosphere(0);
  mesh.V.conservativeResize(mesh.V.rows() + kExtra, 3);
  mesh.V.bottomRows(kExtra).setConstant(2.0);
  const MeshReport report = InspectMesh(mesh);
  EXPECT_EQ(report.count(MeshIssueKind::kUnreferencedVertex), kExtra);
  EXPECT_EQ(IssuesOf(report, MeshIssueKind::kUnreferencedVertex).size(), 16u);
  EXPECT_EQ(report.issues.size(), 16u);
  EXPECT_EQ(report.issues.front().index, 12);  // the first ones, in order

  InspectOptions options;
  options.max_listed_per_kind = 3;
  EXPECT_EQ(InspectMesh(mesh, options).issues.size(), 3u);

  ValidationPolicy strict = ValidationPolicy::Strict();
  const absl::Status status = ValidateMesh(mesh, strict);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(status), HasSubstr("(1000000 problems in all)"));
  EXPECT_LT(status.message().size(), 1000u);
}

// Fewer refused issues than the list holds, more than the message shows: the total is still given.
TEST(ValidationTest, MessageGivesTheTotalWhenItShowsOnlySome) {
  TriMesh mesh = MakeIcosphere(0);
  mesh.V.conservativeResize(mesh.V.rows() + 8, 3);
  mesh.V.bottomRows(8).setConstant(2.0);
  const absl::Status status = ValidateMesh(mesh, ValidationPolicy::Strict());
  EXPECT_THAT(Message(status), HasSubstr("(8 problems in all)"));

  mesh.V.conservativeResize(mesh.V.rows() - 5, 3);  // 3 issues: all shown, no total needed
  EXPECT_THAT(Message(ValidateMesh(mesh, ValidationPolicy::Strict())), ::testing::Not(HasSubstr("in all")));
}

TEST(ValidationTest, FormatReportNamesCountsAndIssues) {
  TriMesh mesh = WithVertex(MakeGrid(2, 2), 4, 4, 4);
  const std::string text = FormatReport(InspectMesh(mesh));
  EXPECT_THAT(text, HasSubstr("10 vertices, 8 faces, 1 component(s), 8 boundary edges"));
  EXPECT_THAT(text, HasSubstr("unreferenced_vertex: 1"));
  EXPECT_THAT(text, HasSubstr("vertex 9 is in no face"));

  TriMesh broken = MakeGrid(2, 2);
  broken.F(0, 0) = 100;
  EXPECT_THAT(FormatReport(InspectMesh(broken)), HasSubstr("index_out_of_range: 1 (fatal)"));
  EXPECT_THAT(FormatReport(InspectMesh(broken)), HasSubstr("topology not analysed"));
}

}  // namespace
}  // namespace meshae
