// ListModels and GetModel: the store's served versions as ModelInfo (cheap, on the gRPC thread).
#include "core/common/status_macros.h"
#include "server/meshae_service.h"

namespace meshae::server {

namespace pb = meshae::v1;

grpc::ServerUnaryReactor* MeshaeServiceImpl::ListModels(grpc::CallbackServerContext* context,
                                                        const pb::ListModelsRequest* request,
                                                        pb::ListModelsResponse* response) {
  return AnswerUnary(setup_, "ListModels", context, RunOn::kCallThread, nullptr,
                     [this, response](const CancelCheck&) -> absl::Status {
                       for (const auto& model : store_->List()) {
                         ModelInfoToProto(*model, store_->Versions(model->manifest.name),
                                          latent_->ServedArithmeticOf(*model), response->add_models());
                       }
                       return absl::OkStatus();
                     });
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::GetModel(grpc::CallbackServerContext* context,
                                                      const pb::ModelRef* request, pb::ModelInfo* response) {
  return AnswerUnary(setup_, "GetModel", context, RunOn::kCallThread, [request] { return CheckModelRef(*request); },
                     [this, request, response](const CancelCheck&) -> absl::Status {
                       MESHAE_ASSIGN_OR_RETURN(const std::shared_ptr<const StoredModel> model,
                                               store_->Get(request->name(), request->version()));
                       ModelInfoToProto(*model, store_->Versions(request->name()),
                                        latent_->ServedArithmeticOf(*model), response);
                       return absl::OkStatus();
                     });
}

}  // namespace meshae::server
