// The two front ends of training make the same model: the server's Train RPC (in process, through the handler and
// TrainingJobs) and `meshae-lab train` (the binary, as a user runs it), both with the dataset's defaults left
// open, resolve to the same configuration (ResolveTraining) and train the same weights (the same losses).
#include <chrono>
#include <cmath>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/data/synthetic_collection.h"
#include "core/nn/torch_runtime.h"
#include "core/service/latent_service.h"
#include "core/service/training_jobs.h"
#include "core/spectral/operator_cache.h"
#include "core/store/model_store.h"
#include "meshae/v1/meshae.grpc.pb.h"
#include "server/meshae_service.h"
#include "server/worker_pool.h"
#include "tests/testing/scratch_dir.h"
#include "tests/testing/small_collection.h"
#include "tests/tools/lab/lab_runner.h"

namespace meshae::server {
namespace {

namespace pb = meshae::v1;
using Json = nlohmann::json;

class TrainParityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    nn::ConfigureTorchThreads(1);  // as meshae-lab's --torch-threads 1: the same reductions, the same losses
    ASSERT_TRUE(testing::WriteSmallCollection(scratch_.Sub("data/synth"), {ShapeCategory::kWorm}).ok());
    store_ = ModelStore::Open(scratch_.Sub("store")).value();
    latent_ = std::make_unique<LatentService>(store_.get(), &cache_);
    jobs_ = std::make_unique<TrainingJobs>(store_.get(), &cache_);
    MeshaeServiceOptions service_options;
    service_options.data_root = scratch_.Sub("data");
    service_options.upload_root = scratch_.Sub("store/.uploads");
    service_ = std::make_unique<MeshaeServiceImpl>(latent_.get(), jobs_.get(), store_.get(), &pool_, service_options);
    grpc::ServerBuilder builder;
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    stub_ = pb::Meshae::NewStub(server_->InProcessChannel(grpc::ChannelArguments()));
  }
  void TearDown() override {
    jobs_->Shutdown();
    server_->Shutdown();
    pool_.Shutdown(std::chrono::steady_clock::now());
  }

  // The manifest of the version the Train RPC publishes.
  ModelManifest TrainThroughServer(pb::TrainRequest request) {
    request.set_server_dataset("synth");
    pb::Operation op;
    grpc::ClientContext context;
    const grpc::Status started = stub_->Train(&context, request, &op);
    EXPECT_TRUE(started.ok()) << started.error_message();
    pb::GetOperationRequest get;
    get.set_id(op.id());
    grpc::ClientContext watch;
    auto reader = stub_->WatchOperation(&watch, get);
    while (reader->Read(&op)) {
    }
    EXPECT_EQ(op.state(), pb::Operation::SUCCEEDED) << op.error_message();
    return store_->Get(request.name()).value()->manifest;
  }

  // The manifest `meshae-lab train ARGS` writes.
  ModelManifest TrainThroughLab(const std::string& name, const std::string& args) {
    const std::string out = scratch_.Sub(name);
    const testing::LabRunResult run = testing::RunLabBinary(
        "train --dataset " + scratch_.Sub("data/synth") + " --out " + out + " --torch-threads 1 " + args,
        "2>" + scratch_.Sub(name + ".log"));
    EXPECT_EQ(run.exit_code, 0) << run.output;
    return LoadModelDirectory(out).value()->manifest;
  }

  // Everything but names, times and the creation stamp.
  static void ExpectSameModel(const ModelManifest& server, const ModelManifest& lab) {
    EXPECT_EQ(server.kind, lab.kind);
    EXPECT_EQ(Json::parse(server.config_json), Json::parse(lab.config_json));
    Json a = Json::parse(server.training_json), b = Json::parse(lab.training_json);
    for (const char* timing : {"basis_seconds", "seconds", "training_seconds", "seconds_per_step"}) {
      a.erase(timing);
      b.erase(timing);
    }
    const Json losses_a = a.value("epoch_losses", Json::array()), losses_b = b.value("epoch_losses", Json::array());
    a.erase("epoch_losses");
    b.erase("epoch_losses");
    EXPECT_EQ(a, b);
    ASSERT_EQ(losses_a.size(), losses_b.size());
    for (size_t i = 0; i < losses_a.size(); ++i) {
      EXPECT_NEAR(losses_a[i].get<double>(), losses_b[i].get<double>(), 1e-6 * std::abs(losses_a[i].get<double>()))
          << "epoch " << i + 1;
    }
    const Json metrics_a = Json::parse(server.metrics_json), metrics_b = Json::parse(lab.metrics_json);
    ASSERT_EQ(metrics_a.size(), metrics_b.size());
    for (const auto& [key, value] : metrics_a.items()) {
      EXPECT_NEAR(value.get<double>(), metrics_b.at(key).get<double>(), 1e-6 * std::abs(value.get<double>()) + 1e-12)
          << key;
    }
  }

  testing::ScratchDir scratch_{"train_parity"};
  OperatorCache cache_;
  WorkerPool pool_{1, 4};
  std::unique_ptr<ModelStore> store_;
  std::unique_ptr<LatentService> latent_;
  std::unique_ptr<TrainingJobs> jobs_;
  std::unique_ptr<MeshaeServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<pb::Meshae::Stub> stub_;
};

TEST_F(TrainParityTest, LinearModelsWithTheDatasetDefaultsAreTheSame) {
  pb::TrainRequest request;
  request.set_name("linear");
  const ModelManifest server = TrainThroughServer(request);
  const ModelManifest lab = TrainThroughLab("linear", "--model linear");
  ExpectSameModel(server, lab);
  EXPECT_EQ(Json::parse(server.config_json).at("k1"), 48);  // the FAUST-layout defaults, in both
  EXPECT_EQ(Json::parse(server.config_json).at("k2"), 45);
}

TEST_F(TrainParityTest, AutoencodersAreTheSameWhateverFrontEndTrainedThem) {
  pb::TrainRequest request;
  request.set_name("ae");
  request.set_kind("autoencoder");
  request.set_k1(12);
  request.set_k2(8);
  pb::AutoencoderOptions& o = *request.mutable_autoencoder();
  o.set_width(16);
  o.set_blocks(1);
  o.set_epochs(2);
  o.set_seed(3);
  o.set_learning_rate(0.002);
  const std::string flags = "--k1 12 --k2 8 --width 16 --blocks 1 --epochs 2 --seed 3 --lr 0.002";
  const ModelManifest server = TrainThroughServer(request);
  const ModelManifest lab = TrainThroughLab("ae", "--model autoencoder " + flags);
  ExpectSameModel(server, lab);
  EXPECT_EQ(Json::parse(server.config_json).at("latent_features"), 22);  // the dataset's F

  // Global pooling: the same widened latent size (k2 x F) through either front end.
  request.set_name("global");
  o.set_pooling("global");
  const ModelManifest server_global = TrainThroughServer(request);
  const ModelManifest lab_global = TrainThroughLab("global", "--model global-pooling " + flags);
  ExpectSameModel(server_global, lab_global);
  EXPECT_EQ(Json::parse(server_global.config_json).at("latent_features"), 8 * 22);
  EXPECT_EQ(Json::parse(server_global.config_json).at("latent_rows"), 1);
}

}  // namespace
}  // namespace meshae::server
