// meshae-lab train, eval and render as a user runs them, on a small synthetic collection (3 categories x 3 shapes,
// ~550 vertices) with a tiny network: the model directory (store layout), the JSON reports, resuming from the
// checkpoint, global pooling's code shape, the linear kind, the dumped meshes drawn to PNG, and the failures
// (missing dataset, k2 > k1, an unrelated output directory, a missing model) with exit codes and messages.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/tools/lab/lab_runner.h"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

struct RunResult {
  int exit_code = -1;
  std::string output, errors;
};

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

constexpr char kTiny[] = " --k1 12 --k2 10 --features 6 --width 16 --blocks 1 --lr 0.003";

class ModelCommandsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("meshae_model_commands_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const RunResult synth =
        Run("synth " + Data() + " --seed 6 --shapes-per-category 3 --min-vertices 520 --max-vertices 600");
    ASSERT_EQ(synth.exit_code, 0) << synth.errors;
    train_ = new RunResult(Run("train --dataset " + Data() + " --epochs 3" + kTiny + " --out " + Sub("ae") +
                               " --checkpoint-every 1 --json"));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete train_;
    delete dir_;
  }
  static RunResult Run(const std::string& args) {
    const fs::path err = *dir_ / "stderr.txt";
    const meshae::testing::LabRunResult run = meshae::testing::RunLabBinary(args, "2>" + err.string());
    return RunResult{run.exit_code, run.output, ReadAll(err)};
  }
  static Json Parse(const RunResult& run) {
    Json j = Json::parse(run.output, nullptr, /*allow_exceptions=*/false);
    EXPECT_FALSE(j.is_discarded()) << run.output << run.errors;
    return j;
  }
  static std::string Data() { return (*dir_ / "synthetic").string(); }
  static std::string Sub(const std::string& name) { return (*dir_ / name).string(); }

  static fs::path* dir_;
  static RunResult* train_;
};
fs::path* ModelCommandsTest::dir_ = nullptr;
RunResult* ModelCommandsTest::train_ = nullptr;

TEST_F(ModelCommandsTest, TrainWritesAStoreLayoutModel) {
  ASSERT_EQ(train_->exit_code, 0) << train_->errors;
  const Json j = Parse(*train_);
  EXPECT_EQ(j["kind"], "autoencoder");
  EXPECT_EQ(j["config"]["pooling"], "spectral");
  EXPECT_EQ(j["config"]["latent_rows"], 10);
  EXPECT_EQ(j["config"]["latent_cols"], 6);
  ASSERT_EQ(j["training"]["epoch_losses"].size(), 3u);
  EXPECT_LT(j["training"]["epoch_losses"][2].get<double>(), j["training"]["epoch_losses"][0].get<double>());
  EXPECT_EQ(j["training"]["options"]["matmul_precision"], "float32");
  for (const char* file : {"manifest.json", "weights.bin", "basis/manifest.json"}) {
    EXPECT_TRUE(fs::exists(fs::path(Sub("ae")) / file)) << file;
  }
  EXPECT_TRUE(fs::exists(Sub("ae.checkpoints/checkpoint.pt")));
  EXPECT_FALSE(fs::is_empty(Sub("ae.operators")));  // the operators' disk tier
  const Json manifest = Json::parse(ReadAll(fs::path(Sub("ae")) / "manifest.json"));
  EXPECT_EQ(manifest["name"], "ae");
  EXPECT_EQ(manifest["version"], 1);
  EXPECT_NE(train_->errors.find("BLAS: "), std::string::npos) << train_->errors;
}

TEST_F(ModelCommandsTest, EvalReportsTheModelAndTheLinearCodec) {
  ASSERT_EQ(train_->exit_code, 0) << train_->errors;
  const RunResult run = Run("eval --model " + Sub("ae") + " --dataset " + Data() + " --dump " + Sub("dump") + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.errors;
  const Json j = Parse(run);
  EXPECT_EQ(j["kind"], "autoencoder");
  EXPECT_EQ(j["split"], "default");
  const int shapes = j["shapes"];
  EXPECT_EQ(shapes, 3);  // one test shape per category
  ASSERT_EQ(j["per_shape"].size(), 3u);
  double sum = 0;
  for (const Json& s : j["per_shape"]) {
    EXPECT_GT(s["mse_sum"].get<double>(), 0);
    EXPECT_GT(s["linear_mse_sum"].get<double>(), 0);
    sum += s["mse_sum"].get<double>();
  }
  EXPECT_NEAR(j["mse_sum_per_shape"].get<double>(), sum / 3, 1e-9 * sum);
  EXPECT_GT(j["linear"]["mse_sum_per_shape"].get<double>(), 0);
  EXPECT_EQ(j["by_category"].size(), 3u);
  EXPECT_EQ(j["scored"], "test");

  // The training shapes in the same metric: the other six shapes, fitted better than the unseen ones.
  const RunResult train_run = Run("eval --model " + Sub("ae") + " --dataset " + Data() + " --shapes train --json");
  ASSERT_EQ(train_run.exit_code, 0) << train_run.errors;
  const Json t = Parse(train_run);
  EXPECT_EQ(t["scored"], "train");
  EXPECT_EQ(t["shapes"], 6);
  std::set<std::string> test_names, train_names;
  for (const Json& s : j["per_shape"]) test_names.insert(s["name"].get<std::string>());
  for (const Json& s : t["per_shape"]) train_names.insert(s["name"].get<std::string>());
  EXPECT_EQ(train_names.size(), 6u);
  for (const std::string& name : train_names) EXPECT_EQ(test_names.count(name), 0u) << name;
  EXPECT_GT(t["mse_sum_per_shape"].get<double>(), 0);
  EXPECT_NE(Run("eval --model " + Sub("ae") + " --dataset " + Data() + " --shapes all").exit_code, 0);

  // The dump feeds the renderer: input, reconstruction and truth of each test shape.
  const std::string name = j["per_shape"][0]["name"];
  const fs::path base = fs::path(Sub("dump")) / name;
  for (const char* kind : {".input.obj", ".reconstruction.obj", ".truth.obj"}) {
    ASSERT_TRUE(fs::exists(base.string() + kind)) << kind;
  }
  const RunResult render = Run("render --input " + base.string() + ".input.obj --reconstruction " + base.string() +
                               ".reconstruction.obj --truth " + base.string() + ".truth.obj --out " +
                               Sub("figure.png") + " --width 160 --height 200");
  ASSERT_EQ(render.exit_code, 0) << render.errors;
  EXPECT_EQ(ReadAll(Sub("figure.png")).substr(1, 3), "PNG");
}

TEST_F(ModelCommandsTest, ResumeContinuesFromTheCheckpoint) {
  // ... also in the other matmul precision: the checkpoint is float32 either way.
  ASSERT_EQ(train_->exit_code, 0) << train_->errors;
  fs::copy(Sub("ae.checkpoints"), Sub("resume.checkpoints"), fs::copy_options::recursive);
  const RunResult run = Run("train --dataset " + Data() + " --epochs 5" + kTiny + " --out " + Sub("resume") +
                            " --operator-cache " + Sub("ae.operators") + " --resume --matmul-precision bfloat16 --json");
  ASSERT_EQ(run.exit_code, 0) << run.errors;
  const Json j = Parse(run);
  EXPECT_EQ(j["training"]["resumed_from_epoch"], 3);
  EXPECT_EQ(j["training"]["epochs_run"], 2);
  EXPECT_EQ(j["training"]["options"]["matmul_precision"], "bfloat16");
  const Json& losses = j["training"]["epoch_losses"];  // epochs 4 and 5
  const Json first = Parse(*train_);
  const Json& before = first["training"]["epoch_losses"];  // epochs 1-3, float32
  ASSERT_EQ(losses.size(), 2u);
  // bfloat16 products continue the float32 run's descent instead of jumping back up.
  EXPECT_LT(losses[1].get<double>(), 1.5 * before[2].get<double>());
  EXPECT_LT(losses[1].get<double>(), before[0].get<double>());

  const RunResult eval = Run("eval --model " + Sub("resume") + " --dataset " + Data() +
                             " --matmul-precision bfloat16 --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.errors;
  const Json e = Parse(eval);
  EXPECT_EQ(e["matmul_precision"], "bfloat16");
  EXPECT_GT(e["mse_sum_per_shape"].get<double>(), 0);

  // Unforced, eval scores a model as the server serves it: in the precision it was trained in (here the resumed
  // run's bfloat16, or float32 on a CPU that only emulates bfloat16), a float32 model in float32.
  const RunResult as_served = Run("eval --model " + Sub("resume") + " --dataset " + Data() + " --json");
  ASSERT_EQ(as_served.exit_code, 0) << as_served.errors;
  const Json d = Parse(as_served);
  const std::string precision = d["matmul_precision"];
  if (precision == "bfloat16") {
    EXPECT_EQ(d["mse_sum_per_shape"], e["mse_sum_per_shape"]);
  } else {
    EXPECT_EQ(precision, "float32");
  }
  const RunResult float32_model = Run("eval --model " + Sub("ae") + " --dataset " + Data() + " --json");
  ASSERT_EQ(float32_model.exit_code, 0) << float32_model.errors;
  EXPECT_EQ(Parse(float32_model)["matmul_precision"], "float32");
  const RunResult refused = Run("eval --model " + Sub("resume") + " --dataset " + Data() + " --matmul-precision half");
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.errors.find("--matmul-precision"), std::string::npos) << refused.errors;
}

TEST_F(ModelCommandsTest, GlobalPoolingAndLinearKinds) {
  const RunResult global = Run("train --dataset " + Data() + " --model global-pooling --epochs 1 --k1 12 --k2 10 "
                               "--width 16 --blocks 1 --out " + Sub("global") + " --json");
  ASSERT_EQ(global.exit_code, 0) << global.errors;
  const Json g = Parse(global);
  EXPECT_EQ(g["config"]["pooling"], "global");
  EXPECT_EQ(g["config"]["latent_rows"], 1);
  EXPECT_EQ(g["config"]["latent_cols"], 10 * 22);  // k2 x the dataset's default F: the spectral model's size

  const RunResult linear = Run("train --dataset " + Data() + " --model linear --k1 12 --k2 10 --out " + Sub("linear") + " --json");
  ASSERT_EQ(linear.exit_code, 0) << linear.errors;
  EXPECT_EQ(Parse(linear)["kind"], "linear");
  EXPECT_FALSE(fs::exists(fs::path(Sub("linear")) / "weights.bin"));
  const RunResult eval = Run("eval --model " + Sub("linear") + " --dataset " + Data() + " --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.errors;
  const Json e = Parse(eval);
  // The linear model scored against the linear codec on its own basis: the same numbers.
  EXPECT_NEAR(e["mse_sum_per_shape"].get<double>(), e["linear"]["mse_sum_per_shape"].get<double>(), 1e-9);
}

// The matcher through the lab: trained without labels, scored by match-eval, lending its maps to fmn and train,
// and timed by bench matcher; misuse of its flags fails naming the flag.
TEST_F(ModelCommandsTest, MatcherTrainsScoresAndLendsItsMaps) {
  const std::string tiny_matcher =
      " --model matcher --epochs 2 --width 16 --blocks 1 --matcher-k 10 --matcher-features 16 --shapes-per-step 3";
  const RunResult trained = Run("train --dataset " + Data() + tiny_matcher + " --out " + Sub("matcher") + " --json");
  ASSERT_EQ(trained.exit_code, 0) << trained.errors;
  const Json t = Parse(trained);
  EXPECT_EQ(t["kind"], "matcher");
  EXPECT_EQ(t["training"]["labels_read"], false);
  EXPECT_EQ(t["training"]["epochs_run"], 2);
  EXPECT_TRUE(fs::exists(fs::path(Sub("matcher")) / "matcher.bin"));
  EXPECT_FALSE(fs::exists(fs::path(Sub("matcher")) / "basis"));

  // Synthetic test pairs are not part of the lab's synth output; score two shapes of one category.
  std::ofstream(Sub("pairs.txt")) << "worm_000 worm_001\nworm_001 worm_002\n";
  const RunResult eval = Run("match-eval --dataset " + Data() + " --pairs " + Sub("pairs.txt") + " --matcher " +
                             Sub("matcher") + " --learned-zoomout-end 60 --learned-zoomout-samples 200 --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.errors;
  const Json e = Parse(eval);
  EXPECT_EQ(e["pairs"], 2);
  EXPECT_GE(e["raw_mean_geodesic_error_x100"].get<double>(), 0);
  EXPECT_GE(e["share_above_10"].get<double>(), 0);
  EXPECT_EQ(e["matcher"], Sub("matcher"));

  const RunResult linear = Run("train --dataset " + Data() + " --model linear --k1 12 --k2 10 --maps learned --matcher " +
                               Sub("matcher") + " --out " + Sub("linear-learned") + " --json");
  ASSERT_EQ(linear.exit_code, 0) << linear.errors;
  const Json l = Parse(linear);
  EXPECT_EQ(l["config"]["maps"], "learned");
  EXPECT_TRUE(l["config"]["matcher"].is_object());
  EXPECT_GT(l["training"]["learned_edges"].get<int>(), 0);
  EXPECT_TRUE(fs::exists(fs::path(Sub("linear-learned")) / "matcher.bin"));

  const RunResult bench = Run("bench matcher " + Data() + "/shapes/worm_000.off --matcher " + Sub("matcher") +
                              " --reps 1 --shapes-per-step 2 --json");
  ASSERT_EQ(bench.exit_code, 0) << bench.errors;
  const Json b = Parse(bench);
  EXPECT_GT(b["seconds"]["train_step"].get<double>(), 0);
  EXPECT_GT(b["seconds"]["match"].get<double>(), 0);

  // train --maps learned without --matcher trains the matcher first (the unsupervised pipeline), with --matcher-*.
  const RunResult unsupervised =
      Run("train --dataset " + Data() + " --model linear --k1 12 --k2 10 --maps learned --matcher-epochs 1 "
          "--matcher-width 16 --matcher-blocks 1 --matcher-k 10 --matcher-features 16 --shapes-per-step 3 --out " +
          Sub("linear-unsupervised") + " --json");
  ASSERT_EQ(unsupervised.exit_code, 0) << unsupervised.errors;
  const Json u = Parse(unsupervised);
  EXPECT_EQ(u["config"]["matcher"]["width"], 16);
  EXPECT_EQ(u["training"]["matcher"]["epochs_run"], 1);
  EXPECT_TRUE(u["training"]["matcher"]["trained_with_this_model"].get<bool>());
  EXPECT_NE(unsupervised.errors.find("matcher-training"), std::string::npos) << unsupervised.errors;
  // Commands that only build a basis need a matcher to use.
  RunResult r = Run("fmn --dataset " + Data() + " --maps learned --k1 12 --k2 10 --out " + Sub("x"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("--matcher"), std::string::npos) << r.errors;
  r = Run("train --dataset " + Data() + tiny_matcher + " --k1 12 --out " + Sub("x"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("no latent basis"), std::string::npos) << r.errors;
  r = Run("match-eval --dataset " + Data() + " --pairs " + Sub("pairs.txt") + " --matcher " + Sub("linear-learned"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("not a matcher"), std::string::npos) << r.errors;
}

TEST_F(ModelCommandsTest, FailuresExitOneWithAMessage) {
  RunResult r = Run("train --dataset " + Sub("missing") + " --epochs 1 --out " + Sub("x"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("meshae-lab: "), std::string::npos) << r.errors;

  r = Run("train --dataset " + Data() + " --k1 8 --k2 10 --epochs 1 --out " + Sub("x"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("k2"), std::string::npos) << r.errors;

  fs::create_directories(Sub("unrelated"));
  std::ofstream(Sub("unrelated/keep.txt")) << "user data";
  r = Run("train --dataset " + Data() + " --model linear --k1 12 --k2 10 --out " + Sub("unrelated"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("not a model directory"), std::string::npos) << r.errors;
  EXPECT_TRUE(fs::exists(Sub("unrelated/keep.txt")));

  r = Run("eval --model " + Sub("no-model") + " --dataset " + Data());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("manifest.json"), std::string::npos) << r.errors;
}

}  // namespace
