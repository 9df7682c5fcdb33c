// meshae operation get|watch|cancel ID: the state of a training job (GetOperation, WatchOperation with a
// progress bar, CancelOperation). Prints the operation as JSON; watch exits non-zero unless the job succeeded.
#include <cstdio>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/cli/cli_common.h"

namespace meshae::cli {

using client::Client;
using client::OperationData;
using client::StatusCodeName;

namespace {

nlohmann::json OperationJson(const OperationData& o) {
  nlohmann::json j = {{"id", o.id},           {"state", o.state},
                      {"done", o.done},       {"stage", o.stage},
                      {"step", o.step},       {"total_steps", o.total_steps},
                      {"loss", o.loss},       {"eta_seconds", o.eta_seconds},
                      {"elapsed_seconds", o.elapsed_seconds},
                      {"model_name", o.model_name}, {"created_utc", o.created_utc}};
  if (o.error_code != 0) {
    j["error_code"] = StatusCodeName(static_cast<absl::StatusCode>(o.error_code));
    j["error_message"] = o.error_message;
  }
  if (!o.result_model.empty()) j["result"] = {{"name", o.result_model}, {"version", o.result_version}};
  return j;
}

int RunOperation(const GlobalOptions& global, const std::string& action, const std::string& id) {
  absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
  if (!client.ok()) return Fail("operation " + action, client.status());
  absl::StatusOr<OperationData> op;
  if (action == "get") {
    op = (*client)->GetOperation(id);
  } else if (action == "cancel") {
    op = (*client)->CancelOperation(id);
  } else {
    ProgressBar bar("operation " + id);
    op = (*client)->WatchOperation(id, [&bar](const OperationData& o) {
      std::string suffix = absl::StrCat(o.state, " ", o.stage, " elapsed ", FormatSeconds(o.elapsed_seconds));
      if (o.eta_seconds >= 0 && !o.done) absl::StrAppend(&suffix, " ETA ", FormatSeconds(o.eta_seconds));
      bar.Update(o.step, o.total_steps, suffix);
    });
    bar.Finish();
  }
  if (!op.ok()) return Fail(absl::StrCat("operation ", action, " ", id), op.status());
  std::printf("%s\n", OperationJson(*op).dump(2).c_str());
  return action == "watch" && op->state != "SUCCEEDED" ? 1 : 0;
}

}  // namespace

void RegisterOperationCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("operation", "state of a training job: get, watch or cancel");
  cmd->require_subcommand(1);
  for (const char* action : {"get", "watch", "cancel"}) {
    CLI::App* sub = cmd->add_subcommand(action, std::string(action) + " the operation ID");
    auto id = std::make_shared<std::string>();
    sub->add_option("id", *id, "operation id (printed by train)")->required();
    const std::string name = action;
    sub->callback([&global, &exit_code, id, name] { exit_code = RunOperation(global, name, *id); });
  }
}

}  // namespace meshae::cli
