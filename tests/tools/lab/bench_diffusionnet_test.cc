// meshae-lab bench diffusionnet: runs on a small generated mesh and reports every field.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/tools/lab/lab_runner.h"

namespace {

namespace fs = std::filesystem;

// A latitude-longitude sphere as OBJ text: (rings - 1) * segments + 2 vertices.
std::string UvSphereObj(int rings, int segments) {
  std::string obj = "v 0 0 1\n";
  for (int r = 1; r < rings; ++r) {
    const double theta = M_PI * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double phi = 2 * M_PI * s / segments;
      obj += "v " + std::to_string(std::sin(theta) * std::cos(phi)) + " " + std::to_string(std::sin(theta) * std::sin(phi)) +
             " " + std::to_string(std::cos(theta)) + "\n";
    }
  }
  obj += "v 0 0 -1\n";
  const int south = (rings - 1) * segments + 2;
  auto ring = [&](int r, int s) { return 2 + (r - 1) * segments + (s % segments); };  // 1-based OBJ index
  for (int s = 0; s < segments; ++s) obj += "f 1 " + std::to_string(ring(1, s)) + " " + std::to_string(ring(1, s + 1)) + "\n";
  for (int r = 1; r + 1 < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = ring(r, s), b = ring(r + 1, s), c = ring(r + 1, s + 1), d = ring(r, s + 1);
      obj += "f " + std::to_string(a) + " " + std::to_string(b) + " " + std::to_string(c) + "\n";
      obj += "f " + std::to_string(a) + " " + std::to_string(c) + " " + std::to_string(d) + "\n";
    }
  }
  for (int s = 0; s < segments; ++s) {
    obj += "f " + std::to_string(south) + " " + std::to_string(ring(rings - 1, s + 1)) + " " +
           std::to_string(ring(rings - 1, s)) + "\n";
  }
  return obj;
}

TEST(BenchDiffusionNetTest, JsonHasEveryField) {
  const fs::path path = fs::temp_directory_path() / ("meshae_bench_dn_" + std::to_string(::getpid()) + ".obj");
  std::ofstream(path) << UvSphereObj(12, 16);
  const meshae::testing::LabRunResult r = meshae::testing::RunLabBinary(
      "bench diffusionnet " + path.string() + " --width 16 --blocks 2 --out 5 --reps 2 --k-eig 16 --json",
      "2>/dev/null");
  fs::remove(path);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["vertices"].get<int>(), 11 * 16 + 2);
  EXPECT_GT(j["parameters"].get<int>(), 0);
  EXPECT_EQ(j["threads"].get<int>(), 1);
  EXPECT_EQ(j["matmul_precision"].get<std::string>(), "float32");
  for (const char* stage : {"operators", "forward", "train_step"}) EXPECT_GT(j["seconds"][stage].get<double>(), 0.0) << stage;
}

TEST(BenchDiffusionNetTest, RunsInBFloat16AndRefusesUnknownPrecisions) {
  const fs::path path = fs::temp_directory_path() / ("meshae_bench_dn_bf16_" + std::to_string(::getpid()) + ".obj");
  std::ofstream(path) << UvSphereObj(12, 16);
  const std::string base = "bench diffusionnet " + path.string() + " --width 16 --blocks 2 --out 5 --reps 1 --k-eig 16";
  const meshae::testing::LabRunResult low =
      meshae::testing::RunLabBinary(base + " --matmul-precision bfloat16 --json", "2>/dev/null");
  const meshae::testing::LabRunResult bad = meshae::testing::RunLabBinary(base + " --matmul-precision half", "2>&1");
  fs::remove(path);
  ASSERT_EQ(low.exit_code, 0) << low.output;
  const nlohmann::json j = nlohmann::json::parse(low.output);
  EXPECT_EQ(j["matmul_precision"].get<std::string>(), "bfloat16");
  EXPECT_GT(j["seconds"]["train_step"].get<double>(), 0.0);
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("--matmul-precision"), std::string::npos) << bad.output;
}

TEST(BenchDiffusionNetTest, MissingMeshFails) {
  const meshae::testing::LabRunResult r =
      meshae::testing::RunLabBinary("bench diffusionnet /nonexistent/mesh.off --json", "2>/dev/null");
  EXPECT_NE(r.exit_code, 0);
}

}  // namespace
