#include "core/mesh/mesh_io.h"

#include <stdlib.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"
#include "core/mesh/primitives.h"
#include "spdlog/sinks/ostream_sink.h"
#include "spdlog/spdlog.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// Every test gets its own directory, removed afterwards.
class MeshIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = (fs::path(::testing::TempDir()) / "mesh_io_test_XXXXXX").string();
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string WriteFile(const std::string& name, const std::string& bytes) const {
    std::ofstream(Path(name), std::ios::binary) << bytes;
    return Path(name);
  }
  std::string ReadFile(const std::string& path) const {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  std::vector<std::string> ListDir() const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_)) names.push_back(entry.path().filename().string());
    return names;
  }

  fs::path dir_;
};

TriMesh Translated(TriMesh mesh, double dx) {
  mesh.V.col(0).array() += dx;
  return mesh;
}

// Coordinates that are not short decimals, so that exactness means something.
std::vector<std::pair<std::string, TriMesh>> TestMeshes() {
  return {{"sphere", MakeIcosphere(2, 1.7)},
          {"grid", MakeGrid(5, 3, 1.0 / 3.0, 0.7)},
          {"two_components", ConcatenateMeshes(MakeIcosphere(1), Translated(MakeIcosphere(1, 0.5), 2.9))}};
}

struct FormatCase {
  const char* name;
  const char* extension;
  bool binary;
  enum Fidelity { kExact, kFloat32, kDraco } fidelity;
  bool reconnected;  // STL: vertices rebuilt from corners, so compared through the faces
};

void PrintTo(const FormatCase& format, std::ostream* os) { *os << format.name; }

class MeshIoRoundTripTest : public MeshIoTest, public ::testing::WithParamInterface<FormatCase> {};

// Corner by corner: the same faces in the same order, on vertices within `tolerance` (relative), and the
// corner -> vertex relation a bijection between the two vertex sets, i.e. the same topology.
void ExpectSameFacesAndTopology(const TriMesh& expected, const TriMesh& actual, double tolerance) {
  ASSERT_EQ(actual.num_faces(), expected.num_faces());
  ASSERT_EQ(actual.num_vertices(), expected.num_vertices());
  std::map<int, int> forward, backward;
  for (int64_t f = 0; f < expected.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int e = expected.F(f, k), a = actual.F(f, k);
      ASSERT_TRUE(forward.emplace(e, a).first->second == a) << "vertex " << e << " split at face " << f;
      ASSERT_TRUE(backward.emplace(a, e).first->second == e) << "vertices merged into " << a << " at face " << f;
      for (int c = 0; c < 3; ++c) {
        ASSERT_NEAR(actual.V(a, c), expected.V(e, c), tolerance * std::max(1.0, std::abs(expected.V(e, c))))
            << "face " << f << " corner " << k;
      }
    }
  }
}

TEST_P(MeshIoRoundTripTest, PreservesEveryTestMesh) {
  const FormatCase& format = GetParam();
  for (const auto& [name, mesh] : TestMeshes()) {
    SCOPED_TRACE(name);
    const std::string path = Path(absl::StrCat(name, format.extension));
    MeshWriteOptions write_options;
    write_options.binary = format.binary;
    ASSERT_TRUE(WriteMesh(path, mesh, write_options).ok()) << WriteMesh(path, mesh, write_options);

    MeshReadInfo info;
    absl::StatusOr<TriMesh> read = ReadMesh(path, {}, &info);
    ASSERT_TRUE(read.ok()) << read.status();
    EXPECT_EQ(info.polygons_triangulated, 0);
    const MeshReport original = InspectMesh(mesh);
    EXPECT_EQ(info.report.num_components, original.num_components);
    EXPECT_EQ(info.report.num_boundary_edges, original.num_boundary_edges);
    EXPECT_TRUE(info.report.clean()) << FormatReport(info.report);

    switch (format.fidelity) {
      case FormatCase::kExact:
        if (format.reconnected) {
          ExpectSameFacesAndTopology(mesh, *read, 0.0);
        } else {
          EXPECT_TRUE((read->V.array() == mesh.V.array()).all());
          EXPECT_TRUE((read->F.array() == mesh.F.array()).all());
        }
        break;
      case FormatCase::kFloat32:
        ExpectSameFacesAndTopology(mesh, *read, std::ldexp(1.0, -24));  // float32 rounding, relative
        break;
      case FormatCase::kDraco: {
        // Draco reorders vertices and faces: each decoded vertex must lie within the quantisation bound of an
        // original one.
        ASSERT_EQ(read->num_vertices(), mesh.num_vertices());
        ASSERT_EQ(read->num_faces(), mesh.num_faces());
        const double bound =
            std::sqrt(3.0) * DracoQuantizationErrorBound(mesh, write_options.draco.position_quantization_bits);
        for (int64_t v = 0; v < read->num_vertices(); ++v) {
          const double nearest = (mesh.V.rowwise() - read->V.row(v)).rowwise().norm().minCoeff();
          ASSERT_LE(nearest, bound) << "vertex " << v;
        }
        break;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Formats, MeshIoRoundTripTest,
                         ::testing::Values(FormatCase{"off", ".off", false, FormatCase::kExact, false},
                                           FormatCase{"obj", ".obj", false, FormatCase::kExact, false},
                                           FormatCase{"ply_ascii", ".ply", false, FormatCase::kExact, false},
                                           FormatCase{"ply_binary", ".ply", true, FormatCase::kExact, false},
                                           FormatCase{"stl_ascii", ".stl", false, FormatCase::kExact, true},
                                           FormatCase{"stl_binary", ".stl", true, FormatCase::kFloat32, true},
                                           FormatCase{"drc", ".drc", true, FormatCase::kDraco, false}),
                         [](const ::testing::TestParamInfo<FormatCase>& info) { return std::string(info.param.name); });

// meshae writes and reads these formats itself; OpenMesh (a common reader) must accept what it writes.
TEST_F(MeshIoTest, OpenMeshReadsWhatMeshaeWrites) {
  const TriMesh mesh = MakeIcosphere(2);
  for (const auto& [extension, binary] : std::vector<std::pair<std::string, bool>>{
           {".off", false}, {".obj", false}, {".ply", false}, {".ply", true}, {".stl", false}, {".stl", true}}) {
    SCOPED_TRACE(absl::StrCat(extension, binary ? " binary" : " ascii"));
    const std::string path = Path(absl::StrCat("interop", binary ? "_bin" : "", extension));
    MeshWriteOptions options;
    options.binary = binary;
    ASSERT_TRUE(WriteMesh(path, mesh, options).ok());
    OpenMesh::PolyMesh_ArrayKernelT<> om;
    OpenMesh::IO::Options om_options;
    ASSERT_TRUE(OpenMesh::IO::read_mesh(om, path, om_options));
    ASSERT_EQ(static_cast<int64_t>(om.n_vertices()), mesh.num_vertices());
    ASSERT_EQ(static_cast<int64_t>(om.n_faces()), mesh.num_faces());
    if (extension == ".stl") continue;  // vertex order rebuilt from corners
    for (const auto& vh : om.vertices()) {
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(om.point(vh)[c], mesh.V(vh.idx(), c), 1e-6);
    }
  }
}

TEST_F(MeshIoTest, ExtensionIsCaseInsensitive) {
  const TriMesh mesh = MakeIcosphere(1);
  ASSERT_TRUE(WriteMesh(Path("UPPER.OFF"), mesh).ok());
  absl::StatusOr<TriMesh> read = ReadMesh(Path("UPPER.OFF"));
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->num_faces(), mesh.num_faces());
  EXPECT_EQ(*MeshFormatFromPath("a/b.c/Mesh.Ply"), MeshFormat::kPly);
  EXPECT_EQ(*MeshFormatFromPath("x.DRC"), MeshFormat::kDraco);
  EXPECT_STREQ(MeshFormatName(MeshFormat::kStl), "STL");
  EXPECT_EQ(SupportedMeshExtensions(), (std::vector<std::string>{".off", ".obj", ".ply", ".stl", ".drc"}));
}

TEST_F(MeshIoTest, UnknownOrMissingExtensionIsRefused) {
  for (const std::string path : {"mesh.xyz", "mesh", "dir.off/mesh", "mesh.off.bak"}) {
    const absl::StatusOr<MeshFormat> format = MeshFormatFromPath(path);
    ASSERT_FALSE(format.ok()) << path;
    EXPECT_EQ(format.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(format.status().message()), HasSubstr(path));
  }
  const std::string path = WriteFile("mesh.xyz", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(ReadMesh(path).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WriteMesh(Path("out.xyz"), MakeIcosphere(0)).code(), absl::StatusCode::kInvalidArgument);
}

// A quad and a pentagon sharing an edge: fanned from their first corners, counted and logged.
TEST_F(MeshIoTest, PolygonsAreFanTriangulatedAndReported) {
  const std::string off = WriteFile("polygons.off",
                                    "OFF\n7 2 0\n"
                                    "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n3 0.5 0\n2 1 0\n"
                                    "4 0 1 2 3\n5 1 4 5 6 2\n");
  std::ostringstream log;
  const std::shared_ptr<spdlog::logger> previous = spdlog::default_logger();
  spdlog::set_default_logger(
      std::make_shared<spdlog::logger>("capture", std::make_shared<spdlog::sinks::ostream_sink_st>(log)));
  MeshReadInfo info;
  absl::StatusOr<TriMesh> read = ReadMesh(off, {}, &info);
  spdlog::set_default_logger(previous);

  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(info.polygons_triangulated, 2);
  FaceMatrix expected(5, 3);
  expected << 0, 1, 2, 0, 2, 3, 1, 4, 5, 1, 5, 6, 1, 6, 2;
  EXPECT_TRUE((read->F.array() == expected.array()).all()) << read->F;
  EXPECT_TRUE(info.report.clean()) << FormatReport(info.report);
  EXPECT_THAT(log.str(), HasSubstr("fan-triangulated 2 polygons"));
  EXPECT_THAT(log.str(), HasSubstr("polygons.off"));

  // The same polygons in the other formats that have them.
  const std::string obj = WriteFile("polygons.obj",
                                    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 3 0.5 0\nv 2 1 0\n"
                                    "f 1 2 3 4\nf 2 5 6 7 3\n");
  const std::string ply = WriteFile("polygons.ply",
                                    "ply\nformat ascii 1.0\nelement vertex 7\nproperty float x\nproperty float y\n"
                                    "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
                                    "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n3 0.5 0\n2 1 0\n"
                                    "4 0 1 2 3\n5 1 4 5 6 2\n");
  for (const std::string& path : {obj, ply}) {
    read = ReadMesh(path, {}, &info);
    ASSERT_TRUE(read.ok()) << read.status();
    EXPECT_EQ(info.polygons_triangulated, 2) << path;
    EXPECT_TRUE((read->F.array() == expected.array()).all()) << path;
  }
}

// Faces OpenMesh 9.0 drops (repeated vertex) or detaches by duplicating vertices (non-manifold, duplicate) are
// kept as written; validation reports them.
TEST_F(MeshIoTest, FacesOpenMeshWouldDropAreKeptAndReported) {
  const std::string path = WriteFile("awkward.off",
                                     "OFF\n5 5 0\n0 0 0\n1 0 0\n0 1 0\n0 -1 0\n0 0 1\n"
                                     "3 0 1 2\n3 1 0 3\n3 0 1 4\n"  // edge (0, 1) in three faces
                                     "3 0 0 2\n"                    // repeated vertex
                                     "3 2 1 0\n");                  // duplicate of the first
  MeshReadInfo info;
  absl::StatusOr<TriMesh> read = ReadMesh(path, {}, &info);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->num_vertices(), 5);
  EXPECT_EQ(read->num_faces(), 5);
  EXPECT_EQ(info.report.count(MeshIssueKind::kNonManifoldEdge), 1);
  EXPECT_EQ(info.report.count(MeshIssueKind::kDegenerateFace), 1);
  EXPECT_EQ(info.report.count(MeshIssueKind::kDuplicateFace), 1);

  MeshReadOptions strict;
  strict.validation = ValidationPolicy::Strict();
  const absl::Status status = ReadMesh(path, strict).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr(path));
}

// Three triangles on one edge and a repeated triangle, as binary STL: every facet is kept.
TEST_F(MeshIoTest, StlKeepsNonManifoldAndDuplicateFacets) {
  TriMesh mesh;
  mesh.V.resize(5, 3);
  mesh.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1;
  mesh.F.resize(4, 3);
  mesh.F << 0, 1, 2, 1, 0, 3, 0, 1, 4, 0, 1, 2;
  for (bool binary : {false, true}) {
    MeshWriteOptions options;
    options.binary = binary;
    ASSERT_TRUE(WriteMesh(Path("nm.stl"), mesh, options).ok());
    MeshReadInfo info;
    absl::StatusOr<TriMesh> read = ReadMesh(Path("nm.stl"), {}, &info);
    ASSERT_TRUE(read.ok()) << read.status();
    EXPECT_TRUE((read->F.array() == mesh.F.array()).all());
    EXPECT_EQ(info.report.count(MeshIssueKind::kNonManifoldEdge), 1);
    EXPECT_EQ(info.report.count(MeshIssueKind::kDuplicateFace), 1);
  }
}

// Documented STL behaviour: corners at one position become one vertex, so coincident vertices are fused and
// vertices in no face are lost; -0 and 0 are one position.
TEST_F(MeshIoTest, StlMergesCornersWithEqualCoordinates) {
  TriMesh mesh;
  mesh.V.resize(6, 3);
  mesh.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 0, 0,  // vertex 3 coincides with vertex 1
      -0.0, 0, 0,                                // and vertex 4 with vertex 0 (negative zero)
      5, 5, 5;                                   // in no face
  mesh.F.resize(2, 3);
  mesh.F << 0, 1, 2, 4, 2, 3;
  ASSERT_TRUE(WriteMesh(Path("seam.stl"), mesh).ok());
  absl::StatusOr<TriMesh> read = ReadMesh(Path("seam.stl"));
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->num_vertices(), 3);
  FaceMatrix expected(2, 3);
  expected << 0, 1, 2, 0, 2, 1;
  EXPECT_TRUE((read->F.array() == expected.array()).all()) << read->F;
}

TEST_F(MeshIoTest, AsciiVariantsAreRead) {
  const char* cases[][2] = {
      // comments, counts on the keyword line, CRLF, a byte-order mark
      {"variants.off", "\xEF\xBB\xBFOFF 3 1 0\r\n# comment\r\n0 0 0\r\n1 0 0 # trailing\r\n0 1 0\r\n3 0 1 2\r\n"},
      // per-vertex and per-face colours
      {"colours.off", "COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2 1 0 0\n"},
      // texture coordinates, normals, groups, materials, negative (relative) indices
      {"extras.obj",
       "mtllib a.mtl\no thing\nv 0 0 0\nv 1 0 0\nvt 0 0\nvn 0 0 1\ng g1\nusemtl m\ns off\nv 0 1 0\n"
       "f -3/1/1 -2/1/1 -1/1/1\n"},
      {"slashes.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\nl 1 2\n"},
      // extra vertex properties, an extra face property and an extra element
      {"extras.ply",
       "ply\nformat ascii 1.0\ncomment c\nobj_info o\nelement vertex 3\nproperty double x\nproperty double y\n"
       "property double z\nproperty uchar red\nelement face 1\nproperty uchar flags\n"
       "property list uchar uint vertex_index\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n"
       "end_header\n0 0 0 1\n1 0 0 2\n0 1 0 3\n7 3 0 1 2\n0 1\n"},
      {"named.stl",
       "solid named part\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
       "endloop\nendfacet\nendsolid named part\n"},
  };
  for (const auto& [name, text] : cases) {
    absl::StatusOr<TriMesh> read = ReadMesh(WriteFile(name, text));
    ASSERT_TRUE(read.ok()) << name << ": " << read.status();
    EXPECT_EQ(read->num_vertices(), 3) << name;
    ASSERT_EQ(read->num_faces(), 1) << name;
    EXPECT_EQ(read->F.row(0), Eigen::RowVector3i(0, 1, 2)) << name;
    EXPECT_EQ(read->V.row(2), Eigen::RowVector3d(0, 1, 0)) << name;
  }
}

// Big-endian binary PLY with float32 coordinates, an extra element before the vertices and an extra list.
TEST_F(MeshIoTest, BigEndianBinaryPlyIsRead) {
  std::string bytes =
      "ply\nformat binary_big_endian 1.0\nelement material 1\nproperty list uchar uchar name\n"
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nproperty list ushort short extra\nend_header\n";
  auto be = [&bytes](uint64_t v, int size) {
    for (int i = size - 1; i >= 0; --i) bytes.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  };
  auto be_float = [&be](float f) {
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    be(bits, 4);
  };
  for (int c : {2, int{'a'}, int{'b'}}) be(c, 1);  // material: a list of two uchars
  for (float v : {0.f, 0.f, 0.f, 0.5f, 0.f, 0.f, 0.f, 0.25f, 0.f}) be_float(v);
  be(3, 1);
  for (int i : {0, 1, 2}) be(i, 4);
  be(1, 2);  // extra: a list of one short
  be(0xfffe, 2);
  absl::StatusOr<TriMesh> read = ReadMesh(WriteFile("be.ply", bytes));
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->V.row(1), Eigen::RowVector3d(0.5, 0, 0));
  EXPECT_EQ(read->V.row(2), Eigen::RowVector3d(0, 0.25, 0));
  EXPECT_EQ(read->F.row(0), Eigen::RowVector3i(0, 1, 2));
}

struct Malformed {
  const char* name;
  std::string bytes;
  absl::StatusCode code;
  const char* message;  // expected in the status message
};

std::string BinaryStl(uint32_t declared, int triangles) {
  std::string bytes(80, ' ');
  for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<char>((declared >> (8 * i)) & 0xff));
  bytes.append(50 * triangles, '\0');
  return bytes;
}

std::string BinaryPlyHeader(const std::string& vertex_count, const std::string& face_count,
                            const char* list_count_type) {
  return absl::StrCat("ply\nformat binary_little_endian 1.0\nelement vertex ", vertex_count,
                      "\nproperty float x\nproperty float y\nproperty float z\nelement face ", face_count,
                      "\nproperty list ", list_count_type, " int vertex_indices\nend_header\n");
}

std::string Garbage(size_t n, uint32_t seed) {
  std::mt19937 random(seed);
  std::string bytes(n, '\0');
  for (char& c : bytes) c = static_cast<char>(random());
  return bytes;
}

// What OpenMesh 9.0 does with each of these is noted beside it; meshae returns a status naming the problem.
std::vector<Malformed> MalformedFiles() {
  using C = absl::StatusCode;
  const std::string tri = "3 1 0\n0 0 0\n1 0 0\n0 1 0\n";
  // Files shorter than their declared counts could fill are refused before parsing ("truncated"); a comment
  // makes these long enough to reach the error they are about.
  const std::string pad = "# padding padding padding\n";
  return {
      {"empty.off", "", C::kInvalidArgument, "empty input"},
      {"empty.obj", "", C::kInvalidArgument, "empty input"},
      {"empty.ply", "", C::kInvalidArgument, "empty input"},
      {"empty.stl", "", C::kInvalidArgument, "empty input"},
      {"blank.off", "\n\n# only a comment\n", C::kInvalidArgument, "no OFF header"},
      {"not_off.off", "PLY\n3 1 0\n", C::kInvalidArgument, "expected an OFF header"},
      {"binary.off", "OFF BINARY\n", C::kInvalidArgument, "binary OFF"},
      {"4d.off", "4OFF\n", C::kInvalidArgument, "unsupported OFF variant"},
      {"no_counts.off", "OFF\n", C::kInvalidArgument, "no counts"},
      {"bad_counts.off", "OFF\nthree 1 0\n", C::kInvalidArgument, "counts"},
      // OpenMesh: bad_alloc (an uncaught exception) from a 30-byte file.
      {"huge_counts.off", "OFF\n1000000000 1000000000 0\n0 0 0\n", C::kResourceExhausted, "1000000000 vertices"},
      {"negative_count.off", "OFF\n-3 1 0\n" + tri.substr(6), C::kInvalidArgument, "negative count"},
      {"counts_beyond_size.off", "OFF\n1000 1000 0\n0 0 0\n", C::kInvalidArgument, "truncated"},
      // OpenMesh: success with 3 of the 4 vertices and no face.
      {"truncated_vertices.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1", C::kInvalidArgument,
       "declares 4 vertices and 2 faces, but only 15 bytes follow"},
      {"short_vertex.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1\n3 0 1 2\n" + pad, C::kInvalidArgument,
       "line 5: vertex 2 has 2 values"},
      {"truncated_faces.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n" + pad, C::kInvalidArgument,
       "truncated: the file ends after 1 of 2 faces"},
      {"truncated_face.off", "OFF\n" + tri + "3 0 1\n" + pad, C::kInvalidArgument, "face 0 declares 3 corners"},
      // OpenMesh: bad_alloc.
      {"huge_corner_count.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2000000000 0 1 2\n", C::kInvalidArgument,
       "face 0 declares 2000000000 corners"},
      {"negative_corner_count.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n-5 0 1 2\n", C::kInvalidArgument,
       "corner count of at least 3"},
      {"two_corners.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n" + pad, C::kInvalidArgument,
       "corner count of at least 3"},
      // OpenMesh: the face is dropped, read_mesh succeeds.
      {"index_out_of_range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", C::kInvalidArgument,
       "face 0 refers to vertex 7"},
      {"negative_index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", C::kInvalidArgument, "refers to vertex -1"},
      // OpenMesh: uninitialised coordinates, success.
      {"nan.off", "OFF\n3 1 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", C::kInvalidArgument,
       "vertex 0 has coordinate x = nan"},
      {"inf.off", "OFF\n3 1 0\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n", C::kInvalidArgument,
       "vertex 1 has coordinate y = inf"},
      {"word.off", "OFF\n3 1 0\nabc 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", C::kInvalidArgument,
       "expected a number, found 'abc'"},
      {"overflow.off", "OFF\n3 1 0\n1e999 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", C::kInvalidArgument,
       "expected a number, found '1e999'"},
      {"two_vertices_per_line.off", "OFF\n2 0 0\n0 0 0 1 0 0\n", C::kInvalidArgument, "vertex 0 has 6 values"},
      {"trailing.off", "OFF\n" + tri + "3 0 1 2\n3 0 1 2\n", C::kInvalidArgument, "after the last face"},
      {"no_faces.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", C::kInvalidArgument, "empty_mesh"},
      // OpenMesh: the face is dropped.
      {"zero_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", C::kInvalidArgument, "found '0'"},
      {"index_out_of_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", C::kInvalidArgument, "refers to vertex 9"},
      {"relative_out_of_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 1 2\n", C::kInvalidArgument,
       "refers to vertex -4"},
      {"forward_reference.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n", C::kInvalidArgument,
       "2 vertices are defined before it"},
      // OpenMesh: the vertex line is skipped, shifting every later index.
      {"nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", C::kInvalidArgument, "non_finite_coordinate"},
      {"short_vertex.obj", "v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", C::kInvalidArgument, "three coordinates"},
      {"two_corners.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n", C::kInvalidArgument, "a face needs 3 corners"},
      {"text_only.obj", "hello world\n", C::kInvalidArgument, "empty_mesh"},
      {"no_header.ply", "element vertex 3\n", C::kInvalidArgument, "not a PLY file"},
      {"no_end_header.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", C::kInvalidArgument, "end_header"},
      {"point_cloud.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
       "end_header\n0 0 0\n",
       C::kInvalidArgument, "point cloud"},
      {"float_indices.ply",
       "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 0\nproperty list uchar float vertex_indices\nend_header\n",
       C::kInvalidArgument, "integer type"},
      // OpenMesh: bad_alloc for the next three.
      {"huge_vertex_count.ply", BinaryPlyHeader("1000000000", "1", "uchar"), C::kResourceExhausted,
       "1000000000 vertices"},
      {"counts_beyond_size.ply", BinaryPlyHeader("1000", "1000", "uchar"), C::kInvalidArgument, "truncated"},
      {"huge_list.ply", BinaryPlyHeader("3", "1", "int") + std::string(36, '\0') + std::string("\x00\x94\x35\x77", 4),
       C::kInvalidArgument, "list 'vertex_indices' of 2000000000 items"},
      {"truncated.ply", BinaryPlyHeader("3", "1", "uchar") + std::string(36, '\0') + "\x03" + std::string(8, '\0'),
       C::kInvalidArgument, "face 0"},
      // OpenMesh: the face is dropped with a message, read_mesh succeeds.
      {"index_out_of_range.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 99\n",
       C::kInvalidArgument, "refers to vertex 99"},
      {"bad_value.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n",
       C::kInvalidArgument, "face 0 (line 13): expected a uchar, found '300'"},
      {"trailing.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n9\n",
       C::kInvalidArgument, "after the last element"},
      // OpenMesh: a size that does not match the count is taken for ascii and read as an empty mesh.
      {"count_mismatch.stl", BinaryStl(100000000, 2), C::kInvalidArgument, "declaring 100000000 triangles"},
      {"short.stl", "abc", C::kInvalidArgument, "too short for binary STL"},
      // OpenMesh: the incomplete facet is dropped, success.
      {"truncated.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0", C::kInvalidArgument,
       "expected a number, found the end"},
      {"no_endsolid.stl",
       "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n",
       C::kInvalidArgument, "no 'endsolid'"},
      // OpenMesh: uninitialised coordinate (abc), 0 (inf), FLT_MAX (1e999), all with success.
      {"word.stl",
       "solid x\nfacet normal 0 0 1\nouter loop\nvertex abc 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
       "endsolid x\n",
       C::kInvalidArgument, "line 4: expected a number, found 'abc'"},
      {"inf.stl",
       "solid x\nfacet normal 0 0 1\nouter loop\nvertex inf 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
       "endsolid x\n",
       C::kInvalidArgument, "non_finite_coordinate"},
      {"two_vertices.stl",
       "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid x\n",
       C::kInvalidArgument, "a facet has 2 vertices"},
      {"garbage.ply", Garbage(4096, 1), C::kInvalidArgument, "not a PLY file"},
      {"garbage.stl", Garbage(4096, 2), C::kInvalidArgument, "not an STL file"},
      {"garbage.obj", Garbage(4096, 3), C::kInvalidArgument, "binary data"},
      {"garbage.off", Garbage(4096, 4), C::kInvalidArgument, "binary data"},
      {"garbage.drc", Garbage(4096, 5), C::kInvalidArgument, "Draco"},
  };
}

TEST_F(MeshIoTest, MalformedFilesGiveAStatusNamingTheProblem) {
  for (const Malformed& file : MalformedFiles()) {
    SCOPED_TRACE(file.name);
    const std::string path = WriteFile(file.name, file.bytes);
    const absl::Status status = ReadMesh(path).status();
    EXPECT_EQ(status.code(), file.code) << status;
    EXPECT_THAT(std::string(status.message()), HasSubstr(file.message));
    EXPECT_THAT(std::string(status.message()), HasSubstr(path));
  }
}

TEST_F(MeshIoTest, MissingFileIsNotFound) {
  const absl::Status status = ReadMesh(Path("missing.off")).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(status.message()), HasSubstr(Path("missing.off")));
}

TEST_F(MeshIoTest, DirectoryIsNotAMeshFile) {
  fs::create_directory(Path("folder.off"));
  EXPECT_EQ(ReadMesh(Path("folder.off")).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(MeshIoTest, CapsAreAppliedBeforeParsing) {
  const TriMesh mesh = MakeIcosphere(2);
  for (const char* extension : {".off", ".obj", ".ply", ".stl", ".drc"}) {
    SCOPED_TRACE(extension);
    const std::string path = Path(absl::StrCat("capped", extension));
    ASSERT_TRUE(WriteMesh(path, mesh).ok());
    const int64_t size = static_cast<int64_t>(fs::file_size(path));

    MeshReadOptions options;
    options.max_file_bytes = size - 1;
    EXPECT_EQ(ReadMesh(path, options).status().code(), absl::StatusCode::kResourceExhausted);
    options.max_file_bytes = size;
    EXPECT_TRUE(ReadMesh(path, options).ok());

    options.validation.inspect.limits.max_vertices = mesh.num_vertices() - 1;
    EXPECT_EQ(ReadMesh(path, options).status().code(), absl::StatusCode::kResourceExhausted);
    options.validation.inspect.limits = {};
    options.validation.inspect.limits.max_faces = mesh.num_faces() - 1;
    EXPECT_EQ(ReadMesh(path, options).status().code(), absl::StatusCode::kResourceExhausted);
  }
  MeshReadOptions draco_capped;
  draco_capped.draco.max_bytes = 16;
  EXPECT_EQ(ReadMesh(Path("capped.drc"), draco_capped).status().code(), absl::StatusCode::kResourceExhausted);
}

TEST_F(MeshIoTest, ReadPolicyIsApplied) {
  const TriMesh two = ConcatenateMeshes(MakeIcosphere(1), Translated(MakeIcosphere(1), 3.0));
  ASSERT_TRUE(WriteMesh(Path("two.obj"), two).ok());
  MeshReadInfo info;
  ASSERT_TRUE(ReadMesh(Path("two.obj"), {}, &info).ok());
  EXPECT_EQ(info.report.num_components, 2);

  MeshReadOptions strict;
  strict.validation = ValidationPolicy::Strict();
  const absl::Status status = ReadMesh(Path("two.obj"), strict, &info).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("2 connected components"));
  EXPECT_EQ(info.report.num_components, 2);  // filled although the policy refused the mesh
}

TEST(MeshIoBytesTest, EncodeAndDecodeInMemory) {
  const TriMesh mesh = MakeIcosphere(2);
  for (MeshFormat format : {MeshFormat::kOff, MeshFormat::kObj, MeshFormat::kPly, MeshFormat::kStl}) {
    absl::StatusOr<std::string> bytes = EncodeMesh(mesh, format);
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    MeshReadInfo info;
    absl::StatusOr<TriMesh> decoded = DecodeMesh(*bytes, format, {}, &info);
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_EQ(decoded->num_faces(), mesh.num_faces()) << MeshFormatName(format);
    EXPECT_TRUE(info.report.clean());

    MeshReadOptions capped;
    capped.max_file_bytes = static_cast<int64_t>(bytes->size()) - 1;
    EXPECT_EQ(DecodeMesh(*bytes, format, capped).status().code(), absl::StatusCode::kResourceExhausted);
  }
  EXPECT_EQ(DecodeMesh("", MeshFormat::kOff).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodeMesh(TriMesh{}, MeshFormat::kPly).status().code(), absl::StatusCode::kInvalidArgument);
}

// Every prefix and many random corruptions of a valid file, in every format: a status or a mesh, never a crash.
// In memory: the same parsers as ReadMesh, without thousands of file writes.
TEST(MeshIoBytesTest, TruncatedAndCorruptedInputsNeverCrash) {
  const TriMesh mesh = MakeIcosphere(0);
  std::mt19937 random(7);
  for (const auto& [format, binary] : std::vector<std::pair<MeshFormat, bool>>{{MeshFormat::kOff, false},
                                                                               {MeshFormat::kObj, false},
                                                                               {MeshFormat::kPly, false},
                                                                               {MeshFormat::kPly, true},
                                                                               {MeshFormat::kStl, false},
                                                                               {MeshFormat::kStl, true},
                                                                               {MeshFormat::kDraco, true}}) {
    SCOPED_TRACE(absl::StrCat(MeshFormatName(format), binary ? " binary" : ""));
    MeshWriteOptions options;
    options.binary = binary;
    absl::StatusOr<std::string> bytes = EncodeMesh(mesh, format, options);
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    auto decoded_or_refused = [format = format](const std::string& variant) {
      const absl::StatusOr<TriMesh> decoded = DecodeMesh(variant, format);
      if (decoded.ok()) return ValidateMesh(*decoded).ok();
      const absl::StatusCode code = decoded.status().code();
      return code == absl::StatusCode::kInvalidArgument || code == absl::StatusCode::kResourceExhausted;
    };
    for (size_t n = 0; n < bytes->size(); ++n) ASSERT_TRUE(decoded_or_refused(bytes->substr(0, n))) << n;
    for (int trial = 0; trial < 1000; ++trial) {
      std::string variant = *bytes;
      for (int flips = 1 + trial % 4; flips > 0; --flips) {
        variant[random() % variant.size()] = static_cast<char>(random());
      }
      ASSERT_TRUE(decoded_or_refused(variant)) << trial;
    }
  }
}

TEST_F(MeshIoTest, FailedWriteLeavesNoFile) {
  TriMesh bad = MakeIcosphere(1);
  bad.V(3, 1) = std::numeric_limits<double>::quiet_NaN();
  absl::Status status = WriteMesh(Path("bad.off"), bad);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("vertex 3"));

  TriMesh dangling = MakeIcosphere(1);
  dangling.F(5, 2) = 1000;
  EXPECT_EQ(WriteMesh(Path("dangling.ply"), dangling).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WriteMesh(Path("empty.obj"), TriMesh{}).code(), absl::StatusCode::kInvalidArgument);

  TriMesh huge = MakeIcosphere(1);
  huge.V(0, 0) = 1e300;
  MeshWriteOptions binary;
  binary.binary = true;
  EXPECT_EQ(WriteMesh(Path("huge.stl"), huge, binary).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(ListDir().empty());

  status = WriteMesh(Path("no/such/dir/mesh.off"), MakeIcosphere(1));
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(ListDir().empty());

  // A directory in the way: the rename fails, the temporary file is removed.
  fs::create_directory(Path("taken.off"));
  fs::create_directory(Path("taken.off/child"));
  EXPECT_FALSE(WriteMesh(Path("taken.off"), MakeIcosphere(1)).ok());
  EXPECT_EQ(ListDir(), std::vector<std::string>{"taken.off"});
}

TEST_F(MeshIoTest, FailedWriteKeepsThePreviousFile) {
  ASSERT_TRUE(WriteMesh(Path("mesh.off"), MakeIcosphere(1)).ok());
  const std::string before = ReadFile(Path("mesh.off"));
  TriMesh bad = MakeIcosphere(2);
  bad.F(0, 0) = -1;
  EXPECT_FALSE(WriteMesh(Path("mesh.off"), bad).ok());
  EXPECT_EQ(ReadFile(Path("mesh.off")), before);
  ASSERT_TRUE(WriteMesh(Path("mesh.off"), MakeIcosphere(2)).ok());  // replaced in place
  EXPECT_EQ(ReadMesh(Path("mesh.off"))->num_faces(), MakeIcosphere(2).num_faces());
  EXPECT_EQ(ListDir(), std::vector<std::string>{"mesh.off"});
}

TEST_F(MeshIoTest, AsciiPrecisionIsHonoured) {
  const TriMesh mesh = MakeIcosphere(2);
  MeshWriteOptions options;
  options.ascii_precision = 6;
  ASSERT_TRUE(WriteMesh(Path("short.obj"), mesh, options).ok());
  absl::StatusOr<TriMesh> read = ReadMesh(Path("short.obj"));
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_FALSE((read->V.array() == mesh.V.array()).all());
  EXPECT_LT((read->V - mesh.V).cwiseAbs().maxCoeff(), 1e-6);
  for (int precision : {0, 18}) {
    options.ascii_precision = precision;
    EXPECT_EQ(WriteMesh(Path("bad.obj"), mesh, options).code(), absl::StatusCode::kInvalidArgument);
  }
}

}  // namespace
}  // namespace meshae
