// meshae::client::Client against an in-process fake meshae.v1 server: conversions both ways, the bearer token,
// vertex order kept by uploads, server streams (Interpolate, WatchOperation), status codes passed through, the
// hand-decoded grpc.health.v1 check, and a local dataset upload for Train.
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "client/meshae_client.h"
#include "tests/client/strip_mesh.h"
#include "core/mesh/draco_codec.h"
#include "meshae/v1/meshae.grpc.pb.h"

namespace meshae::client {
namespace {

namespace pb = ::meshae::v1;


class FakeMeshae final : public pb::Meshae::Service {
 public:
  grpc::Status Auth(grpc::ServerContext* ctx) {
    auto it = ctx->client_metadata().find("authorization");
    if (it == ctx->client_metadata().end() || std::string(it->second.data(), it->second.size()) != "Bearer secret") {
      return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "missing or wrong bearer token");
    }
    return grpc::Status::OK;
  }

  grpc::Status Encode(grpc::ServerContext* ctx, const pb::EncodeRequest* request, pb::EncodeResponse* response) override {
    if (grpc::Status s = Auth(ctx); !s.ok()) return s;
    if (request->model().name() != "toy") return grpc::Status(grpc::StatusCode::NOT_FOUND, "no model named x");
    absl::StatusOr<TriMesh> mesh = DecodeDraco(request->mesh().draco());
    if (!mesh.ok()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "bad draco");
    // The code is the first and last vertex: the test checks the upload kept the vertex order.
    pb::LatentCode* code = response->mutable_code();
    code->set_model("toy");
    code->set_model_version(2);
    code->set_rows(2);
    code->set_cols(3);
    for (int r : {0, static_cast<int>(mesh->V.rows()) - 1}) {
      for (int k = 0; k < 3; ++k) code->add_values(static_cast<float>(mesh->V(r, k)));
    }
    response->set_template_category(request->template_category().empty() ? "worm" : request->template_category());
    response->mutable_normalization()->set_center_x(1);
    response->mutable_normalization()->set_center_y(2);
    response->mutable_normalization()->set_center_z(3);
    response->mutable_normalization()->set_scale(0.5);
    response->mutable_match_quality()->set_score(0.25);
    response->mutable_timings()->set_total(0.125);
    response->set_vertices(mesh->V.rows());
    return grpc::Status::OK;
  }

  grpc::Status Decode(grpc::ServerContext* ctx, const pb::DecodeRequest* request, pb::DecodeResponse* response) override {
    if (grpc::Status s = Auth(ctx); !s.ok()) return s;
    if (request->code().model() != "toy") {
      return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "a code of another model");
    }
    last_denormalize_scale = request->denormalize().scale();
    response->mutable_mesh()->set_draco(*EncodeDraco(Strip(10)));
    response->set_template_category(request->template_category());
    return grpc::Status::OK;
  }

  grpc::Status Interpolate(grpc::ServerContext* ctx, const pb::InterpolateRequest* request,
                           grpc::ServerWriter<pb::DecodedItem>* writer) override {
    if (grpc::Status s = Auth(ctx); !s.ok()) return s;
    if (request->steps() < 2) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "steps must be >= 2");
    for (int i = 0; i < request->steps(); ++i) {
      pb::DecodedItem item;
      item.set_index(i);
      item.set_t(static_cast<double>(i) / (request->steps() - 1));
      item.mutable_code()->set_model("toy");
      item.mutable_code()->set_rows(1);
      item.mutable_code()->set_cols(1);
      item.mutable_code()->add_values(static_cast<float>(i));
      item.mutable_mesh()->set_draco(*EncodeDraco(Strip(6 + i)));
      item.set_template_category("worm");
      writer->Write(item);
    }
    return grpc::Status::OK;
  }

  grpc::Status Match(grpc::ServerContext* ctx, const pb::MatchRequest* request, pb::MatchResponse* response) override {
    if (grpc::Status s = Auth(ctx); !s.ok()) return s;
    absl::StatusOr<TriMesh> target = DecodeDraco(request->target().draco());
    if (!target.ok()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "bad target");
    for (int v = 0; v < target->V.rows(); ++v) response->add_target_to_source(static_cast<int>(target->V.rows()) - 1 - v);
    response->set_method(request->has_model() ? "learned" : "axiomatic");
    return grpc::Status::OK;
  }

  grpc::Status Train(grpc::ServerContext* ctx, const pb::TrainRequest* request, pb::Operation* response) override {
    if (grpc::Status s = Auth(ctx); !s.ok()) return s;
    last_train = *request;
    response->set_id("op-1");
    response->set_state(pb::Operation::PENDING);
    return grpc::Status::OK;
  }

  grpc::Status WatchOperation(grpc::ServerContext* ctx, const pb::GetOperationRequest* request,
                              grpc::ServerWriter<pb::Operation>* writer) override {
    if (grpc::Status s = Auth(ctx); !s.ok()) return s;
    if (request->id() != "op-1") return grpc::Status(grpc::StatusCode::NOT_FOUND, "no operation");
    for (int step = 1; step <= 3; ++step) {
      pb::Operation op;
      op.set_id("op-1");
      op.set_state(step == 3 ? pb::Operation::SUCCEEDED : pb::Operation::RUNNING);
      op.set_done(step == 3);
      op.set_stage("basis");
      op.set_step(step);
      op.set_total_steps(3);
      if (step == 2) {
        op.set_stage("training");
        op.set_epoch(2);
        op.set_epochs(5);
        op.set_loss(0.125);
      }
      if (step == 3) {
        op.mutable_result()->set_name("toy");
        op.mutable_result()->set_version(7);
      }
      writer->Write(op);
    }
    return grpc::Status::OK;
  }

  grpc::Status ListModels(grpc::ServerContext* ctx, const pb::ListModelsRequest*,
                          pb::ListModelsResponse* response) override {
    if (grpc::Status s = Auth(ctx); !s.ok()) return s;
    pb::ModelInfo* m = response->add_models();
    m->set_name("toy");
    m->set_version(2);
    m->add_versions(1);
    m->add_versions(2);
    m->set_latent_rows(2);
    m->set_latent_cols(3);
    pb::TemplateInfo* t = m->add_templates();
    t->set_category("worm");
    t->set_vertices(10);
    return grpc::Status::OK;
  }

  double last_denormalize_scale = 0;
  pb::TrainRequest last_train;
};

class FakeServerTest : public testing::Test {
 protected:
  void SetUp() override {
    grpc::EnableDefaultHealthCheckService(true);
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    ClientOptions options;
    options.target = "127.0.0.1:" + std::to_string(port_);
    options.token = "secret";
    options.upload_position_bits = 20;
    absl::StatusOr<std::unique_ptr<Client>> client = Client::Create(options);
    ASSERT_TRUE(client.ok()) << client.status();
    client_ = *std::move(client);
  }
  void TearDown() override { server_->Shutdown(); }

  FakeMeshae service_;
  int port_ = 0;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<Client> client_;
};

TEST_F(FakeServerTest, HealthIsServing) {
  absl::StatusOr<bool> serving = client_->Health();
  ASSERT_TRUE(serving.ok()) << serving.status();
  EXPECT_TRUE(*serving);
  server_->GetHealthCheckService()->SetServingStatus(false);
  serving = client_->Health();
  ASSERT_TRUE(serving.ok()) << serving.status();
  EXPECT_FALSE(*serving);
}

TEST_F(FakeServerTest, EncodeKeepsVertexOrderAndConvertsTheReply) {
  const TriMesh mesh = Strip(40);
  absl::StatusOr<EncodeResult> result = client_->Encode(mesh, "toy");
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->code.model, "toy");
  EXPECT_EQ(result->code.model_version, 2);
  ASSERT_EQ(result->code.values.size(), 6u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(result->code.values[k], mesh.V(0, k), 1e-4);
    EXPECT_NEAR(result->code.values[3 + k], mesh.V(39, k), 1e-4);
  }
  EXPECT_EQ(result->template_category, "worm");
  EXPECT_EQ(result->normalization.center[2], 3);
  EXPECT_EQ(result->normalization.scale, 0.5);
  EXPECT_EQ(result->quality.score, 0.25);
  EXPECT_EQ(result->timings.total, 0.125);
  EXPECT_EQ(result->vertices, 40);
}

TEST_F(FakeServerTest, ServerErrorsKeepTheirCodeAndMessage) {
  absl::StatusOr<EncodeResult> result = client_->Encode(Strip(5), "other");
  EXPECT_EQ(result.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(result.status().message(), "no model named x");
  LatentCodeData code{"other", 1, 1, 1, {1.0f}};
  EXPECT_EQ(client_->Decode(code).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(client_->GetModel("toy").status().code(), absl::StatusCode::kUnimplemented);
}

TEST_F(FakeServerTest, WrongTokenIsUnauthenticated) {
  ClientOptions options = client_->options();
  options.token = "wrong";
  absl::StatusOr<std::unique_ptr<Client>> client = Client::Create(options);
  ASSERT_TRUE(client.ok());
  EXPECT_EQ((*client)->ListModels().status().code(), absl::StatusCode::kUnauthenticated);
}

TEST_F(FakeServerTest, DecodeSendsTheNormalization) {
  LatentCodeData code{"toy", 2, 1, 3, {1, 2, 3}};
  Normalization n;
  n.scale = 0.75;
  absl::StatusOr<DecodeResult> result = client_->Decode(code, "star", n);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->mesh.num_vertices(), 10);
  EXPECT_EQ(result->template_category, "star");
  EXPECT_EQ(service_.last_denormalize_scale, 0.75);
  LatentCodeData bad{"toy", 2, 2, 3, {1, 2, 3}};
  EXPECT_EQ(client_->Decode(bad).status().code(), absl::StatusCode::kInvalidArgument);  // client-side
}

TEST_F(FakeServerTest, InterpolateStreamsItemsInOrder) {
  int seen = 0;
  absl::StatusOr<std::vector<DecodedItemData>> items = client_->Interpolate(
      LatentInputData::FromMesh(Strip(8)), LatentInputData::FromCode({"toy", 2, 1, 1, {0.5f}}), "toy", 4, 0, "",
      false, [&](const DecodedItemData& item) { EXPECT_EQ(item.index, seen++); });
  ASSERT_TRUE(items.ok()) << items.status();
  ASSERT_EQ(items->size(), 4u);
  EXPECT_EQ(seen, 4);
  EXPECT_EQ((*items)[3].t, 1.0);
  EXPECT_EQ((*items)[2].mesh.num_vertices(), 8);
  EXPECT_EQ(client_->Interpolate(LatentInputData::FromMesh(Strip(8)), LatentInputData::FromMesh(Strip(8)), "toy", 1)
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(FakeServerTest, MatchReturnsTheMap) {
  absl::StatusOr<MatchResultData> match = client_->Match(Strip(12), Strip(9));
  ASSERT_TRUE(match.ok()) << match.status();
  EXPECT_THAT(match->target_to_source, testing::ElementsAre(8, 7, 6, 5, 4, 3, 2, 1, 0));
  EXPECT_EQ(match->method, "axiomatic");
}

TEST_F(FakeServerTest, WatchOperationFollowsToTheEnd) {
  std::vector<int64_t> steps;
  absl::StatusOr<OperationData> last =
      client_->WatchOperation("op-1", [&](const OperationData& op) { steps.push_back(op.step); });
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_THAT(steps, testing::ElementsAre(1, 2, 3));
  EXPECT_TRUE(last->done);
  EXPECT_EQ(last->state, "SUCCEEDED");
  EXPECT_EQ(last->result_model, "toy");
  EXPECT_EQ(last->result_version, 7);
  EXPECT_EQ(client_->WatchOperation("nope", nullptr).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(FakeServerTest, WatchOperationCarriesEpochAndLoss) {
  std::vector<OperationData> seen;
  ASSERT_TRUE(client_->WatchOperation("op-1", [&](const OperationData& op) { seen.push_back(op); }).ok());
  ASSERT_EQ(seen.size(), 3u);
  EXPECT_EQ(seen[0].epochs, 0);
  EXPECT_EQ(seen[1].stage, "training");
  EXPECT_EQ(seen[1].epoch, 2);
  EXPECT_EQ(seen[1].epochs, 5);
  EXPECT_EQ(seen[1].loss, 0.125);
}

TEST_F(FakeServerTest, TrainSendsAutoencoderOptionsOnlyWhenSet) {
  TrainRequestData request;
  request.name = "toy";
  request.server_dataset = "synth";
  request.kind = "autoencoder";
  ASSERT_TRUE(client_->Train(request).ok());
  EXPECT_EQ(service_.last_train.kind(), "autoencoder");
  EXPECT_FALSE(service_.last_train.has_autoencoder());

  request.autoencoder.pooling = "global";
  request.autoencoder.epochs = 7;
  request.autoencoder.width = 16;
  request.autoencoder.latent_features = 4;
  request.autoencoder.blocks = 1;
  request.autoencoder.learning_rate = 0.01;
  request.autoencoder.seed = 3;
  request.autoencoder.k_eig = 32;
  request.autoencoder.dropout = true;
  request.autoencoder.dropout_probability = 0.2;
  request.autoencoder.augment_rotation_axis = "y";
  request.autoencoder.augment_scale = 0.1;
  request.autoencoder.weight_average_decay = 0.99;
  request.autoencoder.xyz_in_code = true;
  ASSERT_TRUE(client_->Train(request).ok());
  const pb::AutoencoderOptions& sent = service_.last_train.autoencoder();
  ASSERT_TRUE(service_.last_train.has_autoencoder());
  EXPECT_EQ(sent.pooling(), "global");
  EXPECT_EQ(sent.epochs(), 7);
  EXPECT_EQ(sent.width(), 16);
  EXPECT_EQ(sent.latent_features(), 4);
  EXPECT_EQ(sent.blocks(), 1);
  EXPECT_EQ(sent.learning_rate(), 0.01);
  EXPECT_EQ(sent.seed(), 3u);
  EXPECT_EQ(sent.k_eig(), 32);
  EXPECT_TRUE(sent.dropout());
  EXPECT_EQ(sent.dropout_probability(), 0.2);
  EXPECT_EQ(sent.augment_rotation_axis(), "y");
  EXPECT_EQ(sent.augment_scale(), 0.1);
  EXPECT_EQ(sent.weight_average_decay(), 0.99);
  EXPECT_TRUE(sent.xyz_in_code());
  EXPECT_FALSE(sent.has_distance_loss_weight());

  request.autoencoder.distance_loss_weight = 0.0;  // explicitly 0
  ASSERT_TRUE(client_->Train(request).ok());
  EXPECT_TRUE(service_.last_train.autoencoder().has_distance_loss_weight());
  EXPECT_EQ(service_.last_train.autoencoder().distance_loss_weight(), 0.0);
}

TEST_F(FakeServerTest, ListModelsConverts) {
  absl::StatusOr<std::vector<ModelInfoData>> models = client_->ListModels();
  ASSERT_TRUE(models.ok()) << models.status();
  ASSERT_EQ(models->size(), 1u);
  EXPECT_THAT((*models)[0].versions, testing::ElementsAre(1, 2));
  ASSERT_EQ((*models)[0].templates.size(), 1u);
  EXPECT_EQ((*models)[0].templates[0].category, "worm");
}

TEST_F(FakeServerTest, TrainUploadsALocalDataset) {
  // A flat dataset: mesh files directly in the directory, category = the stem up to the first digit or '-'.
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("meshae_client_upload_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const char* name : {"cat-01", "cat-02", "dog-01"}) {
    std::ofstream off(dir / (std::string(name) + ".off"));
    const TriMesh m = Strip(7);
    off << "OFF\n" << m.V.rows() << " " << m.F.rows() << " 0\n";
    for (int i = 0; i < m.V.rows(); ++i) off << m.V(i, 0) << " " << m.V(i, 1) << " " << m.V(i, 2) << "\n";
    for (int i = 0; i < m.F.rows(); ++i) off << "3 " << m.F(i, 0) << " " << m.F(i, 1) << " " << m.F(i, 2) << "\n";
  }
  TrainRequestData request;
  request.name = "toy";
  request.local_dataset_dir = dir.string();
  request.k1 = 10;
  absl::StatusOr<OperationData> op = client_->Train(request);
  ASSERT_TRUE(op.ok()) << op.status();
  EXPECT_EQ(op->id, "op-1");
  EXPECT_EQ(op->state, "PENDING");
  const pb::TrainRequest& sent = service_.last_train;
  ASSERT_TRUE(sent.has_uploaded());
  EXPECT_EQ(sent.k1(), 10);
  ASSERT_EQ(sent.uploaded().shapes_size(), 3);
  EXPECT_EQ(sent.uploaded().ground_truth(), "none");
  int templates = 0;
  for (const pb::UploadedShape& s : sent.uploaded().shapes()) templates += s.is_template();
  EXPECT_EQ(templates, 2);  // one per category
  EXPECT_EQ(sent.uploaded().shapes(0).category(), "cat");

  request.local_dataset_dir.clear();
  EXPECT_EQ(client_->Train(request).status().code(), absl::StatusCode::kInvalidArgument);  // no data
  fs::remove_all(dir);
}

}  // namespace
}  // namespace meshae::client
