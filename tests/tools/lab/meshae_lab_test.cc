// meshae-lab as a user runs it: the binary, its JSON output and its exit codes.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/tools/lab/lab_runner.h"

namespace {

namespace fs = std::filesystem;

using RunResult = meshae::testing::LabRunResult;

RunResult RunLab(const std::string& args) { return meshae::testing::RunLabBinary(args, "2>/dev/null"); }

class MeshaeLabTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("meshae_lab_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    const RunResult synth = RunLab("synth " + dir_->string() + " --seed 3 --shapes-per-category 2");
    ASSERT_EQ(synth.exit_code, 0) << synth.output;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string FirstShape() {
    for (const auto& entry : fs::directory_iterator(*dir_ / "shapes")) return entry.path().string();
    return "";
  }
  static fs::path* dir_;
};
fs::path* MeshaeLabTest::dir_ = nullptr;

TEST_F(MeshaeLabTest, SynthWritesTheFaustLayout) {
  EXPECT_TRUE(fs::exists(*dir_ / "collection.json"));
  EXPECT_TRUE(fs::is_directory(*dir_ / "shapes"));
  EXPECT_TRUE(fs::is_directory(*dir_ / "corres"));
  int shapes = 0;
  for (const auto& entry : fs::directory_iterator(*dir_ / "shapes")) {
    ++shapes;
    EXPECT_TRUE(fs::exists(*dir_ / "corres" / (entry.path().stem().string() + ".vts")));
  }
  EXPECT_GE(shapes, 4);
}

TEST_F(MeshaeLabTest, SpectrumJsonHasEveryField) {
  const RunResult r = RunLab("spectrum " + FirstShape() + " --k 32 --json");
  ASSERT_EQ(r.exit_code, 0);
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_GT(j["vertices"].get<int>(), 900);
  EXPECT_GT(j["faces"].get<int>(), 1800);
  EXPECT_EQ(j["k"].get<int>(), 32);
  const std::vector<double> values = j["eigenvalues"].get<std::vector<double>>();
  ASSERT_EQ(values.size(), 32u);
  EXPECT_GE(values[0], 0.0);
  for (size_t i = 1; i < values.size(); ++i) EXPECT_LE(values[i - 1], values[i]);
  EXPECT_LT(j["orthonormality_error"].get<double>(), 1e-8);
  for (const char* stage : {"load", "laplacian", "eigensolve", "operators", "total"}) {
    EXPECT_GE(j["seconds"][stage].get<double>(), 0.0) << stage;
  }
  EXPECT_GE(j["seconds"]["total"].get<double>(), j["seconds"]["eigensolve"].get<double>());
}

TEST_F(MeshaeLabTest, SpectrumWithoutJsonIsReadable) {
  const RunResult r = RunLab("spectrum " + FirstShape() + " --k 16");
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("eigenpairs"), std::string::npos);
  EXPECT_NE(r.output.find("seconds"), std::string::npos);
}

TEST_F(MeshaeLabTest, ConvertRoundTripsThroughDracoAndPly) {
  const std::string drc = (*dir_ / "x.drc").string(), ply = (*dir_ / "x.ply").string();
  ASSERT_EQ(RunLab("convert " + FirstShape() + " " + drc).exit_code, 0);
  ASSERT_EQ(RunLab("convert " + drc + " " + ply + " --binary").exit_code, 0);
  const RunResult v = RunLab("validate " + ply + " --json");
  ASSERT_EQ(v.exit_code, 0);
  EXPECT_TRUE(nlohmann::json::parse(v.output)["valid"].get<bool>());
}

TEST_F(MeshaeLabTest, ValidateReportsAndFailsOnBadFiles) {
  const fs::path bad = *dir_ / "bad.off";
  std::ofstream(bad) << "OFF\n3 1 0\n0 0 0\n1 0 0\nnan 1 0\n3 0 1 7\n";
  const RunResult v = RunLab("validate " + bad.string() + " --json");
  EXPECT_EQ(v.exit_code, 1);
  const nlohmann::json j = nlohmann::json::parse(v.output);
  EXPECT_FALSE(j["valid"].get<bool>());
  EXPECT_FALSE(j["error"].get<std::string>().empty());
}

TEST_F(MeshaeLabTest, MissingFilesAndBadArgumentsFail) {
  EXPECT_EQ(RunLab("spectrum /nonexistent/mesh.off --json").exit_code, 1);
  EXPECT_NE(RunLab("spectrum").exit_code, 0);          // missing argument
  EXPECT_NE(RunLab("no-such-command").exit_code, 0);
  EXPECT_NE(RunLab("spectrum x.off --k 0").exit_code, 0);
}

TEST_F(MeshaeLabTest, SurveyProcessesTheCollection) {
  const RunResult r = RunLab("survey " + (*dir_ / "shapes").string() + " --k 24 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["failures"].get<int>(), 0);
  EXPECT_GE(j["meshes"].get<int>(), 4);
}

}  // namespace
