// The meshae.v1.Meshae service on gRPC's callback API. Handlers only check, convert and delegate: auth, cheap
// request checks on the gRPC thread, the heavy work (LatentService, dataset writing) on the bounded WorkerPool
// (a full queue is RESOURCE_EXHAUSTED at once), a CancelCheck that stops the work between stages when the client
// cancels or the deadline passes, conversion back, one log line per call.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>

#include "core/service/latent_service.h"
#include "core/service/training_jobs.h"
#include "core/store/model_store.h"
#include "meshae/v1/meshae.grpc.pb.h"
#include "server/auth.h"
#include "server/proto_convert.h"
#include "server/worker_pool.h"

namespace meshae::server {

struct MeshaeServiceOptions {
  ConvertOptions convert;
  std::string data_root;      // empty: no server datasets
  std::string upload_root;    // where uploaded training data is written (<model-store>/.uploads)
  std::string token;          // empty: no authentication
  int max_watchers = 64;      // concurrent WatchOperation streams (one thread each)
  int max_steps = 1000;       // Interpolate
  int max_combinations = 1000;
};

class MeshaeServiceImpl final : public meshae::v1::Meshae::CallbackService {
 public:
  // Everything pointed to must outlive the service.
  MeshaeServiceImpl(LatentService* latent, TrainingJobs* jobs, ModelStore* store, WorkerPool* pool,
                    MeshaeServiceOptions options);
  ~MeshaeServiceImpl() override;  // waits for watcher threads to end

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

  // Per-call bookkeeping (request id, method, peer, start time) and the one log line at the end.
  struct CallLog;
  // The writer of Interpolate's and Combine's streamed items (defined in the .cc).
  class ItemStream;

 private:
  class WatchStream;

  // Runs `work` (which returns the call's status) on the pool and finishes the unary call with it; answers
  // RESOURCE_EXHAUSTED at once when the queue is full.
  grpc::ServerUnaryReactor* RunOnPool(grpc::CallbackServerContext* context, std::shared_ptr<CallLog> log,
                                      std::function<absl::Status()> work);

  // The status of an Interpolate / Combine computation, with the items it produced.
  absl::Status ComputeInterpolation(grpc::CallbackServerContext* context,
                                    const meshae::v1::InterpolateRequest& request,
                                    std::vector<meshae::v1::DecodedItem>* items) const;
  absl::Status ComputeCombination(grpc::CallbackServerContext* context, const meshae::v1::CombineRequest& request,
                                  std::vector<meshae::v1::DecodedItem>* items) const;
  // A mesh input is encoded, a code input converted; `matched_template` gets the template a mesh matched.
  absl::StatusOr<LatentCode> InputCode(const meshae::v1::LatentInput& input, const std::string& model,
                                       int64_t version, const std::string& template_category,
                                       const CancelCheck& cancel, const std::string& what,
                                       std::string* matched_template) const;
  // Decodes `code` into an item (or only the code when codes_only).
  absl::Status MakeItem(const LatentCode& code, int index, double t, const std::string& template_category,
                        bool codes_only, int position_bits, const CancelCheck& cancel,
                        meshae::v1::DecodedItem* item) const;
  absl::Status StartTraining(const meshae::v1::TrainRequest& request, meshae::v1::Operation* response) const;

  LatentService* latent_;
  TrainingJobs* jobs_;
  ModelStore* store_;
  WorkerPool* pool_;
  const MeshaeServiceOptions options_;
  const BearerAuth auth_;

  std::mutex watchers_mutex_;
  std::condition_variable watchers_done_;
  int active_watchers_ = 0;
};

}  // namespace meshae::server
