#include "core/store/model_store.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <filesystem>
#include <functional>
#include <random>
#include <string>
#include <thread>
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
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using namespace std::string_literals;

// A fresh directory per test (tests/testing/scratch_dir.h).
class ScratchDir : public meshae::testing::ScratchDir {
 public:
  ScratchDir() : meshae::testing::ScratchDir("model_store_test") {}
};

Eigen::MatrixXd RandomMatrix(int rows, int cols, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

// Built once: the eigensolve is the slow part.
const SavedBasis& TestBasis() {
  static const SavedBasis* basis = [] {
    std::mt19937_64 rng(11);
    auto* b = new SavedBasis;
    b->config.k1 = 12;
    b->config.k2 = 10;
    b->config.maps = "axiomatic";
    b->config.dataset = "synthetic";
    b->config.split = "train";
    b->config.created_utc = "2026-12-14T21:50:00Z";
    b->limit_eigenvalues = RandomMatrix(10, 1, rng).col(0).cwiseAbs();
    BasisTemplate t;
    t.category = "sphere";
    t.shape_name = "ico2";
    TriMesh mesh = MakeIcosphere(2, 1.3);
    t.metric_box.Extend(mesh.V);
    t.normalization = NormalizeArea(mesh).value();
    MeshOperatorOptions options;
    options.k_eig = 16;
    t.operators = ComputeMeshOperators(mesh, options).value();
    t.mesh = std::move(mesh);
    t.Ytilde = RandomMatrix(12, 10, rng);
    b->templates.push_back(std::move(t));
    return b;
  }();
  return *basis;
}

ModelManifest TestManifest(const std::string& name = "chairs") {
  ModelManifest m;
  m.name = name;
  m.kind = "linear";
  m.config_json = R"({"k1": 12, "k2": 10})";
  m.training_json = R"({"dataset": "synthetic"})";
  m.metrics_json = "{}";
  return m;
}

template <typename A, typename B>
void ExpectBitEqual(const A& a, const B& b, const std::string& what) {
  ASSERT_EQ(a.rows(), b.rows()) << what;
  ASSERT_EQ(a.cols(), b.cols()) << what;
  EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(typename A::Scalar) * a.size()), 0) << what;
}

std::unique_ptr<ModelStore> OpenStore(const std::string& root) {
  auto store = ModelStore::Open(root);
  EXPECT_TRUE(store.ok()) << store.status();
  return std::move(store).value();
}

std::shared_ptr<const StoredModel> MustPublish(ModelStore& store, const std::string& name = "chairs",
                                               const ModelStore::FileWriter& writer = nullptr) {
  auto published = store.Publish(TestManifest(name), TestBasis(), writer);
  EXPECT_TRUE(published.ok()) << published.status();
  return published.ok() ? *published : nullptr;
}

void WriteText(const std::string& path, const std::string& text) { ASSERT_TRUE(WriteFileAtomically(path, text).ok()); }

Json ReadManifest(const std::string& dir) { return Json::parse(ReadFileToString(dir + "/manifest.json").value()); }

std::vector<std::string> Entries(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// Rescans a fresh store on `root` and returns the reason it refused name/version ("" when not refused).
std::string RefusalOf(const ModelStore& store, const std::string& name, int64_t version) {
  for (const RefusedVersion& r : store.Refused()) {
    if (r.name == name && r.version == version) return r.reason.empty() ? "(empty reason)" : r.reason;
  }
  return "";
}

TEST(CheckModelNameTest, AcceptsAndRefuses) {
  for (const std::string ok : std::vector<std::string>{"a", "chairs", "Chairs_v2.1-final", "0", std::string(64, 'x'), "a..b"}) {
    EXPECT_TRUE(CheckModelName(ok).ok()) << ok;
  }
  for (const std::string bad : {std::string(), std::string(65, 'x'), std::string("a/b"), std::string(".."),
                                std::string("."), std::string(".hidden"), std::string("-flag"),
                                std::string("has space"), std::string("caf\xc3\xa9"), std::string("a\0b", 3),
                                std::string("a\\b"), std::string("../x")}) {
    const absl::Status s = CheckModelName(bad);
    EXPECT_TRUE(absl::IsInvalidArgument(s)) << "'" << bad << "': " << s;
  }
  EXPECT_THAT(std::string(CheckModelName("").message()), HasSubstr("empty"));
  EXPECT_THAT(std::string(CheckModelName(std::string(65, 'x')).message()), HasSubstr("64"));
}

TEST(ModelStoreTest, OpenCreatesRoot) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  ASSERT_FALSE(fs::exists(root));
  auto store = OpenStore(root);
  EXPECT_TRUE(fs::is_directory(root));
  EXPECT_EQ(store->root(), root);
  // Opening again is fine.
  EXPECT_TRUE(ModelStore::Open(root).ok());
}

TEST(ModelStoreTest, OpenWithMissingParentIsNotFound) {
  ScratchDir scratch;
  const std::string parent = scratch.Sub("missing");
  auto store = ModelStore::Open(parent + "/store");
  ASSERT_TRUE(absl::IsNotFound(store.status())) << store.status();
  EXPECT_THAT(std::string(store.status().message()), HasSubstr(parent));
}

TEST(ModelStoreTest, EmptyStoreListsNothing) {
  ScratchDir scratch;
  auto store = OpenStore(scratch.Sub("store"));
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->List(), IsEmpty());
  EXPECT_THAT(store->Versions("chairs"), IsEmpty());
  EXPECT_THAT(store->Refused(), IsEmpty());
}

TEST(ModelStoreTest, PublishAssignsIncreasingVersions) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  auto store = OpenStore(root);
  auto v1 = MustPublish(*store);
  ASSERT_NE(v1, nullptr);
  EXPECT_EQ(v1->manifest.version, 1);
  EXPECT_EQ(v1->directory, root + "/chairs/1");
  EXPECT_FALSE(v1->manifest.created_utc.empty());
  auto v2 = MustPublish(*store);
  ASSERT_NE(v2, nullptr);
  EXPECT_EQ(v2->manifest.version, 2);

  EXPECT_EQ(store->Get("chairs").value()->manifest.version, 2);
  EXPECT_EQ(store->Get("chairs", 1).value()->manifest.version, 1);
  EXPECT_EQ(store->Get("chairs", 1).value().get(), v1.get());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1, 2));
  ASSERT_EQ(store->List().size(), 1u);
  EXPECT_EQ(store->List()[0]->manifest.version, 2);
  // Only the versions and the lock file: no staging directory left behind.
  EXPECT_THAT(Entries(root + "/chairs"), ElementsAre(".last_version", ".publish.lock", "1", "2"));

  // A Rescan of the same store keeps the very objects it had.
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_EQ(store->Get("chairs", 1).value().get(), v1.get());
  EXPECT_THAT(store->Refused(), IsEmpty());

  // List is sorted by name.
  MustPublish(*store, "beds");
  ASSERT_EQ(store->List().size(), 2u);
  EXPECT_EQ(store->List()[0]->manifest.name, "beds");
  EXPECT_EQ(store->List()[1]->manifest.name, "chairs");
}

TEST(ModelStoreTest, AVersionNumberIsNeverHandedOutTwice) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  auto store = OpenStore(root);
  MustPublish(*store);
  MustPublish(*store);
  // The newest version is removed by hand; the next publish must not reuse its number, or codes made by the
  // removed v2 would be decoded by a different model that is also called v2.
  ASSERT_TRUE(RemoveDirectoryRecursively(root + "/chairs/2").ok());
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_EQ(MustPublish(*store)->manifest.version, 3);
  // Also across stores (another replica, or a restart), and when every version is gone.
  ASSERT_TRUE(RemoveDirectoryRecursively(root + "/chairs/3").ok());
  ASSERT_TRUE(RemoveDirectoryRecursively(root + "/chairs/1").ok());
  auto restarted = OpenStore(root);
  EXPECT_EQ(MustPublish(*restarted)->manifest.version, 4);
  // A damaged mark does not stop publishing: the version directories still bound the number.
  ASSERT_TRUE(WriteFileAtomically(root + "/chairs/.last_version", "not a number").ok());
  EXPECT_EQ(MustPublish(*restarted)->manifest.version, 5);
}

TEST(ModelStoreTest, PublishedBasisEqualsOriginal) {
  ScratchDir scratch;
  auto store = OpenStore(scratch.Sub("store"));
  auto published = MustPublish(*store);
  ASSERT_NE(published, nullptr);
  const SavedBasis& a = TestBasis();
  const SavedBasis& b = *published->basis;
  ASSERT_EQ(b.templates.size(), a.templates.size());
  ExpectBitEqual(b.templates[0].Ytilde, a.templates[0].Ytilde, "Ytilde");
  ExpectBitEqual(b.templates[0].operators.evecs, a.templates[0].operators.evecs, "evecs");
  ExpectBitEqual(b.templates[0].mesh.V, a.templates[0].mesh.V, "V");
  ExpectBitEqual(b.limit_eigenvalues, a.limit_eigenvalues, "limit eigenvalues");
  EXPECT_EQ(b.config.k1, 12);
  EXPECT_EQ(b.config.maps, "axiomatic");

  const ModelManifest& m = published->manifest;
  EXPECT_EQ(m.kind, "linear");
  EXPECT_EQ(Json::parse(m.config_json), Json::parse(R"({"k1": 12, "k2": 10})"));
  EXPECT_EQ(Json::parse(m.training_json)["dataset"], "synthetic");
  EXPECT_EQ(m.metrics_json, "{}");

  // A fresh store reads the same manifest back.
  auto fresh = OpenStore(store->root());
  ASSERT_TRUE(fresh->Rescan().ok());
  auto reread = fresh->Get("chairs").value();
  EXPECT_EQ(reread->manifest.config_json, m.config_json);
  EXPECT_EQ(reread->manifest.created_utc, m.created_utc);
  ExpectBitEqual(reread->basis->templates[0].Ytilde, a.templates[0].Ytilde, "reread Ytilde");
}

TEST(ModelStoreTest, WriteFilesAreListedWithChecksums) {
  ScratchDir scratch;
  auto store = OpenStore(scratch.Sub("store"));
  const std::string payload = "weights\0\x01\x02 and more"s;
  auto published = MustPublish(*store, "chairs", [&](const std::string& dir) {
    fs::create_directories(dir + "/weights");
    return WriteFileAtomically(dir + "/weights/encoder.pt", payload);
  });
  ASSERT_NE(published, nullptr);
  const Json manifest = ReadManifest(published->directory);
  EXPECT_EQ(manifest["format"], "meshae-model");
  EXPECT_EQ(manifest["format_version"], 2);
  EXPECT_EQ(manifest["manifest_xxh3_128"], ManifestChecksum(manifest.dump()).value());
  EXPECT_EQ(manifest["name"], "chairs");
  EXPECT_EQ(manifest["version"], 1);
  bool found_weights = false, found_basis_manifest = false;
  for (const Json& f : manifest["files"]) {
    const std::string path = f["path"];
    EXPECT_NE(path, "manifest.json");
    if (path == "weights/encoder.pt") {
      found_weights = true;
      EXPECT_EQ(f["bytes"], payload.size());
      EXPECT_EQ(f["xxh3_128"], HashBytes(payload.data(), payload.size()).Hex());
    }
    if (path == "basis/manifest.json") found_basis_manifest = true;
  }
  EXPECT_TRUE(found_weights);
  EXPECT_TRUE(found_basis_manifest);
  EXPECT_EQ(ReadFileToString(published->directory + "/weights/encoder.pt").value(), payload);
}

TEST(ModelStoreTest, WriteFilesErrorLeavesNothingVisible) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  auto store = OpenStore(root);
  MustPublish(*store);
  auto failed = store->Publish(TestManifest(), TestBasis(), [](const std::string& dir) {
    EXPECT_TRUE(WriteFileAtomically(dir + "/partial.bin", "half").ok());
    return absl::UnavailableError("disk on fire");
  });
  ASSERT_TRUE(absl::IsUnavailable(failed.status())) << failed.status();
  EXPECT_THAT(std::string(failed.status().message()), HasSubstr("disk on fire"));
  EXPECT_THAT(Entries(root + "/chairs"), ElementsAre(".last_version", ".publish.lock", "1"));
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));

  // The writer may not write the manifest itself.
  auto clash = store->Publish(TestManifest(), TestBasis(),
                              [](const std::string& dir) { return WriteFileAtomically(dir + "/manifest.json", "{}"); });
  EXPECT_TRUE(absl::IsInvalidArgument(clash.status())) << clash.status();
  EXPECT_THAT(Entries(root + "/chairs"), ElementsAre(".last_version", ".publish.lock", "1"));
  // The next publish still gets version 2.
  EXPECT_EQ(MustPublish(*store)->manifest.version, 2);
}

TEST(ModelStoreTest, PublishRefusesBadInput) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  auto store = OpenStore(root);
  for (const std::string bad : {"", "../evil", "a/b", ".hidden"}) {
    auto r = store->Publish(TestManifest(bad), TestBasis());
    EXPECT_TRUE(absl::IsInvalidArgument(r.status())) << bad << ": " << r.status();
  }
  ModelManifest m = TestManifest();
  m.config_json = "[1, 2]";
  EXPECT_TRUE(absl::IsInvalidArgument(store->Publish(m, TestBasis()).status()));
  m = TestManifest();
  m.metrics_json = "{not json";
  EXPECT_TRUE(absl::IsInvalidArgument(store->Publish(m, TestBasis()).status()));
  SavedBasis broken = TestBasis();
  broken.templates.clear();
  EXPECT_TRUE(absl::IsInvalidArgument(store->Publish(TestManifest(), broken).status()));
  EXPECT_THAT(Entries(root), IsEmpty());
}

TEST(ModelStoreTest, SecondStoreSeesVersionsPublishedElsewhere) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  auto writer = OpenStore(root);
  auto reader = OpenStore(root);
  MustPublish(*writer);
  ASSERT_TRUE(reader->Rescan().ok());
  EXPECT_THAT(reader->Versions("chairs"), ElementsAre(1));
  MustPublish(*writer);
  EXPECT_THAT(reader->Versions("chairs"), ElementsAre(1));  // not before a Rescan
  ASSERT_TRUE(reader->Rescan().ok());
  EXPECT_THAT(reader->Versions("chairs"), ElementsAre(1, 2));
  EXPECT_EQ(reader->Get("chairs").value()->manifest.version, 2);
  // And the other way round: the reader publishing numbers past what the writer published.
  EXPECT_EQ(MustPublish(*reader)->manifest.version, 3);
}

TEST(ModelStoreTest, CorruptedFileIsRefusedAndPreviousVersionServes) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  {
    auto store = OpenStore(root);
    MustPublish(*store);
    MustPublish(*store);
  }
  const std::string victim = root + "/chairs/2/basis/template-0.bin";
  std::string bytes = ReadFileToString(victim).value();
  bytes[bytes.size() / 2] ^= 0x40;
  WriteText(victim, bytes);

  auto store = OpenStore(root);
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_EQ(store->Get("chairs").value()->manifest.version, 1);
  EXPECT_THAT(RefusalOf(*store, "chairs", 2), HasSubstr("template-0.bin"));
  auto v2 = store->Get("chairs", 2);
  EXPECT_TRUE(absl::IsNotFound(v2.status()));
  EXPECT_THAT(std::string(v2.status().message()), HasSubstr("available versions: 1"));
  // Still refused on the next Rescan (and not logged again), until the directory changes.
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(RefusalOf(*store, "chairs", 2), HasSubstr("template-0.bin"));
  // A new publish goes past the refused version and serves.
  EXPECT_EQ(MustPublish(*store)->manifest.version, 3);
  EXPECT_EQ(store->Get("chairs").value()->manifest.version, 3);
}

TEST(ModelStoreTest, UnlistedFileIsRefused) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  MustPublish(*OpenStore(root));
  WriteText(root + "/chairs/1/basis/extra.bin", "surprise");
  auto store = OpenStore(root);
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), IsEmpty());
  EXPECT_THAT(RefusalOf(*store, "chairs", 1), HasSubstr("basis/extra.bin"));
  EXPECT_THAT(RefusalOf(*store, "chairs", 1), HasSubstr("not listed"));
  EXPECT_TRUE(absl::IsNotFound(store->Get("chairs").status()));
}

TEST(ModelStoreTest, SymlinkIsRefused) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  MustPublish(*OpenStore(root));
  fs::create_symlink("/etc/passwd", root + "/chairs/1/link");
  auto store = OpenStore(root);
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(RefusalOf(*store, "chairs", 1), HasSubstr("link"));
}

// Edits a manifest as a tool would that knows the format: the manifest's own checksum is recomputed, so that what
// is refused is the edit itself. `keep_checksum` leaves the old checksum, as damage or a careless hand edit would.
void EditManifest(const std::string& dir, const std::function<void(Json&)>& edit, bool keep_checksum = false) {
  Json j = ReadManifest(dir);
  const Json before = j.value("manifest_xxh3_128", Json());
  edit(j);
  // An edit of the checksum itself is kept as it is.
  const bool checksum_edited = j.value("manifest_xxh3_128", Json()) != before;
  if (!keep_checksum && !checksum_edited && j.contains("manifest_xxh3_128")) {
    j["manifest_xxh3_128"] = ManifestChecksum(j.dump()).value();
  }
  WriteText(dir + "/manifest.json", j.dump(2));
}

TEST(ModelStoreTest, BadManifestsAreRefused) {
  struct Case {
    std::string what;
    std::function<void(Json&)> edit;
    std::string expect;
  };
  const std::vector<Case> cases = {
      {"unknown key", [](Json& j) { j["colour"] = "blue"; }, "colour"},
      {"wrong name", [](Json& j) { j["name"] = "tables"; }, "name"},
      {"wrong version", [](Json& j) { j["version"] = 7; }, "version"},
      {"wrong format", [](Json& j) { j["format"] = "meshae-basis"; }, "format"},
      {"future format version", [](Json& j) { j["format_version"] = 3; }, "format_version"},
      {"format 2 without its checksum", [](Json& j) { j.erase("manifest_xxh3_128"); }, "manifest_xxh3_128"},
      {"malformed checksum", [](Json& j) { j["manifest_xxh3_128"] = "xyz"; }, "manifest_xxh3_128"},
      {"config not an object", [](Json& j) { j["config"] = "k1=12"; }, "config"},
      {"missing kind", [](Json& j) { j.erase("kind"); }, "kind"},
      {"dot-dot path", [](Json& j) { j["files"].push_back({{"path", "../1/manifest.json"}, {"bytes", 1},
                                                           {"xxh3_128", std::string(32, '0')}}); }, "../1"},
      {"absolute path", [](Json& j) { j["files"][0]["path"] = "/etc/passwd"; }, "/etc/passwd"},
      {"unnormalised path", [](Json& j) { j["files"][0]["path"] = "basis//manifest.json"; }, "basis//"},
      {"listed but missing", [](Json& j) { j["files"].push_back({{"path", "ghost.bin"}, {"bytes", 1},
                                                                 {"xxh3_128", std::string(32, '0')}}); }, "ghost.bin"},
      {"wrong size", [](Json& j) { j["files"][0]["bytes"] = j["files"][0]["bytes"].get<int64_t>() + 1; }, "bytes"},
      {"not json", nullptr, "JSON"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    ScratchDir scratch;
    const std::string root = scratch.Sub("store");
    {
      auto store = OpenStore(root);
      MustPublish(*store);
      MustPublish(*store);
    }
    if (c.edit) {
      EditManifest(root + "/chairs/2", c.edit);
    } else {
      WriteText(root + "/chairs/2/manifest.json", "{\"format\": ");
    }
    auto store = OpenStore(root);
    ASSERT_TRUE(store->Rescan().ok());
    EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
    EXPECT_THAT(RefusalOf(*store, "chairs", 2), HasSubstr(c.expect));
  }
}

TEST(ModelStoreTest, CopiedVersionWithMismatchedNameOrNumberIsRefused) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  MustPublish(*OpenStore(root));
  fs::copy(root + "/chairs/1", root + "/chairs/5", fs::copy_options::recursive);
  fs::create_directories(root + "/tables");
  fs::copy(root + "/chairs/1", root + "/tables/1", fs::copy_options::recursive);
  auto store = OpenStore(root);
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_THAT(store->Versions("tables"), IsEmpty());
  EXPECT_THAT(RefusalOf(*store, "chairs", 5), HasSubstr("version"));
  EXPECT_THAT(RefusalOf(*store, "tables", 1), HasSubstr("name"));
}

TEST(ModelStoreTest, RefusedVersionIsRetriedWhenReplaced) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  MustPublish(*OpenStore(root));
  fs::create_directories(root + "/chairs/2");  // a half-written version: no manifest
  auto store = OpenStore(root);
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(RefusalOf(*store, "chairs", 2), HasSubstr("manifest.json"));
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_EQ(store->Get("chairs").value()->manifest.version, 1);

  // An operator replaces it with a good copy (edited to say version 2): picked up by the next Rescan.
  fs::remove_all(root + "/chairs/2");
  fs::copy(root + "/chairs/1", root + "/chairs/2", fs::copy_options::recursive);
  EditManifest(root + "/chairs/2", [](Json& j) { j["version"] = 2; });
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1, 2));
  EXPECT_EQ(RefusalOf(*store, "chairs", 2), "");
}

TEST(ModelStoreTest, DeletedVersionDisappearsAfterRescan) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  auto store = OpenStore(root);
  MustPublish(*store);
  auto v2 = MustPublish(*store);
  ASSERT_NE(v2, nullptr);
  fs::remove_all(root + "/chairs/2");
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_EQ(store->Get("chairs").value()->manifest.version, 1);
  // A holder keeps a usable model.
  EXPECT_EQ(v2->basis->templates.size(), 1u);
  fs::remove_all(root + "/chairs");
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->List(), IsEmpty());
}

TEST(ModelStoreTest, GetNotFoundMessages) {
  ScratchDir scratch;
  auto store = OpenStore(scratch.Sub("store"));
  auto unknown = store->Get("sofas");
  ASSERT_TRUE(absl::IsNotFound(unknown.status()));
  EXPECT_THAT(std::string(unknown.status().message()), HasSubstr("sofas"));
  MustPublish(*store);
  MustPublish(*store);
  auto missing = store->Get("chairs", 9);
  ASSERT_TRUE(absl::IsNotFound(missing.status()));
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("chairs"));
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("1, 2"));
}

TEST(ModelStoreTest, IgnoresStagingAndOddDirectoriesAndRemovesStaleStaging) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  auto store = OpenStore(root);
  MustPublish(*store);
  // A crashed publish's staging directory, a non-canonical number, a non-numeric name, an invalid model name.
  fs::create_directories(root + "/chairs/.2.tmp-123-deadbeef/basis");
  fs::create_directories(root + "/chairs/02");
  fs::create_directories(root + "/chairs/latest");
  fs::create_directories(root + "/-bad name/1");
  fs::create_directories(root + "/.trash/1");
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_THAT(store->Refused(), IsEmpty());
  ASSERT_EQ(store->List().size(), 1u);
  EXPECT_EQ(MustPublish(*store)->manifest.version, 2);
  EXPECT_FALSE(fs::exists(root + "/chairs/.2.tmp-123-deadbeef"));
}

TEST(ModelStoreTest, ConcurrentReadersWhilePublishing) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  auto store = OpenStore(root);
  MustPublish(*store);
  std::atomic<bool> done{false};
  std::atomic<int> failures{0};
  std::atomic<int64_t> reads{0};
  std::vector<std::thread> readers;
  for (int t = 0; t < 4; ++t) {
    readers.emplace_back([&, t] {
      while (!done.load()) {
        if (t == 3) {
          if (!store->Rescan().ok()) ++failures;
        }
        auto got = store->Get("chairs");
        if (!got.ok() || *got == nullptr || (*got)->basis == nullptr || (*got)->basis->templates.size() != 1 ||
            (*got)->basis->templates[0].Ytilde.rows() != 12) {
          ++failures;
        }
        for (const auto& m : store->List()) {
          if (m == nullptr || m->basis == nullptr || m->manifest.name != "chairs") ++failures;
        }
        if (store->Versions("chairs").empty()) ++failures;
        ++reads;
      }
    });
  }
  while (reads.load() < 8) std::this_thread::yield();  // readers are running before the first publish
  for (int i = 0; i < 3; ++i) MustPublish(*store);
  const int64_t after_publish = reads.load();
  while (reads.load() < after_publish + 8) std::this_thread::yield();  // and a few reads after the last
  done = true;
  for (auto& r : readers) r.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_GT(reads.load(), 0);
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1, 2, 3, 4));
  EXPECT_THAT(store->Refused(), IsEmpty());
}

TEST(ModelStoreTest, ConcurrentPublishersGetDistinctVersions) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  // Two stores on one root stand in for two processes: the lock file serialises them.
  auto a = OpenStore(root);
  auto b = OpenStore(root);
  std::vector<int64_t> va, vb;
  std::thread ta([&] { for (int i = 0; i < 2; ++i) va.push_back(MustPublish(*a)->manifest.version); });
  std::thread tb([&] { for (int i = 0; i < 2; ++i) vb.push_back(MustPublish(*b)->manifest.version); });
  ta.join();
  tb.join();
  std::vector<int64_t> all = va;
  all.insert(all.end(), vb.begin(), vb.end());
  std::sort(all.begin(), all.end());
  EXPECT_THAT(all, ElementsAre(1, 2, 3, 4));
  auto c = OpenStore(root);
  ASSERT_TRUE(c->Rescan().ok());
  EXPECT_THAT(c->Versions("chairs"), ElementsAre(1, 2, 3, 4));
}

}  // namespace
}  // namespace meshae

namespace meshae {
namespace {

TEST(ModelStoreTest, ManifestChangedAfterWritingIsRefused) {
  // A one-byte change of the kind, and a changed config value: valid JSON, every listed file intact, yet not what
  // was published.
  const std::vector<std::pair<std::string, std::function<void(Json&)>>> edits = {
      {"kind", [](Json& j) { j["kind"] = "linean"; }},
      {"config value", [](Json& j) { j["config"]["k2"] = 9; }},
  };
  for (const auto& [what, edit] : edits) {
    SCOPED_TRACE(what);
    ScratchDir scratch;
    const std::string root = scratch.Sub("store");
    {
      auto store = OpenStore(root);
      MustPublish(*store);
      MustPublish(*store);
    }
    EditManifest(root + "/chairs/2", edit, /*keep_checksum=*/true);
    auto store = OpenStore(root);
    ASSERT_TRUE(store->Rescan().ok());
    EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
    EXPECT_THAT(RefusalOf(*store, "chairs", 2), HasSubstr("does not match its own checksum"));
    EXPECT_EQ(store->Get("chairs").value()->manifest.version, 1);
  }
}

TEST(ModelStoreTest, FormatVersion1WithoutChecksumIsStillRead) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  MustPublish(*OpenStore(root));
  EditManifest(root + "/chairs/1", [](Json& j) {
    j.erase("manifest_xxh3_128");
    j["format_version"] = 1;
  });
  auto store = OpenStore(root);
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
}

TEST(ModelStoreTest, PlainCopyScannedBeforeItsLastFileLandedIsLoadedOnceComplete) {
  ScratchDir scratch;
  const std::string source = scratch.Sub("lab-model");
  auto written = WriteModelDirectory(source, [] {
    ModelManifest m = TestManifest();
    m.version = 1;
    return m;
  }(), TestBasis(), [](const std::string& dir) { return WriteFileAtomically(dir + "/weights.bin", "w8"); });
  ASSERT_TRUE(written.ok()) << written.status();

  const std::string root = scratch.Sub("store");
  auto store = OpenStore(root);
  // `cp -r` in progress: the manifest and the basis are there, the weights not yet.
  fs::create_directories(root + "/chairs");
  fs::copy(source, root + "/chairs/1", fs::copy_options::recursive);
  fs::remove(root + "/chairs/1/weights.bin");
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(RefusalOf(*store, "chairs", 1), HasSubstr("weights.bin"));
  EXPECT_THAT(store->Versions("chairs"), IsEmpty());

  // The last file lands (the directory and manifest are untouched): the next scan loads the version.
  fs::copy_file(source + "/weights.bin", root + "/chairs/1/weights.bin");
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_EQ(RefusalOf(*store, "chairs", 1), "");
}

TEST(ModelStoreTest, UnchangedRefusedVersionIsNotReloaded) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  MustPublish(*OpenStore(root));
  int checks = 0;
  ModelStoreOptions options;
  options.check_loaded = [&checks](const StoredModel&) {
    ++checks;
    return absl::FailedPreconditionError("the codec does not load");
  };
  auto store = ModelStore::Open(root, options).value();
  ASSERT_TRUE(store->Rescan().ok());
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_EQ(checks, 1);
}

TEST(ModelStoreTest, VersionFailingTheCompleteLoadIsRefusedAndNeverPublished) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  MustPublish(*OpenStore(root));
  ModelStoreOptions options;
  // Stands for the kind's loader: refuses a config it cannot serve.
  options.check_loaded = [](const StoredModel& model) -> absl::Status {
    const Json config = Json::parse(model.manifest.config_json);
    if (config.value("k2", 0) != 10) return absl::InvalidArgumentError("config k2 is not servable");
    return absl::OkStatus();
  };
  {
    auto checked = ModelStore::Open(root, options).value();
    ASSERT_TRUE(checked->Rescan().ok());
    EXPECT_THAT(checked->Versions("chairs"), ElementsAre(1));
  }
  // A hand-edited, correctly re-checksummed version 2 whose config the loader refuses: v1 keeps serving.
  fs::copy(root + "/chairs/1", root + "/chairs/2", fs::copy_options::recursive);
  EditManifest(root + "/chairs/2", [](Json& j) {
    j["version"] = 2;
    j["config"]["k2"] = 11;
  });
  auto store = ModelStore::Open(root, options).value();
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_THAT(RefusalOf(*store, "chairs", 2), HasSubstr("config k2 is not servable"));

  // Publish runs the same load on its staging directory: nothing becomes visible, the number is not used up.
  ModelManifest bad = TestManifest();
  bad.config_json = R"({"k1": 12, "k2": 11})";
  auto published = store->Publish(bad, TestBasis());
  EXPECT_TRUE(absl::IsInvalidArgument(published.status())) << published.status();
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  auto good = store->Publish(TestManifest(), TestBasis());
  ASSERT_TRUE(good.ok()) << good.status();
  EXPECT_EQ((*good)->manifest.version, 3);  // 2 is on disk (refused), so the next number is 3
}

TEST(ModelStoreTest, ListedFileChangedAfterLoadingIsRefusedAtItsRead) {
  ScratchDir scratch;
  auto store = OpenStore(scratch.Sub("store"));
  auto published = MustPublish(*store, "chairs", [](const std::string& dir) {
    return WriteFileAtomically(dir + "/weights.bin", "original weights");
  });
  ASSERT_NE(published, nullptr);
  EXPECT_EQ(ReadListedModelFile(*published, "weights.bin", 1 << 20).value(), "original weights");
  WriteText(published->directory + "/weights.bin", "replaced weights");
  const absl::Status changed = ReadListedModelFile(*published, "weights.bin", 1 << 20).status();
  EXPECT_TRUE(absl::IsDataLoss(changed)) << changed;
  EXPECT_THAT(std::string(changed.message()), HasSubstr("weights.bin"));
  EXPECT_TRUE(absl::IsNotFound(ReadListedModelFile(*published, "other.bin", 1 << 20).status()));
}

}  // namespace
}  // namespace meshae

namespace meshae {
namespace {

// Text nested far deeper than any manifest (a few hundred KB, under the size cap) is refused before it is parsed:
// parsing and printing it recursively overflowed the stack (found by fuzz/model_manifest_fuzz).
TEST(ModelStoreTest, ADeeplyNestedManifestIsRefusedNotACrash) {
  ScratchDir scratch;
  const std::string root = scratch.Sub("store");
  MustPublish(*OpenStore(root));
  fs::create_directories(root + "/chairs/2");
  WriteText(root + "/chairs/2/manifest.json",
            "{\"config\": " + std::string(100000, '[') + std::string(100000, ']') + "}");
  auto store = OpenStore(root);
  ASSERT_TRUE(store->Rescan().ok());
  EXPECT_THAT(store->Versions("chairs"), ElementsAre(1));
  EXPECT_THAT(RefusalOf(*store, "chairs", 2), HasSubstr("nests deeper than 64"));
}

}  // namespace
}  // namespace meshae
