// The handlers in process: a real grpc::Server with MeshaeServiceImpl, called through the generated stub over
// its in-process channel. Every refusal goes through the one status mapping (auth included), the pool's
// admission, and a small model trained and served end to end.
#include <algorithm>
#include <chrono>
#include <future>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "core/data/dataset.h"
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
#include "wire/draco_wire.h"

namespace meshae::server {
namespace {

namespace pb = meshae::v1;
constexpr char kToken[] = "handler-test-token";
constexpr int kQueue = 4;  // calls waiting beyond the running one

// One server for the suite: a synthetic dataset under its data root, a store, a pool of one worker.
class HandlersTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    nn::ConfigureTorchThreads(1);
    scratch_ = new testing::ScratchDir("handlers_test");
    testing::WriteSmallCollection(scratch_->Sub("data/synth")).IgnoreError();
    store_ = ModelStore::Open(scratch_->Sub("store")).value().release();
    cache_ = new OperatorCache();
    latent_ = new LatentService(store_, cache_);
    jobs_ = new TrainingJobs(store_, cache_);
    pool_ = new WorkerPool(1, kQueue);
    training_pool_ = new WorkerPool(1, kQueue);
    MeshaeServiceOptions service_options;
    service_options.data_root = scratch_->Sub("data");
    service_options.upload_root = scratch_->Sub("store/.uploads");
    service_options.token = kToken;
    service_ = new MeshaeServiceImpl(latent_, jobs_, store_, pool_, service_options, training_pool_);
    grpc::ServerBuilder builder;
    builder.RegisterService(service_);
    server_ = builder.BuildAndStart().release();
    stub_ = pb::Meshae::NewStub(server_->InProcessChannel(grpc::ChannelArguments())).release();
  }
  static void TearDownTestSuite() {
    delete stub_;
    jobs_->Shutdown();
    server_->Shutdown();
    pool_->Shutdown(std::chrono::steady_clock::now());
    training_pool_->Shutdown(std::chrono::steady_clock::now());
    delete server_;
    delete service_;
    delete pool_;
    delete training_pool_;
    delete jobs_;
    delete latent_;
    delete cache_;
    delete store_;
    delete scratch_;
  }

  // A context with the token (or without, or with a wrong one) and a deadline.
  static std::unique_ptr<grpc::ClientContext> Context(const std::string& token = kToken, int seconds = 120) {
    auto context = std::make_unique<grpc::ClientContext>();
    if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
    context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(seconds));
    return context;
  }

  // A linear model `name` on the server dataset, k1 12, k2 10.
  static pb::TrainRequest LinearTrainRequest(const std::string& name) {
    pb::TrainRequest request;
    request.set_name(name);
    request.set_server_dataset("synth");
    request.set_k1(12);
    request.set_k2(10);
    return request;
  }

  // Trains LinearTrainRequest(name) and waits until it is published.
  static pb::Operation TrainAndWait(const std::string& name) { return TrainAndWait(LinearTrainRequest(name)); }
  // `stages`: when given, every stage the watch reported, in order, each once.
  static pb::Operation TrainAndWait(const pb::TrainRequest& request, std::vector<std::string>* stages = nullptr) {
    pb::Operation op;
    const grpc::Status started = stub_->Train(Context().get(), request, &op);
    EXPECT_TRUE(started.ok()) << started.error_message();
    pb::GetOperationRequest get;
    get.set_id(op.id());
    auto context = Context();
    auto reader = stub_->WatchOperation(context.get(), get);
    while (reader->Read(&op)) {
      if (stages != nullptr && (stages->empty() || stages->back() != op.stage())) stages->push_back(op.stage());
    }
    EXPECT_TRUE(reader->Finish().ok());
    return op;
  }

  // A matcher small enough to train in seconds.
  static void SetTinyMatcher(pb::MatcherOptions* m) {
    m->set_k(10);
    m->set_width(16);
    m->set_blocks(1);
    m->set_features(16);
    m->set_epochs(2);
  }

  static pb::Mesh TestMesh() {
    const Dataset dataset = LoadDataset(scratch_->Sub("data/synth")).value();
    pb::Mesh mesh;
    const TriMesh shape = LoadShapeMesh(dataset, dataset.splits.front().test.front()).value();
    mesh.set_draco(wire::EncodeWireMesh(shape, 14).value());
    return mesh;
  }

  static testing::ScratchDir* scratch_;
  static ModelStore* store_;
  static OperatorCache* cache_;
  static LatentService* latent_;
  static TrainingJobs* jobs_;
  static WorkerPool* pool_;
  static WorkerPool* training_pool_;
  static MeshaeServiceImpl* service_;
  static grpc::Server* server_;
  static pb::Meshae::Stub* stub_;
};
testing::ScratchDir* HandlersTest::scratch_ = nullptr;
ModelStore* HandlersTest::store_ = nullptr;
OperatorCache* HandlersTest::cache_ = nullptr;
LatentService* HandlersTest::latent_ = nullptr;
TrainingJobs* HandlersTest::jobs_ = nullptr;
WorkerPool* HandlersTest::pool_ = nullptr;
WorkerPool* HandlersTest::training_pool_ = nullptr;
MeshaeServiceImpl* HandlersTest::service_ = nullptr;
grpc::Server* HandlersTest::server_ = nullptr;
pb::Meshae::Stub* HandlersTest::stub_ = nullptr;

TEST_F(HandlersTest, EveryMethodRefusesAMissingOrWrongToken) {
  for (const std::string token : {"", "wrong"}) {
    pb::Operation op;
    pb::ModelInfo info;
    pb::ListModelsResponse models;
    pb::EncodeResponse encoded;
    pb::DecodeResponse decoded;
    pb::MatchResponse matched;
    pb::GetOperationRequest get;
    get.set_id("op-1");
    std::vector<grpc::Status> answers = {
        stub_->Encode(Context(token).get(), pb::EncodeRequest(), &encoded),
        stub_->Decode(Context(token).get(), pb::DecodeRequest(), &decoded),
        stub_->Match(Context(token).get(), pb::MatchRequest(), &matched),
        stub_->Train(Context(token).get(), pb::TrainRequest(), &op),
        stub_->GetOperation(Context(token).get(), get, &op),
        stub_->CancelOperation(Context(token).get(), get, &op),
        stub_->ListModels(Context(token).get(), pb::ListModelsRequest(), &models),
        stub_->GetModel(Context(token).get(), pb::ModelRef(), &info),
    };
    {
      auto context = Context(token);
      pb::DecodedItem item;
      auto reader = stub_->Interpolate(context.get(), pb::InterpolateRequest());
      while (reader->Read(&item)) {
      }
      answers.push_back(reader->Finish());
    }
    {
      auto context = Context(token);
      pb::DecodedItem item;
      auto reader = stub_->Combine(context.get(), pb::CombineRequest());
      while (reader->Read(&item)) {
      }
      answers.push_back(reader->Finish());
    }
    {
      auto context = Context(token);
      auto reader = stub_->WatchOperation(context.get(), get);
      while (reader->Read(&op)) {
      }
      answers.push_back(reader->Finish());
    }
    for (size_t i = 0; i < answers.size(); ++i) {
      EXPECT_EQ(answers[i].error_code(), grpc::StatusCode::UNAUTHENTICATED) << "call " << i << " token " << token;
      EXPECT_EQ(answers[i].error_message(), "missing or wrong bearer token");
    }
  }
}

TEST_F(HandlersTest, RequestChecksAnswerInvalidArgumentNamingTheProblem) {
  pb::EncodeResponse encoded;
  pb::EncodeRequest no_model;
  grpc::Status s = stub_->Encode(Context().get(), no_model, &encoded);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "model name is required");
  pb::EncodeRequest empty_mesh;
  empty_mesh.mutable_model()->set_name("m");
  s = stub_->Encode(Context().get(), empty_mesh, &encoded);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "mesh is empty");
  pb::EncodeRequest garbage = empty_mesh;
  garbage.mutable_mesh()->set_draco("DRACO-not-really");
  s = stub_->Encode(Context().get(), garbage, &encoded);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message().rfind("mesh: ", 0), 0u) << s.error_message();

  pb::MatchResponse matched;
  pb::MatchRequest match;
  s = stub_->Match(Context().get(), match, &matched);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "source is empty");

  pb::Operation op;
  pb::GetOperationRequest get;
  s = stub_->GetOperation(Context().get(), get, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  get.set_id("op-none");
  s = stub_->CancelOperation(Context().get(), get, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);

  // An untrusted id is quoted short and escaped in the answer (and so in the log line).
  get.set_id(std::string(1 << 20, 'i') + "\nforged log line");
  s = stub_->GetOperation(Context().get(), get, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_LT(s.error_message().size(), 200u);
  get.set_id("op\n1");
  s = stub_->GetOperation(Context().get(), get, &op);
  EXPECT_EQ(s.error_message(), "no operation \"op\\x0a1\"");

  pb::TrainRequest train;
  train.set_name("x");
  train.set_server_dataset("synth");
  train.set_kind("transformer");
  s = stub_->Train(Context().get(), train, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("linear, autoencoder, global-pooling"), std::string::npos) << s.error_message();
  train.set_kind("linear");
  train.set_split("nosplit");  // refused when the job is started, before it is queued
  s = stub_->Train(Context().get(), train, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("nosplit"), std::string::npos) << s.error_message();

  // What needs no data is refused before an upload is decoded or written.
  pb::TrainRequest upload;
  upload.set_name("x");
  upload.set_kind("autoencoder");
  upload.mutable_autoencoder()->set_augment_scale(2);
  pb::UploadedShape* shape = upload.mutable_uploaded()->add_shapes();
  shape->set_name("a");
  shape->mutable_mesh()->set_draco("garbage");
  s = stub_->Train(Context().get(), upload, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("augment_scale"), std::string::npos) << s.error_message();

  // A resumption takes the operation's own request: nothing else may be asked for, and the id must be one.
  pb::TrainRequest resume;
  resume.set_resume_operation("op-20261224T100000-0000abcd");
  resume.set_server_dataset("synth");
  s = stub_->Train(Context().get(), resume, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("leave data unset"), std::string::npos) << s.error_message();
  resume.clear_server_dataset();
  resume.set_k1(12);
  s = stub_->Train(Context().get(), resume, &op);
  EXPECT_NE(s.error_message().find("leave k1 unset"), std::string::npos) << s.error_message();
  resume.clear_k1();
  resume.set_resume_operation("../etc");
  s = stub_->Train(Context().get(), resume, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("resume_operation"), std::string::npos) << s.error_message();
  resume.set_resume_operation("op-20261224T100000-0000abcd");  // this server keeps no records
  s = stub_->Train(Context().get(), resume, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << s.error_message();

  pb::InterpolateRequest interpolate;
  interpolate.mutable_a()->mutable_mesh()->set_draco("x");
  interpolate.mutable_b()->mutable_mesh()->set_draco("x");
  interpolate.mutable_model()->set_name("m");
  interpolate.set_steps(1);
  auto context = Context();
  auto reader = stub_->Interpolate(context.get(), interpolate);
  pb::DecodedItem item;
  EXPECT_FALSE(reader->Read(&item));
  s = reader->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "steps 1 is outside 2..1000");
}

TEST_F(HandlersTest, AFullPoolAnswersResourceExhaustedAndKeepsServing) {
  // Hold the only worker, then fill the queue; the next heavy call finds no room.
  std::promise<void> release, started;
  std::shared_future<void> released = release.get_future().share();
  std::vector<std::promise<void>> done(kQueue + 1);
  std::vector<bool> submitted(kQueue + 1, false);
  submitted[0] = pool_->TrySubmit([released, &started, &d = done[0]] {
    started.set_value();
    released.wait();
    d.set_value();
  });
  ASSERT_TRUE(submitted[0]);
  started.get_future().wait();
  for (int i = 1; i <= kQueue; ++i) {
    submitted[i] = pool_->TrySubmit([released, &d = done[i]] {
      released.wait();
      d.set_value();
    });
    EXPECT_TRUE(submitted[i]) << i;
  }
  pb::EncodeRequest request;
  request.mutable_model()->set_name("m");
  request.mutable_mesh()->set_draco("x");
  pb::EncodeResponse response;
  const grpc::Status busy = stub_->Encode(Context().get(), request, &response);
  EXPECT_EQ(busy.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(busy.error_message().find("server busy"), std::string::npos) << busy.error_message();
  // Cheap calls are answered on the gRPC thread meanwhile, and Train on its own pool: never starved by Encodes.
  pb::ListModelsResponse models;
  EXPECT_TRUE(stub_->ListModels(Context().get(), pb::ListModelsRequest(), &models).ok());
  pb::Operation op;
  const grpc::Status trained = stub_->Train(Context().get(), LinearTrainRequest("while-busy"), &op);
  EXPECT_TRUE(trained.ok()) << trained.error_message();
  if (trained.ok()) {
    pb::GetOperationRequest cancel;
    cancel.set_id(op.id());
    EXPECT_TRUE(stub_->CancelOperation(Context().get(), cancel, &op).ok());
  }
  release.set_value();
  for (int i = 0; i <= kQueue; ++i) {
    if (submitted[i]) done[i].get_future().wait();
  }
}

TEST_F(HandlersTest, TrainsServesEncodesDecodesAndInterpolates) {
  const pb::Operation op = TrainAndWait("linear");
  ASSERT_EQ(op.state(), pb::Operation::SUCCEEDED) << op.error_message();
  ASSERT_EQ(op.result().version(), 1);
  pb::ModelInfo info;
  pb::ModelRef ref;
  ref.set_name("linear");
  ASSERT_TRUE(stub_->GetModel(Context().get(), ref, &info).ok());
  EXPECT_EQ(info.kind(), "linear");
  EXPECT_EQ(info.latent_rows(), 10);
  EXPECT_EQ(info.latent_cols(), 3);
  EXPECT_EQ(info.arithmetic(), "double");

  pb::EncodeRequest encode;
  *encode.mutable_model() = ref;
  *encode.mutable_mesh() = TestMesh();
  pb::EncodeResponse encoded;
  grpc::Status s = stub_->Encode(Context().get(), encode, &encoded);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(encoded.code().rows(), 10);
  EXPECT_EQ(encoded.code().cols(), 3);
  EXPECT_EQ(encoded.code().model_version(), 1);

  pb::DecodeRequest decode;
  *decode.mutable_code() = encoded.code();
  pb::DecodeResponse decoded;
  s = stub_->Decode(Context().get(), decode, &decoded);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_GT(decoded.vertices(), 0);
  EXPECT_FALSE(decoded.mesh().draco().empty());
  decode.mutable_code()->add_values(1.0f);  // one value too many
  s = stub_->Decode(Context().get(), decode, &decoded);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  pb::InterpolateRequest interpolate;
  *interpolate.mutable_model() = ref;
  *interpolate.mutable_a()->mutable_code() = encoded.code();
  *interpolate.mutable_b()->mutable_mesh() = TestMesh();
  interpolate.set_steps(3);
  auto context = Context();
  auto reader = stub_->Interpolate(context.get(), interpolate);
  std::vector<double> ts;
  pb::DecodedItem item;
  while (reader->Read(&item)) ts.push_back(item.t());
  s = reader->Finish();
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(ts, (std::vector<double>{0.0, 0.5, 1.0}));

  // A code of another model is refused with FailedPrecondition, not decoded.
  pb::CombineRequest combine;
  combine.mutable_model()->set_name("other");
  *combine.add_inputs()->mutable_code() = encoded.code();
  combine.add_combinations()->add_weights(1.0);
  auto combine_context = Context();
  auto combined = stub_->Combine(combine_context.get(), combine);
  while (combined->Read(&item)) {
  }
  EXPECT_EQ(combined->Finish().error_code(), grpc::StatusCode::FAILED_PRECONDITION);

  // Weights that take a code beyond float's range are refused, not answered with infinities.
  combine.mutable_model()->set_name("linear");
  combine.mutable_combinations(0)->set_weights(0, 1e300);
  combine.set_codes_only(true);
  auto huge_context = Context();
  auto huge = stub_->Combine(huge_context.get(), combine);
  while (huge->Read(&item)) {
  }
  const grpc::Status overflow = huge->Finish();
  EXPECT_EQ(overflow.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(overflow.error_message().find("float range"), std::string::npos) << overflow.error_message();
}

// A matcher trained through Train, served by Match (learned by default, axiomatic on request), refused by Encode,
// and the maps of a linear model trained with maps "learned"; every bad use of the new fields gets a clear error.
TEST_F(HandlersTest, TrainsAMatcherThatMatchesAndBuildsAnotherModelsMaps) {
  pb::TrainRequest request;
  request.set_name("matcher");
  request.set_server_dataset("synth");
  request.set_kind("matcher");
  SetTinyMatcher(request.mutable_matcher());
  const pb::Operation trained = TrainAndWait(request);
  ASSERT_EQ(trained.state(), pb::Operation::SUCCEEDED) << trained.error_message();
  pb::ModelRef ref;
  ref.set_name("matcher");
  pb::ModelInfo info;
  ASSERT_TRUE(stub_->GetModel(Context().get(), ref, &info).ok());
  EXPECT_EQ(info.kind(), "matcher");

  pb::MatchRequest match;
  *match.mutable_source() = TestMesh();
  *match.mutable_target() = TestMesh();
  *match.mutable_model() = ref;
  pb::MatchResponse matched;
  grpc::Status s = stub_->Match(Context().get(), match, &matched);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(matched.method(), "learned");
  match.set_method("axiomatic");
  ASSERT_TRUE(stub_->Match(Context().get(), match, &matched).ok());
  EXPECT_EQ(matched.method(), "axiomatic");
  match.set_method("telepathy");
  s = stub_->Match(Context().get(), match, &matched);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("telepathy"), std::string::npos) << s.error_message();
  match.set_method("learned");
  match.clear_model();
  s = stub_->Match(Context().get(), match, &matched);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << s.error_message();
  match.mutable_model()->set_name("no-such-matcher");
  EXPECT_EQ(stub_->Match(Context().get(), match, &matched).error_code(), grpc::StatusCode::NOT_FOUND);

  pb::EncodeRequest encode;
  *encode.mutable_model() = ref;
  *encode.mutable_mesh() = TestMesh();
  pb::EncodeResponse encoded;
  s = stub_->Encode(Context().get(), encode, &encoded);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(s.error_message().find("not codes"), std::string::npos) << s.error_message();

  // A linear model on the matcher's maps.
  pb::TrainRequest on_learned = LinearTrainRequest("on-learned");
  on_learned.set_maps("learned");
  on_learned.set_matcher_model("matcher");
  const pb::Operation linear = TrainAndWait(on_learned);
  ASSERT_EQ(linear.state(), pb::Operation::SUCCEEDED) << linear.error_message();
  pb::ModelRef linear_ref;
  linear_ref.set_name("on-learned");
  ASSERT_TRUE(stub_->GetModel(Context().get(), linear_ref, &info).ok());
  EXPECT_EQ(info.kind(), "linear");

  pb::Operation op;
  pb::TrainRequest no_matcher = LinearTrainRequest("x");
  no_matcher.set_maps("learned");
  no_matcher.set_matcher_model("matcher");
  no_matcher.mutable_matcher()->set_epochs(2);  // options for a new matcher and a matcher to reuse: which?
  s = stub_->Train(Context().get(), no_matcher, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("matcher_model"), std::string::npos) << s.error_message();
  no_matcher.clear_matcher();
  no_matcher.set_matcher_model("no-such-matcher");
  EXPECT_EQ(stub_->Train(Context().get(), no_matcher, &op).error_code(), grpc::StatusCode::NOT_FOUND);
  // A model trained on learned maps carries its matcher and may lend it; a plain linear model has none.
  ASSERT_EQ(TrainAndWait("plain").state(), pb::Operation::SUCCEEDED);
  no_matcher.set_matcher_model("plain");
  s = stub_->Train(Context().get(), no_matcher, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(s.error_message().find("not a matcher"), std::string::npos) << s.error_message();
  pb::TrainRequest stray = LinearTrainRequest("x");
  stray.set_matcher_model("matcher");
  EXPECT_EQ(stub_->Train(Context().get(), stray, &op).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  pb::TrainRequest options_elsewhere = LinearTrainRequest("x");
  options_elsewhere.mutable_matcher()->set_epochs(3);
  s = stub_->Train(Context().get(), options_elsewhere, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("matcher options"), std::string::npos) << s.error_message();
  pb::TrainRequest negative = request;
  negative.set_name("matcher2");
  negative.mutable_matcher()->set_width(-1);
  s = stub_->Train(Context().get(), negative, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("matcher.width"), std::string::npos) << s.error_message();
  pb::TrainRequest with_k1 = request;
  with_k1.set_name("matcher2");
  with_k1.set_k1(12);
  EXPECT_EQ(stub_->Train(Context().get(), with_k1, &op).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

// Maps "learned" with no matcher_model: one job trains the matcher (its stages watched), builds the basis on its
// maps and publishes one model that carries it; Encode and Decode go through it; matcher options it cannot use
// are refused.
TEST_F(HandlersTest, TrainsItsOwnMatcherForLearnedMapsAndPublishesOneModel) {
  pb::TrainRequest request = LinearTrainRequest("unsupervised");
  request.set_maps("learned");
  SetTinyMatcher(request.mutable_matcher());
  std::vector<std::string> stages;
  const pb::Operation trained = TrainAndWait(request, &stages);
  ASSERT_EQ(trained.state(), pb::Operation::SUCCEEDED) << trained.error_message();
  // The watch may merge short stages; the matcher's training spans its epochs.
  EXPECT_NE(std::find(stages.begin(), stages.end(), "matcher-training"), stages.end());
  pb::ModelRef ref;
  ref.set_name("unsupervised");
  pb::ModelInfo info;
  ASSERT_TRUE(stub_->GetModel(Context().get(), ref, &info).ok());
  EXPECT_EQ(info.kind(), "linear");
  pb::EncodeRequest encode;
  *encode.mutable_model() = ref;
  *encode.mutable_mesh() = TestMesh();
  pb::EncodeResponse encoded;
  grpc::Status s = stub_->Encode(Context().get(), encode, &encoded);
  ASSERT_TRUE(s.ok()) << s.error_message();
  // The model lends its matcher to Match too.
  pb::MatchRequest match;
  *match.mutable_source() = TestMesh();
  *match.mutable_target() = TestMesh();
  *match.mutable_model() = ref;
  pb::MatchResponse matched;
  ASSERT_TRUE(stub_->Match(Context().get(), match, &matched).ok());
  EXPECT_EQ(matched.method(), "learned");

  pb::Operation op;
  pb::TrainRequest gt = LinearTrainRequest("x");
  gt.mutable_matcher()->set_epochs(2);  // no matcher is trained with ground-truth maps
  s = stub_->Train(Context().get(), gt, &op);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("matcher options"), std::string::npos) << s.error_message();
}

}  // namespace
}  // namespace meshae::server
