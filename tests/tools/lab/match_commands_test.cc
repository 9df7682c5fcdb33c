// meshae-lab match and match-eval as a user runs them, on a small synthetic collection: the map file, the JSON
// reports, --limit, and the failures (missing files, unknown shape names) with their exit codes and messages.
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/tools/lab/lab_runner.h"

namespace {

namespace fs = std::filesystem;

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout
  std::string errors;  // stderr
};

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

class MatchCommandsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("meshae_match_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const RunResult synth = Run("synth " + Data().string() +
                                " --seed 5 --shapes-per-category 3 --min-vertices 800 --max-vertices 1200");
    ASSERT_EQ(synth.exit_code, 0) << synth.errors;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }

  // stderr goes to a file rather than the pipe so that the messages of failures can be checked too.
  static RunResult Run(const std::string& args) {
    const fs::path err = *dir_ / "stderr.txt";
    const meshae::testing::LabRunResult run = meshae::testing::RunLabBinary(args, "2>" + err.string());
    RunResult result;
    result.exit_code = run.exit_code;
    result.output = run.output;
    result.errors = ReadAll(err);
    return result;
  }

  static fs::path Data() { return *dir_ / "data"; }
  static std::string Shape(const std::string& name) { return (Data() / "shapes" / (name + ".off")).string(); }
  static int VertexCount(const std::string& name) {  // OFF header: "OFF" then "V F E"
    std::ifstream in(Shape(name));
    std::string magic;
    int vertices = -1;
    in >> magic >> vertices;
    return vertices;
  }
  static std::string WritePairs(const std::string& file, const std::string& contents) {
    const fs::path path = *dir_ / file;
    std::ofstream(path) << contents;
    return path.string();
  }

  static fs::path* dir_;
};
fs::path* MatchCommandsTest::dir_ = nullptr;

TEST_F(MatchCommandsTest, MatchWritesOneSourceVertexPerTargetVertex) {
  const fs::path map = *dir_ / "map.txt";
  const RunResult r = Run("match " + Shape("quadruped_000") + " " + Shape("quadruped_001") + " --out " +
                          map.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  const int source_vertices = VertexCount("quadruped_000"), target_vertices = VertexCount("quadruped_001");
  EXPECT_EQ(j["source_vertices"].get<int>(), source_vertices);
  EXPECT_EQ(j["target_vertices"].get<int>(), target_vertices);
  for (const char* stage : {"spectra", "fmap", "zoomout", "total"}) {
    ASSERT_TRUE(j["seconds"].contains(stage)) << stage;
    EXPECT_GE(j["seconds"][stage].get<double>(), 0.0) << stage;
  }
  EXPECT_GE(j["seconds"]["total"].get<double>(), j["seconds"]["spectra"].get<double>());

  std::ifstream in(map);
  std::string line;
  int lines = 0;
  while (std::getline(in, line)) {
    ++lines;
    const int v = std::stoi(line);
    ASSERT_GE(v, 0) << "line " << lines;
    ASSERT_LT(v, source_vertices) << "line " << lines;
  }
  EXPECT_EQ(lines, target_vertices);
}

TEST_F(MatchCommandsTest, MatchWithoutJsonIsReadableAndTakesTheMatchingFlags) {
  const fs::path map = *dir_ / "map_sampled.txt";
  const RunResult r = Run("match " + Shape("star_000") + " " + Shape("star_001") + " --out " + map.string() +
                          " --zoomout-samples 300 --k-fit 20 --k-end 60 --step 4");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.output.find("seconds"), std::string::npos);
  EXPECT_TRUE(fs::exists(map));
}

TEST_F(MatchCommandsTest, MatchEvalScoresPairsWithinACategory) {
  // The quadrupeds: their left-right symmetry is what the orientation term resolves (plain WKS scored 29.9, 4.6
  // and 29.5 on these pairs when this was written; with the term 1.7 each). The stars are rotationally symmetric
  // and no intrinsic method can tell their arms apart (~50), so they are left out of the bound.
  const std::string pairs = WritePairs("pairs.txt",
                                       "quadruped_000 quadruped_001\n"
                                       "# a comment\n"
                                       "quadruped_000\tquadruped_002\n"
                                       "quadruped_001 quadruped_002\n");
  const RunResult r = Run("match-eval --dataset " + Data().string() + " --pairs " + pairs +
                          " --orientation-weight 0.1 --zoomout-samples 300 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["pairs"].get<int>(), 3);
  EXPECT_EQ(j["geodesic_method"].get<std::string>(), "dijkstra");
  ASSERT_TRUE(j["mean_geodesic_error_x100"].is_number());
  ASSERT_TRUE(j["median_geodesic_error_x100"].is_number());
  const double mean = j["mean_geodesic_error_x100"].get<double>();
  EXPECT_TRUE(std::isfinite(mean));
  EXPECT_GE(mean, 0.0);
  EXPECT_LT(mean, 10.0);  // a flipped or broken map scores far above this
  EXPECT_GE(j["seconds_per_pair"].get<double>(), 0.0);
  ASSERT_EQ(j["results"].size(), 3u);
  EXPECT_EQ(j["results"][1]["source"].get<std::string>(), "quadruped_000");
  EXPECT_EQ(j["results"][1]["target"].get<std::string>(), "quadruped_002");
  double sum = 0;
  for (const nlohmann::json& pair : j["results"]) {
    for (const char* key : {"mean", "median", "seconds"}) EXPECT_TRUE(pair[key].is_number()) << key;
    sum += pair["mean"].get<double>();
  }
  EXPECT_NEAR(mean, sum / 3, 1e-9);  // the mean over pairs of the per-pair means
  // One progress line per pair on stderr.
  EXPECT_NE(r.errors.find("[3/3]"), std::string::npos) << r.errors;
}

TEST_F(MatchCommandsTest, MatchEvalOfAShapeWithItselfIsExact) {
  const std::string pairs = WritePairs("pairs_self.txt", "worm_001 worm_001\n");
  const RunResult r = Run("match-eval --dataset " + Data().string() + " --pairs " + pairs + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_LT(j["mean_geodesic_error_x100"].get<double>(), 1e-9);
  EXPECT_GT(j["results"][0]["points"].get<int>(), 0);
}

TEST_F(MatchCommandsTest, MatchEvalRespectsLimitAndHeat) {
  const std::string pairs = WritePairs("pairs_limit.txt",
                                       "quadruped_000 quadruped_001\n"
                                       "quadruped_001 quadruped_002\n"
                                       "star_000 star_001\n");
  const RunResult r = Run("match-eval --dataset " + Data().string() + " --pairs " + pairs +
                          " --limit 1 --geodesic heat --zoomout-samples 300 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["pairs"].get<int>(), 1);
  EXPECT_EQ(j["results"].size(), 1u);
  EXPECT_EQ(j["geodesic_method"].get<std::string>(), "heat");
  EXPECT_TRUE(std::isfinite(j["mean_geodesic_error_x100"].get<double>()));
  // With one pair the median over pairs is that pair's mean.
  EXPECT_DOUBLE_EQ(j["median_geodesic_error_x100"].get<double>(), j["results"][0]["mean"].get<double>());
}

TEST_F(MatchCommandsTest, MissingFilesFailWithAMessage) {
  const std::string out = (*dir_ / "never.txt").string();
  RunResult r = Run("match /nonexistent/a.off " + Shape("star_000") + " --out " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("/nonexistent/a.off"), std::string::npos) << r.errors;
  EXPECT_FALSE(fs::exists(out));

  r = Run("match-eval --dataset /nonexistent/dataset --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(r.errors.empty());

  r = Run("match-eval --dataset " + Data().string() + " --pairs /nonexistent/pairs.txt --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("pairs.txt"), std::string::npos) << r.errors;

  EXPECT_NE(Run("match " + Shape("star_000")).exit_code, 0);  // no target, no --out
}

TEST_F(MatchCommandsTest, UnknownShapeNamesInThePairsFileFail) {
  const std::string pairs = WritePairs("pairs_bad.txt", "star_000 star_001\nstar_000 no_such_shape\n");
  const RunResult r = Run("match-eval --dataset " + Data().string() + " --pairs " + pairs + " --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("no_such_shape"), std::string::npos) << r.errors;
  EXPECT_TRUE(r.output.empty());  // refused before any pair was matched
}

}  // namespace
