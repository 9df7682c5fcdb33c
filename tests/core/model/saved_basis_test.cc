#include "core/model/saved_basis.h"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/common/content_hash.h"
#include "core/common/file_util.h"
#include "core/mesh/normalization.h"
#include "core/mesh/primitives.h"
#include "core/spectral/mesh_operators.h"
#include "tests/testing/scratch_dir.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using ::testing::HasSubstr;

// A fresh directory per test (tests/testing/scratch_dir.h).
class ScratchDir : public meshae::testing::ScratchDir {
 public:
  ScratchDir() : meshae::testing::ScratchDir("saved_basis_test") {}
};

std::string ReadAll(const std::string& path) { return ReadFileToString(path).value(); }
void WriteAll(const std::string& path, const std::string& bytes) { ASSERT_TRUE(WriteFileAtomically(path, bytes).ok()); }

Json ReadManifestJson(const std::string& dir) { return Json::parse(ReadAll(dir + "/manifest.json")); }
void WriteManifestJson(const std::string& dir, const Json& j) { WriteAll(dir + "/manifest.json", j.dump(2)); }

Eigen::MatrixXd RandomMatrix(int rows, int cols, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

BasisTemplate MakeTemplate(const std::string& category, const std::string& shape, TriMesh mesh, int k1, int k2,
                           std::mt19937_64& rng) {
  BasisTemplate t;
  t.category = category;
  t.shape_name = shape;
  t.metric_box.Extend(mesh.V);
  t.normalization = NormalizeArea(mesh).value();
  MeshOperatorOptions options;
  options.k_eig = 16;
  t.operators = ComputeMeshOperators(mesh, options).value();
  t.mesh = std::move(mesh);
  t.Ytilde = RandomMatrix(k1, k2, rng);
  return t;
}

// Built once: the eigensolves are the slow part of every test.
const SavedBasis& TestBasis() {
  static const SavedBasis* basis = [] {
    std::mt19937_64 rng(7);
    auto* b = new SavedBasis;
    b->config.k1 = 12;
    b->config.k2 = 10;
    b->config.maps = "axiomatic";
    b->config.dataset = "synthetic \"quoted\" ünïcode";
    b->config.split = "train";
    b->config.num_shapes = 17;
    b->config.num_edges = 272;
    b->config.consistency_error = 0.1 + 0.2;  // 0.30000000000000004: needs all 17 digits
    b->config.clb_constraint_error = std::numeric_limits<double>::denorm_min();
    b->config.created_utc = "2026-12-14T21:50:00Z";
    b->limit_eigenvalues = RandomMatrix(10, 1, rng).col(0).cwiseAbs() * (1.0 / 3.0);
    b->templates.push_back(MakeTemplate("sphere", "ico2", MakeIcosphere(2, 1.7), 12, 10, rng));
    b->templates.push_back(MakeTemplate("sheet", "grid8", MakeGrid(8, 8, 2.0, 1.0), 12, 10, rng));
    // The grid's metric box is the paper's per-category box; leave one template's box unknown (never extended).
    b->templates[1].metric_box = BoundingBox();
    return b;
  }();
  return *basis;
}

template <typename A, typename B>
void ExpectBitEqual(const A& a, const B& b, const std::string& what) {
  ASSERT_EQ(a.rows(), b.rows()) << what;
  ASSERT_EQ(a.cols(), b.cols()) << what;
  using Scalar = typename A::Scalar;
  static_assert(std::is_same_v<Scalar, typename B::Scalar>);
  EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(Scalar) * a.size()), 0) << what;
}

void ExpectSparseBitEqual(SparseMatrixD a, SparseMatrixD b, const std::string& what) {
  a.makeCompressed();
  b.makeCompressed();
  ASSERT_EQ(a.rows(), b.rows()) << what;
  ASSERT_EQ(a.cols(), b.cols()) << what;
  ASSERT_EQ(a.nonZeros(), b.nonZeros()) << what;
  EXPECT_EQ(std::memcmp(a.outerIndexPtr(), b.outerIndexPtr(), sizeof(*a.outerIndexPtr()) * (a.outerSize() + 1)), 0)
      << what;
  EXPECT_EQ(std::memcmp(a.innerIndexPtr(), b.innerIndexPtr(), sizeof(*a.innerIndexPtr()) * a.nonZeros()), 0) << what;
  EXPECT_EQ(std::memcmp(a.valuePtr(), b.valuePtr(), sizeof(double) * a.nonZeros()), 0) << what;
}

void ExpectBitEqual(const SavedBasis& a, const SavedBasis& b) {
  EXPECT_EQ(a.config.k1, b.config.k1);
  EXPECT_EQ(a.config.k2, b.config.k2);
  EXPECT_EQ(a.config.maps, b.config.maps);
  EXPECT_EQ(a.config.dataset, b.config.dataset);
  EXPECT_EQ(a.config.split, b.config.split);
  EXPECT_EQ(a.config.num_shapes, b.config.num_shapes);
  EXPECT_EQ(a.config.num_edges, b.config.num_edges);
  EXPECT_EQ(std::memcmp(&a.config.consistency_error, &b.config.consistency_error, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&a.config.clb_constraint_error, &b.config.clb_constraint_error, sizeof(double)), 0);
  EXPECT_EQ(a.config.created_utc, b.config.created_utc);
  ExpectBitEqual(a.limit_eigenvalues, b.limit_eigenvalues, "limit_eigenvalues");
  ASSERT_EQ(a.templates.size(), b.templates.size());
  for (size_t i = 0; i < a.templates.size(); ++i) {
    const BasisTemplate& x = a.templates[i];
    const BasisTemplate& y = b.templates[i];
    const std::string w = "template " + std::to_string(i) + " ";
    EXPECT_EQ(x.category, y.category);
    EXPECT_EQ(x.shape_name, y.shape_name);
    ExpectBitEqual(x.normalization.center, y.normalization.center, w + "normalization.center");
    EXPECT_EQ(std::memcmp(&x.normalization.scale, &y.normalization.scale, sizeof(double)), 0) << w;
    ExpectBitEqual(x.metric_box.min, y.metric_box.min, w + "metric_box.min");
    ExpectBitEqual(x.metric_box.max, y.metric_box.max, w + "metric_box.max");
    ExpectBitEqual(x.mesh.V, y.mesh.V, w + "V");
    ExpectBitEqual(x.mesh.F, y.mesh.F, w + "F");
    ExpectBitEqual(x.Ytilde, y.Ytilde, w + "Ytilde");
    ExpectBitEqual(x.operators.mass, y.operators.mass, w + "mass");
    ExpectBitEqual(x.operators.evals, y.operators.evals, w + "evals");
    ExpectBitEqual(x.operators.evecs, y.operators.evecs, w + "evecs");
    ExpectBitEqual(x.operators.frames.normals, y.operators.frames.normals, w + "normals");
    ExpectBitEqual(x.operators.frames.basis_x, y.operators.frames.basis_x, w + "basis_x");
    ExpectBitEqual(x.operators.frames.basis_y, y.operators.frames.basis_y, w + "basis_y");
    ExpectSparseBitEqual(x.operators.L, y.operators.L, w + "L");
    ExpectSparseBitEqual(x.operators.grad_x, y.operators.grad_x, w + "grad_x");
    ExpectSparseBitEqual(x.operators.grad_y, y.operators.grad_y, w + "grad_y");
  }
}

bool HasTemporarySibling(const ScratchDir& scratch) {
  for (const std::string& name : scratch.Entries()) {
    if (name.find(".tmp-") != std::string::npos || name.find(".old-") != std::string::npos) return true;
  }
  return false;
}

// ---------------------------------------------------------------------------------------------------------------

TEST(SavedBasisTest, TestBasisIsConsistent) { EXPECT_TRUE(CheckSavedBasis(TestBasis()).ok()); }

TEST(SavedBasisTest, WriteThenReadIsBitIdentical) {
  ScratchDir scratch;
  const std::string dir = scratch.Sub("basis");
  ASSERT_TRUE(WriteSavedBasis(TestBasis(), dir).ok());
  absl::StatusOr<SavedBasis> read = ReadSavedBasis(dir);
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectBitEqual(TestBasis(), *read);
  EXPECT_FALSE(HasTemporarySibling(scratch));
}

TEST(SavedBasisTest, ManifestIsHumanReadableAndListsEveryFile) {
  ScratchDir scratch;
  const std::string dir = scratch.Sub("basis");
  ASSERT_TRUE(WriteSavedBasis(TestBasis(), dir).ok());
  const Json j = ReadManifestJson(dir);
  EXPECT_EQ(j["format"], "meshae-basis");
  EXPECT_EQ(j["format_version"], 1);
  EXPECT_EQ(j["config"]["k1"], 12);
  EXPECT_EQ(j["limit_eigenvalues"].size(), 10u);
  ASSERT_EQ(j["templates"].size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    const Json& t = j["templates"][i];
    EXPECT_EQ(t["category"], TestBasis().templates[i].category);
    EXPECT_EQ(t["shape"], TestBasis().templates[i].shape_name);
    const std::string bytes = ReadAll(dir + "/" + t["file"].get<std::string>());
    EXPECT_EQ(t["bytes"], bytes.size());
    EXPECT_EQ(t["xxh3_128"], HashBytes(bytes.data(), bytes.size()).Hex());
  }
}

// The manifest's copy of the limit eigenvalues and the config doubles rely on nlohmann printing doubles with
// enough digits to parse back to the same bits; check that over awkward values, not just the test basis.
TEST(SavedBasisTest, JsonRoundTripsDoublesExactly) {
  std::mt19937_64 rng(3);
  std::vector<double> values = {0.1 + 0.2, 1.0 / 3.0, std::numeric_limits<double>::denorm_min(),
                                std::numeric_limits<double>::min(), std::numeric_limits<double>::max(),
                                std::numeric_limits<double>::epsilon(), -0.0, 1e-300, 123456789.123456789};
  for (int i = 0; i < 1000; ++i) {
    uint64_t bits = rng();
    double d;
    std::memcpy(&d, &bits, sizeof(d));
    if (std::isfinite(d)) values.push_back(d);
  }
  const Json parsed = Json::parse(Json(values).dump());
  ASSERT_EQ(parsed.size(), values.size());
  for (size_t i = 0; i < values.size(); ++i) {
    const double back = parsed[i].get<double>();
    EXPECT_EQ(std::memcmp(&back, &values[i], sizeof(double)), 0) << values[i];
  }
}

// ---------------------------------------------------------------------------------------------------------------
// CheckSavedBasis.

void ExpectInvalid(const SavedBasis& basis, const std::string& needle) {
  const absl::Status s = CheckSavedBasis(basis);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr(needle));
}

TEST(CheckSavedBasisTest, RefusesK2AboveK1) {
  SavedBasis b = TestBasis();
  b.config.k2 = 13;
  ExpectInvalid(b, "k2");
}

TEST(CheckSavedBasisTest, RefusesNonPositiveK2) {
  SavedBasis b = TestBasis();
  b.config.k2 = 0;
  ExpectInvalid(b, "k2");
}

TEST(CheckSavedBasisTest, RefusesYtildeOfTheWrongSize) {
  SavedBasis b = TestBasis();
  b.templates[1].Ytilde.conservativeResize(12, 9);
  ExpectInvalid(b, "Ytilde");
}

TEST(CheckSavedBasisTest, RefusesNonFiniteYtilde) {
  SavedBasis b = TestBasis();
  b.templates[0].Ytilde(3, 4) = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(b, "Ytilde");
}

TEST(CheckSavedBasisTest, RefusesOperatorsNarrowerThanK1) {
  SavedBasis b = TestBasis();
  MeshOperators& ops = b.templates[0].operators;
  ops.evals.conservativeResize(11);
  ops.evecs.conservativeResize(Eigen::NoChange, 11);
  ExpectInvalid(b, "k1");
}

TEST(CheckSavedBasisTest, RefusesOperatorsOfAnotherMesh) {
  SavedBasis b = TestBasis();
  b.templates[0].operators = TestBasis().templates[1].operators;
  ExpectInvalid(b, "vertices");
}

TEST(CheckSavedBasisTest, RefusesDuplicateCategories) {
  SavedBasis b = TestBasis();
  b.templates[1].category = b.templates[0].category;
  ExpectInvalid(b, "duplicate category");
}

TEST(CheckSavedBasisTest, RefusesWrongLimitEigenvalueCount) {
  SavedBasis b = TestBasis();
  b.limit_eigenvalues.conservativeResize(9);
  ExpectInvalid(b, "limit_eigenvalues");
}

TEST(CheckSavedBasisTest, RefusesNoTemplates) {
  SavedBasis b = TestBasis();
  b.templates.clear();
  ExpectInvalid(b, "no template");
}

TEST(CheckSavedBasisTest, RefusesNonFiniteConfigErrorsThatJsonCannotHold) {
  SavedBasis b = TestBasis();
  b.config.consistency_error = std::numeric_limits<double>::infinity();
  ExpectInvalid(b, "consistency_error");
}

TEST(CheckSavedBasisTest, WriteRefusesAnInconsistentBasisAndCreatesNothing) {
  ScratchDir scratch;
  SavedBasis b = TestBasis();
  b.config.k2 = 20;
  EXPECT_EQ(WriteSavedBasis(b, scratch.Sub("basis")).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(scratch.Entries().empty());
}

// ---------------------------------------------------------------------------------------------------------------
// Reading damaged directories.

class SavedBasisCorruptionTest : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(WriteSavedBasis(TestBasis(), dir_).ok()); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  absl::Status Read() const { return ReadSavedBasis(dir_).status(); }

  ScratchDir scratch_;
  std::string dir_ = scratch_.Sub("basis");
};

void ExpectCode(const absl::Status& s, absl::StatusCode code, const std::string& needle) {
  EXPECT_EQ(s.code(), code) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr(needle));
}

TEST_F(SavedBasisCorruptionTest, OneFlippedByteInAnyDataFileIsDataLossNamingIt) {
  for (const std::string name : {"basis.bin", "template-0.bin", "template-1.bin"}) {
    SCOPED_TRACE(name);
    const std::string original = ReadAll(Path(name));
    for (size_t at : {size_t{0}, original.size() / 2, original.size() - 1}) {
      std::string damaged = original;
      damaged[at] ^= 0x10;
      WriteAll(Path(name), damaged);
      ExpectCode(Read(), absl::StatusCode::kDataLoss, name);
    }
    WriteAll(Path(name), original);
  }
  EXPECT_TRUE(Read().ok());
}

TEST_F(SavedBasisCorruptionTest, TruncatedFileIsDataLossNamingIt) {
  const std::string original = ReadAll(Path("template-1.bin"));
  WriteAll(Path("template-1.bin"), original.substr(0, original.size() - 10));
  ExpectCode(Read(), absl::StatusCode::kDataLoss, "template-1.bin");
}

TEST_F(SavedBasisCorruptionTest, MissingTemplateFileIsNamed) {
  fs::remove(Path("template-0.bin"));
  const absl::Status s = Read();
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(std::string(s.message()), HasSubstr("template-0.bin"));
}

TEST_F(SavedBasisCorruptionTest, MissingDirectoryOrManifestIsNotFound) {
  EXPECT_EQ(ReadSavedBasis(scratch_.Sub("nothing-here")).status().code(), absl::StatusCode::kNotFound);
  fs::remove(Path("manifest.json"));
  EXPECT_EQ(Read().code(), absl::StatusCode::kNotFound);
}

TEST_F(SavedBasisCorruptionTest, UnknownKeysAnywhereAreInvalidArgument) {
  const Json original = ReadManifestJson(dir_);
  for (const Json::json_pointer where :
       {Json::json_pointer(""), Json::json_pointer("/config"), Json::json_pointer("/templates/1"),
        Json::json_pointer("/basis")}) {
    SCOPED_TRACE(where.to_string());
    Json j = original;
    j[where]["from_the_future"] = 1;
    WriteManifestJson(dir_, j);
    ExpectCode(Read(), absl::StatusCode::kInvalidArgument, "from_the_future");
  }
}

TEST_F(SavedBasisCorruptionTest, OtherFormatOrVersionIsInvalidArgument) {
  Json j = ReadManifestJson(dir_);
  j["format"] = "meshae-model";
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kInvalidArgument, "format");
  j["format"] = "meshae-basis";
  j["format_version"] = 2;
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kInvalidArgument, "format_version");
}

TEST_F(SavedBasisCorruptionTest, MissingOrMistypedConfigFieldIsInvalidArgument) {
  Json j = ReadManifestJson(dir_);
  j["config"]["k1"] = "twelve";
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kInvalidArgument, "k1");
  j["config"].erase("k1");
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kInvalidArgument, "k1");
}

TEST_F(SavedBasisCorruptionTest, GarbageManifestIsNamed) {
  WriteAll(Path("manifest.json"), "{\"format\": \"meshae-basis\", ");
  const absl::Status s = Read();
  EXPECT_TRUE(s.code() == absl::StatusCode::kDataLoss || s.code() == absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("manifest.json"));
}

TEST_F(SavedBasisCorruptionTest, ManifestCannotPointOutsideTheDirectory) {
  Json j = ReadManifestJson(dir_);
  j["templates"][0]["file"] = "../template-0.bin";
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kInvalidArgument, "../template-0.bin");
}

TEST_F(SavedBasisCorruptionTest, TemplateCategoryDisagreeingWithManifestIsRefused) {
  Json j = ReadManifestJson(dir_);
  j["templates"][0]["category"] = "chair";
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kDataLoss, "template-0.bin");
}

TEST_F(SavedBasisCorruptionTest, SwappedTemplateFilesAreRefused) {
  // Each file is intact and the manifest's checksums are updated, but the files sit in each other's slots.
  const std::string t0 = ReadAll(Path("template-0.bin"));
  const std::string t1 = ReadAll(Path("template-1.bin"));
  WriteAll(Path("template-0.bin"), t1);
  WriteAll(Path("template-1.bin"), t0);
  Json j = ReadManifestJson(dir_);
  std::swap(j["templates"][0]["bytes"], j["templates"][1]["bytes"]);
  std::swap(j["templates"][0]["xxh3_128"], j["templates"][1]["xxh3_128"]);
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kDataLoss, "template-0.bin");
}

TEST_F(SavedBasisCorruptionTest, ManifestLimitEigenvaluesMustMatchBasisBin) {
  Json j = ReadManifestJson(dir_);
  j["limit_eigenvalues"][3] = j["limit_eigenvalues"][3].get<double>() * (1 + 1e-15);
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kDataLoss, "limit_eigenvalues[3]");
}

TEST_F(SavedBasisCorruptionTest, ConsistentButNonFiniteContentsAreInvalidArgument) {
  // A NaN written into Ytilde with the checksum recomputed: the file is intact, its contents are not usable.
  std::string bytes = ReadAll(Path("template-0.bin"));
  const BasisTemplate& t = TestBasis().templates[0];
  // Layout (saved_basis.cc): magic, version, category, shape, center + scale, box, rows, cols, count, data.
  const size_t ytilde_at = 8 + 4 + (8 + t.category.size()) + (8 + t.shape_name.size()) + 4 * 8 + 6 * 8 + 8 + 8 + 8;
  double first;
  std::memcpy(&first, bytes.data() + ytilde_at, sizeof(double));
  ASSERT_EQ(first, t.Ytilde(0, 0)) << "template file layout changed; update this test";
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::memcpy(bytes.data() + ytilde_at, &nan, sizeof(double));
  WriteAll(Path("template-0.bin"), bytes);
  Json j = ReadManifestJson(dir_);
  j["templates"][0]["xxh3_128"] = HashBytes(bytes.data(), bytes.size()).Hex();
  WriteManifestJson(dir_, j);
  ExpectCode(Read(), absl::StatusCode::kInvalidArgument, "Ytilde");
}

TEST_F(SavedBasisCorruptionTest, FilesOverTheCapAreResourceExhausted) {
  SavedBasisReadOptions options;
  options.max_file_bytes = 1000;
  EXPECT_EQ(ReadSavedBasis(dir_, options).status().code(), absl::StatusCode::kResourceExhausted);
  options = SavedBasisReadOptions();
  options.max_manifest_bytes = 10;
  EXPECT_EQ(ReadSavedBasis(dir_, options).status().code(), absl::StatusCode::kResourceExhausted);
}

// ---------------------------------------------------------------------------------------------------------------
// Replacing and publishing.

TEST(WriteSavedBasisTest, ReplacesAnExistingBasis) {
  ScratchDir scratch;
  const std::string dir = scratch.Sub("basis");
  ASSERT_TRUE(WriteSavedBasis(TestBasis(), dir).ok());
  SavedBasis second = TestBasis();
  second.config.dataset = "second";
  second.templates.pop_back();
  second.templates[0].Ytilde *= -2.0;
  ASSERT_TRUE(WriteSavedBasis(second, dir).ok());
  absl::StatusOr<SavedBasis> read = ReadSavedBasis(dir);
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectBitEqual(second, *read);
  // The old directory's second template must not survive into the new one.
  EXPECT_FALSE(fs::exists(dir + "/template-1.bin"));
  EXPECT_FALSE(HasTemporarySibling(scratch));
}

TEST(WriteSavedBasisTest, FillsAnEmptyDirectory) {
  ScratchDir scratch;
  const std::string dir = scratch.Sub("basis");
  fs::create_directory(dir);
  ASSERT_TRUE(WriteSavedBasis(TestBasis(), dir + "/").ok());
  EXPECT_TRUE(ReadSavedBasis(dir).ok());
  EXPECT_FALSE(HasTemporarySibling(scratch));
}

TEST(WriteSavedBasisTest, NeverReplacesAnUnrelatedDirectory) {
  ScratchDir scratch;
  const std::string dir = scratch.Sub("thesis");
  fs::create_directory(dir);
  WriteAll(dir + "/chapter1.tex", "precious");
  EXPECT_EQ(WriteSavedBasis(TestBasis(), dir).code(), absl::StatusCode::kFailedPrecondition);
  // A manifest of some other tool does not make it replaceable either.
  WriteAll(dir + "/manifest.json", R"({"format": "something-else"})");
  EXPECT_EQ(WriteSavedBasis(TestBasis(), dir).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(ReadAll(dir + "/chapter1.tex"), "precious");
  EXPECT_EQ(ReadAll(dir + "/manifest.json"), R"({"format": "something-else"})");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 2);
  EXPECT_FALSE(HasTemporarySibling(scratch));
}

TEST(WriteSavedBasisTest, NeverReplacesAFile) {
  ScratchDir scratch;
  const std::string path = scratch.Sub("basis");
  WriteAll(path, "a file");
  EXPECT_EQ(WriteSavedBasis(TestBasis(), path).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(ReadAll(path), "a file");
}

TEST(WriteSavedBasisTest, MissingParentIsNotFoundAndLeavesNothing) {
  ScratchDir scratch;
  const absl::Status s = WriteSavedBasis(TestBasis(), scratch.Sub("no/such/parent/basis"));
  EXPECT_EQ(s.code(), absl::StatusCode::kNotFound) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("no/such/parent"));
  EXPECT_TRUE(scratch.Entries().empty());
}

// ---------------------------------------------------------------------------------------------------------------

TEST(TemplateIndexTest, FindsACategoryOrListsTheOnesThereAre) {
  EXPECT_EQ(TestBasis().TemplateIndex("sphere").value(), 0);
  EXPECT_EQ(TestBasis().TemplateIndex("sheet").value(), 1);
  const absl::Status s = TestBasis().TemplateIndex("chair").status();
  EXPECT_EQ(s.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(s.message()), HasSubstr("chair"));
  EXPECT_THAT(std::string(s.message()), HasSubstr("sphere"));
  EXPECT_THAT(std::string(s.message()), HasSubstr("sheet"));
}

}  // namespace
}  // namespace meshae
