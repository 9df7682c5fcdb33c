// Encode, Decode, Interpolate, Combine and Match: the proto in, a LatentService call, the proto out.
#include <memory>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "server/meshae_service.h"
#include "wire/draco_wire.h"

namespace meshae::server {

namespace pb = meshae::v1;

namespace {

absl::Status CheckInputPresent(const pb::LatentInput& input, const std::string& what) {
  if (input.input_case() == pb::LatentInput::INPUT_NOT_SET) {
    return absl::InvalidArgumentError(absl::StrCat(what, " has neither a mesh nor a code"));
  }
  return absl::OkStatus();
}

void FunctionalMapToProto(const Eigen::MatrixXd& C, pb::MatchResponse* response) {
  response->mutable_c_source_to_target()->Reserve(static_cast<int>(C.size()));
  for (Eigen::Index r = 0; r < C.rows(); ++r) {
    for (Eigen::Index c = 0; c < C.cols(); ++c) response->add_c_source_to_target(static_cast<float>(C(r, c)));
  }
}

// Interpolate's and Combine's request checks (the model is needed unless a code names it).
absl::Status CheckInterpolateRequest(const pb::InterpolateRequest& request, int max_steps) {
  MESHAE_RETURN_IF_ERROR(CheckInputPresent(request.a(), "a"));
  MESHAE_RETURN_IF_ERROR(CheckInputPresent(request.b(), "b"));
  if (request.steps() < 2 || request.steps() > max_steps) {
    return absl::InvalidArgumentError(absl::StrCat("steps ", request.steps(), " is outside 2..", max_steps));
  }
  if (request.model().name().empty() && !request.a().has_code() && !request.b().has_code()) {
    return absl::InvalidArgumentError("model name is required");
  }
  return absl::OkStatus();
}

absl::Status CheckCombineRequest(const pb::CombineRequest& request, int max_inputs, int max_combinations) {
  if (request.inputs_size() == 0 || request.inputs_size() > max_inputs) {
    return absl::InvalidArgumentError(absl::StrCat(request.inputs_size(), " inputs: expected 1..", max_inputs));
  }
  bool any_code = false;
  for (int i = 0; i < request.inputs_size(); ++i) {
    MESHAE_RETURN_IF_ERROR(CheckInputPresent(request.inputs(i), absl::StrCat("inputs[", i, "]")));
    any_code |= request.inputs(i).has_code();
  }
  if (request.combinations_size() == 0 || request.combinations_size() > max_combinations) {
    return absl::InvalidArgumentError(
        absl::StrCat(request.combinations_size(), " combinations: expected 1..", max_combinations));
  }
  for (int c = 0; c < request.combinations_size(); ++c) {
    if (request.combinations(c).weights_size() != request.inputs_size()) {
      return absl::InvalidArgumentError(absl::StrCat("combinations[", c, "] has ",
                                                     request.combinations(c).weights_size(), " weights for ",
                                                     request.inputs_size(), " inputs"));
    }
  }
  if (request.model().name().empty() && !any_code) return absl::InvalidArgumentError("model name is required");
  return absl::OkStatus();
}

}  // namespace

grpc::ServerUnaryReactor* MeshaeServiceImpl::Encode(grpc::CallbackServerContext* context,
                                                    const pb::EncodeRequest* request, pb::EncodeResponse* response) {
  return AnswerUnary(
      setup_, "Encode", context, RunOn::kPool, [request] { return CheckModelRef(request->model()); },
      [this, request, response](const CancelCheck& cancel) -> absl::Status {
        const auto t0 = Clock::now();
        MESHAE_ASSIGN_OR_RETURN(const IngestedMesh mesh, MeshFromProto(request->mesh(), options_.convert));
        const double decode_input = SecondsSince(t0);
        MESHAE_RETURN_IF_ERROR(cancel());
        MESHAE_ASSIGN_OR_RETURN(EncodeResult result,
                                latent_->Encode(request->model().name(), request->model().version(), mesh,
                                                request->template_category(), cancel));
        MESHAE_RETURN_IF_ERROR(cancel());
        CodeToProto(result.code, response->mutable_code());
        response->set_template_category(result.template_category);
        NormalizationToProto(result.normalization, response->mutable_normalization());
        MatchQualityToProto(result.match_quality, response->mutable_match_quality());
        TimingsToProto(result.seconds, decode_input, 0, response->mutable_timings());
        response->set_vertices(result.vertices);
        return absl::OkStatus();
      },
      RequestCost(request->ByteSizeLong()));
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::Decode(grpc::CallbackServerContext* context,
                                                    const pb::DecodeRequest* request, pb::DecodeResponse* response) {
  // The request is converted once, in the check on the gRPC thread (O(size), bounded by the message size), and
  // used by the work.
  struct Input {
    LatentCode code;
    std::optional<SimilarityTransform> denormalize;
    int position_bits = 0;
  };
  auto input = std::make_shared<Input>();
  auto check = [this, request, input]() -> absl::Status {
    MESHAE_ASSIGN_OR_RETURN(input->code, CodeFromProto(request->code(), options_.convert.max_code_entries));
    if (request->code().model().empty()) return absl::InvalidArgumentError("code.model is empty");
    if (request->has_denormalize()) {
      MESHAE_ASSIGN_OR_RETURN(input->denormalize, NormalizationFromProto(request->denormalize(), "denormalize"));
    }
    MESHAE_ASSIGN_OR_RETURN(input->position_bits, PositionBits(request->draco()));
    return absl::OkStatus();
  };
  return AnswerUnary(setup_, "Decode", context, RunOn::kPool, check,
                     [this, request, response, input](const CancelCheck& cancel) -> absl::Status {
                       MESHAE_ASSIGN_OR_RETURN(DecodeResult result,
                                               latent_->Decode(input->code, request->template_category(),
                                                               input->denormalize, cancel));
                       MESHAE_RETURN_IF_ERROR(cancel());
                       const auto t0 = Clock::now();
                       MESHAE_ASSIGN_OR_RETURN(std::string draco,
                                               wire::EncodeWireMesh(result.mesh, input->position_bits));
                       response->mutable_mesh()->set_draco(std::move(draco));
                       response->set_template_category(result.template_category);
                       response->set_vertices(result.mesh.num_vertices());
                       TimingsToProto(result.seconds, 0, SecondsSince(t0), response->mutable_timings());
                       return absl::OkStatus();
                     });
}

absl::StatusOr<LatentCode> MeshaeServiceImpl::InputCode(const pb::LatentInput& input, const std::string& model,
                                                        int64_t version, const std::string& template_category,
                                                        const CancelCheck& cancel, const std::string& what,
                                                        std::string* matched_template) const {
  if (input.has_code()) {
    auto code = CodeFromProto(input.code(), options_.convert.max_code_entries);
    if (!code.ok()) return Annotate(code.status(), what);
    // A code must come from the model the request names (and from its version when one is named), and be one
    // that model can decode, also when only codes are returned.
    if (!model.empty() && code->model != model) {
      return absl::FailedPreconditionError(absl::StrCat(what, ": the code is from model '", code->model,
                                                        "', the request names '", model, "'"));
    }
    if (version != 0 && code->model_version != version) {
      return absl::FailedPreconditionError(absl::StrCat(what, ": the code is from version ", code->model_version,
                                                        ", the request names version ", version));
    }
    if (absl::Status s = latent_->CheckCode(*code); !s.ok()) return Annotate(s, what);
    return code;
  }
  MESHAE_ASSIGN_OR_RETURN(const IngestedMesh mesh, MeshFromProto(input.mesh(), options_.convert, what + ".mesh"));
  MESHAE_RETURN_IF_ERROR(cancel());
  auto result = latent_->Encode(model, version, mesh, template_category, cancel);
  if (!result.ok()) return Annotate(result.status(), what);
  if (matched_template != nullptr) *matched_template = result->template_category;
  return std::move(result->code);
}

absl::Status MeshaeServiceImpl::MakeItem(const LatentCode& code, int index, double t,
                                         const std::string& template_category, bool codes_only, int position_bits,
                                         const CancelCheck& cancel, pb::DecodedItem* item) const {
  item->set_index(index);
  item->set_t(t);
  CodeToProto(code, item->mutable_code());
  if (codes_only) {
    item->set_template_category(template_category);
    return absl::OkStatus();
  }
  MESHAE_RETURN_IF_ERROR(cancel());
  MESHAE_ASSIGN_OR_RETURN(DecodeResult result, latent_->Decode(code, template_category, std::nullopt, cancel));
  MESHAE_ASSIGN_OR_RETURN(std::string draco, wire::EncodeWireMesh(result.mesh, position_bits));
  item->mutable_mesh()->set_draco(std::move(draco));
  item->set_template_category(result.template_category);
  return absl::OkStatus();
}

absl::Status MeshaeServiceImpl::ComputeInterpolation(const pb::InterpolateRequest& request, int bits,
                                                     const CancelCheck& cancel,
                                                     std::vector<pb::DecodedItem>* items) const {
  std::string model = request.model().name();
  if (model.empty()) model = request.a().has_code() ? request.a().code().model() : request.b().code().model();
  std::string matched;
  MESHAE_ASSIGN_OR_RETURN(LatentCode a, InputCode(request.a(), model, request.model().version(),
                                                  request.template_category(), cancel, "a", &matched));
  MESHAE_RETURN_IF_ERROR(cancel());
  std::string ignored;
  MESHAE_ASSIGN_OR_RETURN(LatentCode b, InputCode(request.b(), model, request.model().version(),
                                                  request.template_category(), cancel, "b", &ignored));
  const std::string decode_template = request.template_category().empty() ? matched : request.template_category();
  const int steps = request.steps();
  items->resize(steps);
  for (int i = 0; i < steps; ++i) {
    MESHAE_RETURN_IF_ERROR(cancel());
    const double t = static_cast<double>(i) / (steps - 1);
    MESHAE_ASSIGN_OR_RETURN(LatentCode z, latent_->Combine({a, b}, {1.0 - t, t}));
    MESHAE_RETURN_IF_ERROR(Annotate(
        MakeItem(z, i, t, decode_template, request.codes_only(), bits, cancel, &(*items)[i]),
        absl::StrCat("item ", i)));
  }
  return absl::OkStatus();
}

absl::Status MeshaeServiceImpl::ComputeCombination(const pb::CombineRequest& request, int bits,
                                                   const CancelCheck& cancel,
                                                   std::vector<pb::DecodedItem>* items) const {
  std::string model = request.model().name();
  for (int i = 0; model.empty() && i < request.inputs_size(); ++i) {
    if (request.inputs(i).has_code()) model = request.inputs(i).code().model();
  }
  std::vector<LatentCode> codes;
  std::string first_matched;
  for (int i = 0; i < request.inputs_size(); ++i) {
    MESHAE_RETURN_IF_ERROR(cancel());
    std::string matched;
    MESHAE_ASSIGN_OR_RETURN(LatentCode code, InputCode(request.inputs(i), model, request.model().version(),
                                                       request.template_category(), cancel,
                                                       absl::StrCat("inputs[", i, "]"), &matched));
    if (i == 0) first_matched = matched;
    codes.push_back(std::move(code));
  }
  const std::string decode_template =
      request.template_category().empty() ? first_matched : request.template_category();
  items->resize(request.combinations_size());
  for (int c = 0; c < request.combinations_size(); ++c) {
    MESHAE_RETURN_IF_ERROR(cancel());
    const auto& w = request.combinations(c).weights();
    auto z = latent_->Combine(codes, std::vector<double>(w.begin(), w.end()));
    if (!z.ok()) return Annotate(z.status(), absl::StrCat("combinations[", c, "]"));
    MESHAE_RETURN_IF_ERROR(Annotate(
        MakeItem(*z, c, 0.0, decode_template, request.codes_only(), bits, cancel, &(*items)[c]),
        absl::StrCat("combinations[", c, "]")));
  }
  return absl::OkStatus();
}

grpc::ServerWriteReactor<pb::DecodedItem>* MeshaeServiceImpl::Interpolate(grpc::CallbackServerContext* context,
                                                                          const pb::InterpolateRequest* request) {
  auto bits = std::make_shared<int>(0);  // resolved once, in the check
  auto check = [this, request, bits]() -> absl::Status {
    MESHAE_RETURN_IF_ERROR(CheckInterpolateRequest(*request, options_.max_steps));
    MESHAE_ASSIGN_OR_RETURN(*bits, PositionBits(request->draco()));
    return absl::OkStatus();
  };
  return AnswerItemStream(setup_, "Interpolate", context, check,
                          [this, request, bits](const CancelCheck& cancel, std::vector<pb::DecodedItem>* items) {
                            return ComputeInterpolation(*request, *bits, cancel, items);
                          });
}

grpc::ServerWriteReactor<pb::DecodedItem>* MeshaeServiceImpl::Combine(grpc::CallbackServerContext* context,
                                                                      const pb::CombineRequest* request) {
  auto bits = std::make_shared<int>(0);
  auto check = [this, request, bits]() -> absl::Status {
    MESHAE_RETURN_IF_ERROR(
        CheckCombineRequest(*request, latent_->options().max_combination_inputs, options_.max_combinations));
    MESHAE_ASSIGN_OR_RETURN(*bits, PositionBits(request->draco()));
    return absl::OkStatus();
  };
  return AnswerItemStream(setup_, "Combine", context, check,
                          [this, request, bits](const CancelCheck& cancel, std::vector<pb::DecodedItem>* items) {
                            return ComputeCombination(*request, *bits, cancel, items);
                          });
}

grpc::ServerUnaryReactor* MeshaeServiceImpl::Match(grpc::CallbackServerContext* context,
                                                   const pb::MatchRequest* request, pb::MatchResponse* response) {
  auto check = [request]() -> absl::Status {
    if (request->model().version() < 0) return absl::InvalidArgumentError("model version < 0");
    return ParseMatchMethod(request->method()).status();
  };
  return AnswerUnary(
      setup_, "Match", context, RunOn::kPool, check,
      [this, request, response](const CancelCheck& cancel) -> absl::Status {
        const auto t0 = Clock::now();
        MESHAE_ASSIGN_OR_RETURN(const IngestedMesh source,
                                MeshFromProto(request->source(), options_.convert, "source"));
        MESHAE_ASSIGN_OR_RETURN(const IngestedMesh target,
                                MeshFromProto(request->target(), options_.convert, "target"));
        const double decode_input = SecondsSince(t0);
        MESHAE_RETURN_IF_ERROR(cancel());
        MESHAE_ASSIGN_OR_RETURN(const MatchMethod method, ParseMatchMethod(request->method()));
        MESHAE_ASSIGN_OR_RETURN(MatchResult result, latent_->Match(source, target, request->model().name(),
                                                                   request->model().version(), cancel, method));
        response->mutable_target_to_source()->Assign(result.target_to_source.begin(), result.target_to_source.end());
        response->set_fmap_rows(static_cast<int32_t>(result.C_source_to_target.rows()));
        response->set_fmap_cols(static_cast<int32_t>(result.C_source_to_target.cols()));
        if (request->include_functional_map()) FunctionalMapToProto(result.C_source_to_target, response);
        MatchQualityToProto(result.quality, response->mutable_quality());
        response->set_method(result.method);
        TimingsToProto(result.seconds, decode_input, 0, response->mutable_timings());
        return absl::OkStatus();
      },
      RequestCost(request->ByteSizeLong()));
}

}  // namespace meshae::server
