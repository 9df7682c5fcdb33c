// meshae-lab fmn and codec-eval as a user runs them, on a small synthetic collection (3 categories x 4 shapes,
// 520-650 vertices: the template links' axiomatic matching takes 500 ZoomOut samples per mesh): the saved basis
// and the JSON reports, a saved basis reused by codec-eval, axiomatic maps on a flat directory, and the failures
// (missing dataset, k2 > k1, an unrelated output directory, no ground truth) with their exit codes and messages.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/tools/lab/lab_runner.h"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout
  std::string errors;  // stderr
};

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::vector<std::string> Entries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

class BasisCommandsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("meshae_basis_commands_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const RunResult synth =
        Run("synth " + Data() + " --seed 4 --shapes-per-category 4 --min-vertices 520 --max-vertices 650");
    ASSERT_EQ(synth.exit_code, 0) << synth.errors;
    fmn_ = new RunResult(Run("fmn --dataset " + Data() + " --k1 12 --k2 10 --out " + Basis() + " --json"));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete fmn_;
    delete dir_;
  }

  // stderr goes to a file so that the messages of failures can be checked too.
  static RunResult Run(const std::string& args) {
    const fs::path err = *dir_ / "stderr.txt";
    const meshae::testing::LabRunResult run = meshae::testing::RunLabBinary(args, "2>" + err.string());
    RunResult result;
    result.exit_code = run.exit_code;
    result.output = run.output;
    result.errors = ReadAll(err);
    return result;
  }
  static Json ParseOrFail(const RunResult& run) {
    Json j = Json::parse(run.output, nullptr, /*allow_exceptions=*/false);
    EXPECT_FALSE(j.is_discarded()) << run.output;
    return j;
  }

  static std::string Data() { return (*dir_ / "synthetic").string(); }
  static std::string Basis() { return (*dir_ / "basis").string(); }
  static std::string Sub(const std::string& name) { return (*dir_ / name).string(); }
  // Shape names of the collection (its OFF files).
  static std::vector<std::string> ShapeNames() {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(fs::path(Data()) / "shapes")) {
      if (e.path().extension() == ".off") names.push_back(e.path().stem().string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }
  // Checks a codec-eval report against its own parts: the top-level figures are the means over the results,
  // per-vertex = sum / vertices, the categories partition the results, by_detail holds both variants.
  static void CheckCodecReport(const Json& j, const std::string& detail) {
    ASSERT_TRUE(j.contains("results")) << j.dump();
    const Json& results = j["results"];
    ASSERT_TRUE(results.is_array());
    ASSERT_GT(results.size(), 0u);
    EXPECT_EQ(j["shapes"].get<size_t>(), results.size());
    EXPECT_EQ(j["detail"], detail);
    double sum = 0, per_vertex = 0;
    std::set<std::string> names;
    std::set<std::string> categories;
    const std::vector<std::string> all = ShapeNames();
    for (const Json& r : results) {
      const std::string name = r["shape"];
      EXPECT_TRUE(names.insert(name).second) << name;
      EXPECT_TRUE(std::binary_search(all.begin(), all.end(), name)) << name;
      EXPECT_EQ(name.find("_000"), std::string::npos) << "a template is a train shape: " << name;
      categories.insert(r["category"].get<std::string>());
      const double s = r["mse_sum"], v = r["mse_per_vertex"];
      const int64_t vertices = r["vertices"];
      ASSERT_GT(vertices, 0);
      EXPECT_TRUE(std::isfinite(s));
      EXPECT_GT(s, 0);
      EXPECT_NEAR(v, s / static_cast<double>(vertices), 1e-12 * std::max(1.0, s));
      sum += s;
      per_vertex += v;
    }
    const double n = static_cast<double>(results.size());
    const double mse_sum = j["mse_sum_per_shape"], mse_per_vertex = j["mse_per_vertex"];
    EXPECT_TRUE(std::isfinite(mse_per_vertex));
    EXPECT_GT(mse_per_vertex, 0);
    EXPECT_NEAR(mse_sum, sum / n, 1e-9 * std::max(1.0, mse_sum));
    EXPECT_NEAR(mse_per_vertex, per_vertex / n, 1e-9 * std::max(1.0, mse_per_vertex));

    ASSERT_TRUE(j["categories"].is_object());
    EXPECT_EQ(j["categories"].size(), 3u);
    EXPECT_EQ(j["categories"].size(), categories.size());
    int counted = 0;
    for (const auto& [name, c] : j["categories"].items()) {
      EXPECT_TRUE(categories.count(name)) << name;
      counted += c["shapes"].get<int>();
      EXPECT_GT(c["mse_sum_per_shape"].get<double>(), 0);
    }
    EXPECT_EQ(counted, static_cast<int>(results.size()));

    ASSERT_TRUE(j["by_detail"].contains("none"));
    ASSERT_TRUE(j["by_detail"].contains("template"));
    for (const char* d : {"none", "template"}) {
      const Json& b = j["by_detail"][d];
      EXPECT_EQ(b["shapes"].get<size_t>(), results.size()) << d;
      EXPECT_TRUE(std::isfinite(b["mse_per_vertex"].get<double>())) << d;
      EXPECT_GT(b["mse_per_vertex"].get<double>(), 0) << d;
      EXPECT_EQ(b["categories"].size(), 3u) << d;
    }
    // The top level is the chosen variant.
    EXPECT_EQ(j["by_detail"][detail]["mse_sum_per_shape"], j["mse_sum_per_shape"]);
    EXPECT_EQ(j["by_detail"][detail]["mse_per_vertex"], j["mse_per_vertex"]);
  }

  static fs::path* dir_;
  static RunResult* fmn_;
};
fs::path* BasisCommandsTest::dir_ = nullptr;
RunResult* BasisCommandsTest::fmn_ = nullptr;

TEST_F(BasisCommandsTest, FmnBuildsAndSavesABasis) {
  ASSERT_EQ(fmn_->exit_code, 0) << fmn_->errors;
  const Json j = ParseOrFail(*fmn_);
  // The "all" split by default: every shape of the collection.
  EXPECT_EQ(j["shapes"].get<size_t>(), ShapeNames().size());
  EXPECT_EQ(j["split"], "all");
  EXPECT_EQ(j["k1"], 12);
  EXPECT_EQ(j["k2"], 10);
  EXPECT_EQ(j["maps"], "gt");
  EXPECT_GT(j["edges"].get<int>(), 0);
  EXPECT_EQ(j["ground_truth_edges"].get<int>() + j["axiomatic_edges"].get<int>(), j["edges"].get<int>());
  EXPECT_EQ(j["axiomatic_edges"], 6);  // the links between the 3 templates, both directions
  EXPECT_TRUE(std::isfinite(j["consistency_error"].get<double>()));
  EXPECT_GE(j["consistency_error"].get<double>(), 0);
  EXPECT_GT(j["seconds"]["total"].get<double>(), 0);
  EXPECT_EQ(j["templates"].size(), 3u);

  const std::vector<double> limit = j["limit_eigenvalues"];
  ASSERT_EQ(limit.size(), 10u);
  EXPECT_EQ(limit[0], 0);
  EXPECT_TRUE(std::is_sorted(limit.begin(), limit.end()));
  EXPECT_GT(limit.back(), 0);

  // The saved basis says the same.
  const fs::path manifest = fs::path(Basis()) / "manifest.json";
  ASSERT_TRUE(fs::exists(manifest));
  const Json m = Json::parse(ReadAll(manifest));
  EXPECT_EQ(m["format"], "meshae-basis");
  EXPECT_EQ(m["config"]["k1"], 12);
  EXPECT_EQ(m["config"]["k2"], 10);
  EXPECT_EQ(m["config"]["num_edges"], j["edges"]);
  EXPECT_EQ(m["config"]["num_shapes"], j["shapes"]);
  EXPECT_EQ(m["templates"].size(), 3u);
  for (const Json& t : m["templates"]) EXPECT_TRUE(fs::exists(fs::path(Basis()) / t["file"].get<std::string>()));
  // Progress lines on stderr, not stdout (stdout is the JSON alone).
  EXPECT_NE(fmn_->errors.find("maps"), std::string::npos) << fmn_->errors;
}

TEST_F(BasisCommandsTest, CodecEvalBuildsFromTheTrainShapes) {
  const RunResult run = Run("codec-eval --dataset " + Data() + " --k1 12 --k2 10 --json");
  ASSERT_EQ(run.exit_code, 0) << run.errors;
  const Json j = ParseOrFail(run);
  EXPECT_EQ(j["k1"], 12);
  EXPECT_EQ(j["k2"], 10);
  EXPECT_EQ(j["split"], "default");
  CheckCodecReport(j, "none");
  // Train (the network) and test shapes partition the collection.
  EXPECT_EQ(j["basis"]["shapes"].get<size_t>() + j["results"].size(), ShapeNames().size());
  EXPECT_TRUE(j["basis"]["added_templates"].empty());
}

TEST_F(BasisCommandsTest, CodecEvalUsesASavedBasis) {
  ASSERT_EQ(fmn_->exit_code, 0) << fmn_->errors;
  // --k1/--k2 are overridden by the basis.
  const RunResult run = Run("codec-eval --basis " + Basis() + " --dataset " + Data() + " --k1 20 --k2 15 --json");
  ASSERT_EQ(run.exit_code, 0) << run.errors;
  const Json j = ParseOrFail(run);
  EXPECT_EQ(j["k1"], 12);
  EXPECT_EQ(j["k2"], 10);
  EXPECT_EQ(j["basis"]["dir"], Basis());
  EXPECT_EQ(j["basis"]["shapes"], ParseOrFail(*fmn_)["shapes"]);
  CheckCodecReport(j, "none");

  const RunResult detailed = Run("codec-eval --basis " + Basis() + " --dataset " + Data() + " --detail template --json");
  ASSERT_EQ(detailed.exit_code, 0) << detailed.errors;
  const Json d = ParseOrFail(detailed);
  CheckCodecReport(d, "template");
  // The same basis and shapes: both runs compute the same two variants.
  EXPECT_EQ(d["by_detail"], j["by_detail"]);
}

TEST_F(BasisCommandsTest, MissingDatasetFailsNamingThePath) {
  const std::string missing = Sub("no_such_dataset");
  const RunResult fmn = Run("fmn --dataset " + missing + " --k1 12 --k2 10 --out " + Sub("never"));
  EXPECT_NE(fmn.exit_code, 0);
  EXPECT_NE(fmn.errors.find(missing), std::string::npos) << fmn.errors;
  EXPECT_FALSE(fs::exists(Sub("never")));
  const RunResult eval = Run("codec-eval --dataset " + missing + " --k1 12 --k2 10");
  EXPECT_NE(eval.exit_code, 0);
  EXPECT_NE(eval.errors.find(missing), std::string::npos) << eval.errors;
  const RunResult basis = Run("codec-eval --basis " + Sub("no_such_basis") + " --dataset " + Data());
  EXPECT_NE(basis.exit_code, 0);
  EXPECT_NE(basis.errors.find(Sub("no_such_basis")), std::string::npos) << basis.errors;
}

TEST_F(BasisCommandsTest, K2AboveK1IsRefused) {
  for (const std::string& command : {"fmn --out " + Sub("k2_basis") + " ", std::string("codec-eval ")}) {
    const RunResult run = Run(command + "--dataset " + Data() + " --k1 10 --k2 12");
    EXPECT_NE(run.exit_code, 0) << command;
    EXPECT_NE(run.errors.find("k2"), std::string::npos) << run.errors;
    EXPECT_NE(run.errors.find("12"), std::string::npos) << run.errors;
    EXPECT_TRUE(run.output.empty()) << run.output;
  }
  EXPECT_FALSE(fs::exists(Sub("k2_basis")));
}

// A flat directory of two worms (no ground truth): fmn builds with axiomatic maps; onto an unrelated non-empty
// directory it fails and leaves the directory (and its parent) as they were; codec-eval refuses to score.
TEST_F(BasisCommandsTest, FlatDatasetAxiomaticMapsAndUnrelatedOutput) {
  const fs::path flat = Sub("flat");
  fs::create_directories(flat);
  for (const char* name : {"worm_000.off", "worm_001.off"}) {
    fs::copy_file(fs::path(Data()) / "shapes" / name, flat / name);
  }
  const RunResult gt = Run("fmn --dataset " + flat.string() + " --k1 12 --k2 10 --out " + Sub("flat_gt"));
  EXPECT_NE(gt.exit_code, 0);
  EXPECT_NE(gt.errors.find("ground-truth"), std::string::npos) << gt.errors;

  const RunResult axiomatic =
      Run("fmn --dataset " + flat.string() + " --maps axiomatic --k1 12 --k2 10 --out " + Sub("flat_basis") + " --json");
  ASSERT_EQ(axiomatic.exit_code, 0) << axiomatic.errors;
  const Json j = ParseOrFail(axiomatic);
  EXPECT_EQ(j["shapes"], 2);
  EXPECT_EQ(j["edges"], 2);
  EXPECT_EQ(j["axiomatic_edges"], 2);
  EXPECT_EQ(j["ground_truth_edges"], 0);
  EXPECT_TRUE(fs::exists(fs::path(Sub("flat_basis")) / "manifest.json"));

  const fs::path parent = Sub("unrelated_parent");
  const fs::path unrelated = parent / "mine";
  fs::create_directories(unrelated);
  {
    std::ofstream(unrelated / "keep.txt") << "precious\n";
  }
  const std::vector<std::string> before = Entries(parent);
  const RunResult clash =
      Run("fmn --dataset " + flat.string() + " --maps axiomatic --k1 12 --k2 10 --out " + unrelated.string());
  EXPECT_NE(clash.exit_code, 0);
  EXPECT_NE(clash.errors.find(unrelated.string()), std::string::npos) << clash.errors;
  EXPECT_EQ(ReadAll(unrelated / "keep.txt"), "precious\n");
  EXPECT_EQ(Entries(unrelated), std::vector<std::string>{"keep.txt"});
  EXPECT_EQ(Entries(parent), before);  // no temporary sibling left behind

  // Nothing to score (no ground truth, and the default split "all" has no test shapes).
  const RunResult eval = Run("codec-eval --dataset " + flat.string() + " --k1 12 --k2 10");
  EXPECT_NE(eval.exit_code, 0);
  EXPECT_FALSE(eval.errors.empty());
}

}  // namespace
