// The meshae.v1.Meshae service on gRPC's callback API. Each handler is a translation plus a call into core/service:
// its request checks and its work go to AnswerUnary / AnswerItemStream / AnswerWatch (server/call_setup.h,
// streams.h), which do the auth, the pool, cancellation, the status mapping and the log line for every call.
// Handlers by area: latent_handlers.cc (Encode, Decode, Interpolate, Combine, Match), training_handlers.cc (Train
// and the operations), model_handlers.cc (ListModels, GetModel).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/service/latent_service.h"
#include "core/service/training_jobs.h"
#include "core/store/model_store.h"
#include "meshae/v1/meshae.grpc.pb.h"
#include "server/auth.h"
#include "server/call_setup.h"
#include "server/proto_convert.h"
#include "server/streams.h"
#include "server/worker_pool.h"

namespace meshae::server {

struct MeshaeServiceOptions {
  ConvertOptions convert;     // its ingest policy is replaced by the LatentService's: one policy for every mesh
  std::string data_root;      // empty: no server datasets
  std::string upload_root;    // where uploaded training data is written (this process's UploadArea)
  std::string token;          // empty: no authentication
  int max_watchers = 64;      // concurrent WatchOperation streams (one thread each)
  int max_steps = 1000;       // Interpolate
  int max_combinations = 1000;
  const CallObserver* observer = nullptr;  // told of every call's end (the metrics); must outlive the service
};

class MeshaeServiceImpl final : public meshae::v1::Meshae::CallbackService {
 public:
  // Everything pointed to must outlive the service. `training_pool` runs Train's own work (resolving a server
  // dataset, writing an upload), so that a Train is never starved behind Encodes; null: `pool` does.
  MeshaeServiceImpl(LatentService* latent, TrainingJobs* jobs, ModelStore* store, WorkerPool* pool,
                    MeshaeServiceOptions options, WorkerPool* training_pool = nullptr);
  ~MeshaeServiceImpl() override = default;  // watcher_slots_ waits for the watcher threads to end

  grpc::ServerUnaryReactor* Encode(grpc::CallbackServerContext* context, const meshae::v1::EncodeRequest* request,
                                   meshae::v1::EncodeResponse* response) override;
  grpc::ServerUnaryReactor* Decode(grpc::CallbackServerContext* context, const meshae::v1::DecodeRequest* request,
                                   meshae::v1::DecodeResponse* response) override;
  grpc::ServerWriteReactor<meshae::v1::DecodedItem>* Interpolate(
      grpc::CallbackServerContext* context, const meshae::v1::InterpolateRequest* request) override;
  grpc::ServerWriteReactor<meshae::v1::DecodedItem>* Combine(grpc::CallbackServerContext* context,
                                                             const meshae::v1::CombineRequest* request) override;
  grpc::ServerUnaryReactor* Match(grpc::CallbackServerContext* context, const meshae::v1::MatchRequest* request,
                                  meshae::v1::MatchResponse* response) override;
  grpc::ServerUnaryReactor* Train(grpc::CallbackServerContext* context, const meshae::v1::TrainRequest* request,
                                  meshae::v1::Operation* response) override;
  grpc::ServerUnaryReactor* GetOperation(grpc::CallbackServerContext* context,
                                         const meshae::v1::GetOperationRequest* request,
                                         meshae::v1::Operation* response) override;
  grpc::ServerWriteReactor<meshae::v1::Operation>* WatchOperation(
      grpc::CallbackServerContext* context, const meshae::v1::GetOperationRequest* request) override;
  grpc::ServerUnaryReactor* CancelOperation(grpc::CallbackServerContext* context,
                                            const meshae::v1::GetOperationRequest* request,
                                            meshae::v1::Operation* response) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const meshae::v1::ListModelsRequest* request,
                                       meshae::v1::ListModelsResponse* response) override;
  grpc::ServerUnaryReactor* GetModel(grpc::CallbackServerContext* context, const meshae::v1::ModelRef* request,
                                     meshae::v1::ModelInfo* response) override;

 private:
  // latent_handlers.cc: a mesh input is encoded, a code input converted; `matched_template` gets the template a
  // mesh matched.
  absl::StatusOr<LatentCode> InputCode(const meshae::v1::LatentInput& input, const std::string& model,
                                       int64_t version, const std::string& template_category,
                                       const CancelCheck& cancel, const std::string& what,
                                       std::string* matched_template) const;
  // Decodes `code` into an item (or only the code when codes_only).
  absl::Status MakeItem(const LatentCode& code, int index, double t, const std::string& template_category,
                        bool codes_only, int position_bits, const CancelCheck& cancel,
                        meshae::v1::DecodedItem* item) const;
  absl::Status ComputeInterpolation(const meshae::v1::InterpolateRequest& request, int position_bits,
                                    const CancelCheck& cancel, std::vector<meshae::v1::DecodedItem>* items) const;
  absl::Status ComputeCombination(const meshae::v1::CombineRequest& request, int position_bits,
                                  const CancelCheck& cancel, std::vector<meshae::v1::DecodedItem>* items) const;
  // training_handlers.cc: where the data is (a server dataset, or the upload written to disk), then the job of the
  // translated `training`.
  absl::Status StartTraining(const meshae::v1::TrainRequest& request, TrainingRequest training,
                             meshae::v1::Operation* response) const;
  // A Train with resume_operation: the interrupted operation's recorded request, its data found again, resumed.
  // maps "learned": the named matcher model's matcher into training.build (NotFound, or FailedPrecondition for a
  // model without one).
  absl::Status AttachMatcher(const meshae::v1::TrainRequest& request, TrainingRequest& training) const;
  absl::Status ResumeTraining(const meshae::v1::TrainRequest& request, meshae::v1::Operation* response) const;

  LatentService* latent_;
  TrainingJobs* jobs_;
  ModelStore* store_;
  const MeshaeServiceOptions options_;
  const BearerAuth auth_;
  const CallSetup setup_;
  const CallSetup training_setup_;  // Train: its own pool
  WatcherSlots watcher_slots_;
};

}  // namespace meshae::server
