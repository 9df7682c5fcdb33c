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

namespace {

// What the operation's record keeps of the request, to make it again on resumption: everything but the uploaded
// meshes, which the job keeps on disk itself.
std::string RecordedRequest(const pb::TrainRequest& request) {
  pb::TrainRequest kept = request;
  if (kept.has_uploaded()) kept.mutable_uploaded()->Clear();
  return kept.SerializeAsString();
}

}  // namespace

absl::Status MeshaeServiceImpl::AttachMatcher(const pb::TrainRequest& request, TrainingRequest& training) const {
  if (!training.maps || *training.maps != PointMapSource::kLearned) return absl::OkStatus();
  // No matcher named: the job trains one first, with the request's matcher options (TrainingRequestFromProto
  // refuses both together).
  if (request.matcher_model().empty()) return absl::OkStatus();
  MESHAE_ASSIGN_OR_RETURN(const LatentService::ServedModel served, latent_->Resolve(request.matcher_model(), 0));
  if (served.matcher == nullptr) {
    return absl::FailedPreconditionError(absl::StrCat("matcher_model ", request.matcher_model(), " is a ",
                                                      served.stored->manifest.kind, " model, not a matcher"));
  }
  training.build.matcher = served.matcher;
  return absl::OkStatus();
}

absl::Status MeshaeServiceImpl::ResumeTraining(const pb::TrainRequest& request, pb::Operation* response) const {
  MESHAE_ASSIGN_OR_RETURN(const OperationRecord record, jobs_->Resumable(request.resume_operation()));
  pb::TrainRequest recorded;
  if (!recorded.ParseFromString(record.front_end_request)) {
    return absl::DataLossError(absl::StrCat("operation ", record.status.id, ": its recorded request is damaged"));
  }
  // The recorded request passes the same translation and checks as a new one (this build may check more).
  MESHAE_ASSIGN_OR_RETURN(TrainingRequest training, TrainingRequestFromProto(recorded));
  MESHAE_RETURN_IF_ERROR(CheckTrainingRequest(training));
  MESHAE_RETURN_IF_ERROR(AttachMatcher(recorded, training));
  TrainJobRequest job;
  job.model_name = request.name();
  job.resume_operation = record.status.id;
  job.front_end_request = record.front_end_request;
  job.training = std::move(training);
  job.dataset_description = record.dataset_description;
  if (record.owns_dataset) {
    job.dataset_dir = record.dataset_dir;
    job.remove_dataset_dir_when_done = true;
    job.training.dataset_label = "uploaded";
    job.training.split = "uploaded";
  } else {
    // Looked up again by name: the data root may have moved with the restart.
    MESHAE_ASSIGN_OR_RETURN(job.dataset_dir, ResolveServerDataset(options_.data_root, recorded.server_dataset()));
    job.training.dataset_label = recorded.server_dataset();
    job.training.split = recorded.split();
  }
  MESHAE_ASSIGN_OR_RETURN(const OperationStatus started, jobs_->Start(std::move(job)));
  OperationToProto(started, response);
  return absl::OkStatus();
}

absl::Status MeshaeServiceImpl::StartTraining(const pb::TrainRequest& request, TrainingRequest training,
                                              pb::Operation* response) const {
  if (!request.resume_operation().empty()) return ResumeTraining(request, response);
  MESHAE_RETURN_IF_ERROR(AttachMatcher(request, training));
  TrainJobRequest job;
  job.model_name = request.name();
  job.training = std::move(training);
  job.front_end_request = RecordedRequest(request);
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
    if (!request->resume_operation().empty()) return CheckResumeRequest(*request);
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
