// Train, GetOperation, CancelOperation and WatchOperation: the request becomes a TrainingRequest
// (proto_convert.h), the data a directory (a server dataset, or the upload written to disk), and TrainingJobs
// resolves, validates and queues it (ResolveTraining, core/service/training_request.h).
#include <memory>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "server/meshae_service.h"
#include "server/training_data.h"

namespace meshae::server {

namespace pb = meshae::v1;

absl::Status MeshaeServiceImpl::StartTraining(const pb::TrainRequest& request, TrainingRequest training,
                                              pb::Operation* response) const {
  TrainJobRequest job;
  job.model_name = request.name();
  job.training = std::move(training);
  if (request.data_case() == pb::TrainRequest::kServerDataset) {
    MESHAE_ASSIGN_OR_RETURN(job.dataset_dir, ResolveServerDataset(options_.data_root, request.server_dataset()));
    job.training.dataset_label = request.server_dataset();
    job.dataset_description = absl::StrCat("server dataset '", request.server_dataset(), "'");
    job.training.split = request.split();
  } else {
    if (!request.split().empty() && request.split() != "uploaded") {
      return absl::InvalidArgumentError("split: uploaded data has only the split 'uploaded'");
    }
    MESHAE_ASSIGN_OR_RETURN(UploadedData data,
                            WriteUploadedDataset(request.uploaded(), options_.upload_root, options_.convert));
    job.dataset_dir = data.directory;
    job.training.dataset_label = "uploaded";
    job.dataset_description = "uploaded data";
    job.training.split = "uploaded";
    job.remove_dataset_dir_when_done = true;  // also when Start refuses it
  }
  MESHAE_ASSIGN_OR_RETURN(const OperationStatus started, jobs_->Start(std::move(job)));
  OperationToProto(started, response);
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::Train(grpc::CallbackServerContext* context,
                                                   const pb::TrainRequest* request, pb::Operation* response) {
  // What needs no data is refused at once (the request translated once, here); resolving a server dataset lists a
  // directory, and uploaded data is decoded and written: both on Train's own pool, which Encodes cannot fill.
  auto training = std::make_shared<TrainingRequest>();
  auto check = [request, training]() -> absl::Status {
    MESHAE_RETURN_IF_ERROR(CheckModelName(request->name()));
    if (request->data_case() == pb::TrainRequest::DATA_NOT_SET) {
      return absl::InvalidArgumentError("no training data: set server_dataset or uploaded");
    }
    MESHAE_ASSIGN_OR_RETURN(*training, TrainingRequestFromProto(*request));
    return CheckTrainingRequest(*training);
  };
  return AnswerUnary(training_setup_, "Train", context, RunOn::kPool, check,
                     [this, request, response, training](const CancelCheck&) {
                       return StartTraining(*request, std::move(*training), response);
                     });
}

namespace {

// GetOperation and CancelOperation: cheap, on the gRPC thread, the same checks and answer.
template <typename JobsCall>
grpc::ServerUnaryReactor* AnswerOperation(const CallSetup& setup, const char* method,
                                          grpc::CallbackServerContext* context, const pb::GetOperationRequest& request,
                                          pb::Operation* response, JobsCall call) {
  auto check = [&request]() -> absl::Status {
    return request.id().empty() ? absl::InvalidArgumentError("id is empty") : absl::OkStatus();
  };
  return AnswerUnary(setup, method, context, RunOn::kCallThread, check,
                     [&request, response, call](const CancelCheck&) -> absl::Status {
                       MESHAE_ASSIGN_OR_RETURN(const OperationStatus op, call(request.id()));
                       OperationToProto(op, response);
                       return absl::OkStatus();
                     });
}

}  // namespace

grpc::ServerUnaryReactor* MeshaeServiceImpl::GetOperation(grpc::CallbackServerContext* context,
                                                          const pb::GetOperationRequest* request,
                                                          pb::Operation* response) {
  return AnswerOperation(setup_, "GetOperation", context, *request, response,
                         [this](const std::string& id) { return jobs_->Get(id); });
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::CancelOperation(grpc::CallbackServerContext* context,
                                                             const pb::GetOperationRequest* request,
                                                             pb::Operation* response) {
  return AnswerOperation(setup_, "CancelOperation", context, *request, response,
                         [this](const std::string& id) { return jobs_->Cancel(id); });
}

grpc::ServerWriteReactor<pb::Operation>* MeshaeServiceImpl::WatchOperation(grpc::CallbackServerContext* context,
                                                                           const pb::GetOperationRequest* request) {
  return AnswerWatch(setup_, context, request->id(), jobs_, &watcher_slots_);
}

}  // namespace meshae::server
