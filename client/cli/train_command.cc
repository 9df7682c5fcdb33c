// meshae train --name NAME (--dataset DIR | --server-dataset NAME) [--maps gt|axiomatic] [--k1 N --k2 N]
//              [--split S] [--detail none|template] [--kind linear|autoencoder|global-pooling] [--wait]
//              autoencoder: [--pooling spectral|global] [--epochs N] [--latent-features F] [--width C]
//              [--blocks N] [--lr X] [--lr-step-epochs N] [--lr-gamma X] [--distance-loss-weight X] [--seed N]
//              [--dropout] [--dropout-probability P] [--augment-rotation x|y|z] [--augment-scale S]
//              [--weight-average D] [--k-eig N]
//              (0 or absent: the server's defaults, docs/design.md section 7)
//              [--retry-seconds 120]
//        meshae train --resume OPERATION_ID [--wait]: continue an INTERRUPTED operation (same id) from its last
//              epoch checkpoint, with the settings and data it was started with
// A Train the server refuses as busy (its queue full) or that cannot connect is sent again with backoff for up to
// --retry-seconds (0: not retried), with a line per wait on stderr; any other answer, and any answer that may come
// after the server accepted the job, ends the command (Client::Train with RetryOptions, client/retry_policy.h).
// Prints the operation id at once. --wait follows the job (WatchOperation) with a progress bar on stderr and
// exits non-zero when it fails or is cancelled. --dataset uploads a local dataset directory (client/meshae_client.h).
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/cli/cli_common.h"

namespace meshae::cli {

using client::AutoencoderOptionsData;
using client::Client;
using client::OperationData;
using client::TrainRequestData;

namespace {

struct TrainArgs {
  TrainRequestData request;
  bool wait = false;
  double upload_deadline_seconds = 600;
  double distance_loss_weight = -1;  // -1: not given
  double retry_seconds = 120;
};

int RunTrain(const GlobalOptions& global, TrainArgs args) {
  if (args.request.name.empty() && args.request.resume_operation.empty()) {
    return Fail("train", absl::InvalidArgumentError("--name is required (or --resume OPERATION_ID)"));
  }
  absl::StatusOr<std::unique_ptr<Client>> client = MakeClient(global);
  if (!client.ok()) return Fail("train", client.status());
  args.request.deadline = std::chrono::milliseconds(static_cast<int64_t>(args.upload_deadline_seconds * 1000));
  if (!args.request.local_dataset_dir.empty()) {
    std::fprintf(stderr, "meshae: train: uploading %s\n", args.request.local_dataset_dir.c_str());
  }
  client::RetryOptions retry;
  retry.max_retry_time = std::chrono::milliseconds(static_cast<int64_t>(args.retry_seconds * 1000));
  absl::StatusOr<OperationData> op = (*client)->Train(args.request, retry, [](const client::RetryWait& wait) {
    std::fprintf(stderr, "meshae: train: %s (%s)\n", client::DescribeRetryWait(wait).c_str(),
                 std::string(wait.status.message()).c_str());
  });
  if (!op.ok()) return Fail("train", op.status());
  std::printf("%s\n", op->id.c_str());
  std::fflush(stdout);
  if (!args.wait) return 0;

  ProgressBar bar("train " + (args.request.name.empty() ? op->model_name : args.request.name));
  absl::StatusOr<OperationData> last = (*client)->WatchOperation(op->id, [&bar](const OperationData& o) {
    // loss: the server sends -1 (or 0) when the stage has none.
    std::string suffix = absl::StrCat(o.state == "RUNNING" ? "" : o.state + " ", o.stage);
    if (o.epochs > 0) absl::StrAppend(&suffix, " epoch ", o.epoch, "/", o.epochs);
    if (o.loss > 0) absl::StrAppend(&suffix, absl::StrFormat(" loss %.4g", o.loss));
    absl::StrAppend(&suffix, " elapsed ", FormatSeconds(o.elapsed_seconds));
    if (o.eta_seconds >= 0 && !o.done) absl::StrAppend(&suffix, " ETA ", FormatSeconds(o.eta_seconds));
    bar.Update(o.step, o.total_steps, suffix);
  });
  bar.Finish();
  if (!last.ok()) return Fail("train: watching operation " + op->id, last.status());
  if (last->state == "SUCCEEDED") {
    std::printf("model %s version %lld (%s)\n", last->result_model.c_str(),
                static_cast<long long>(last->result_version), FormatSeconds(last->elapsed_seconds).c_str());
    return 0;
  }
  absl::StatusCode code = last->state == "CANCELLED" ? absl::StatusCode::kCancelled
                                                     : static_cast<absl::StatusCode>(last->error_code);
  if (code == absl::StatusCode::kOk) code = absl::StatusCode::kUnknown;
  return Fail(absl::StrCat("train: operation ", op->id, " ", last->state),
              absl::Status(code, last->error_message.empty() ? last->state : last->error_message));
}

}  // namespace

void RegisterTrainCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* cmd = app.add_subcommand("train", "start a training job (prints the operation id)");
  auto args = std::make_shared<TrainArgs>();
  TrainRequestData& r = args->request;
  cmd->add_option("--name", r.name, "model name (a new version of it is published); required unless --resume");
  auto* local = cmd->add_option("--dataset", r.local_dataset_dir, "local dataset directory to upload")
                    ->check(CLI::ExistingDirectory);
  auto* remote = cmd->add_option("--server-dataset", r.server_dataset, "dataset NAME under the server's data root");
  local->excludes(remote);
  remote->excludes(local);
  auto* resume = cmd->add_option("--resume", r.resume_operation,
                                 "continue an INTERRUPTED operation (its server stopped) from its last checkpoint: "
                                 "its own settings and data are used");
  resume->excludes(local);
  resume->excludes(remote);
  cmd->add_option("--maps", r.maps, "gt, axiomatic or learned maps (learned: with --matcher-model, or a matcher trained first with --matcher-*)")
      ->check(CLI::IsMember({"gt", "axiomatic", "learned"}));
  cmd->add_option("--matcher-model", r.matcher_model, "with --maps learned: the server's matcher model to reuse (empty: train one first)");
  client::MatcherOptionsData& m = r.matcher;
  cmd->add_option("--matcher-epochs", m.epochs, "the matcher (kind matcher, or --maps learned without --matcher-model): epochs (0: 60)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--matcher-width", m.width, "matcher: DiffusionNet width (0: 128)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--matcher-blocks", m.blocks, "matcher: DiffusionNet blocks (0: 4)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--matcher-features", m.features, "matcher: output features (0: 128)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--matcher-k", m.k, "matcher: functional map size (0: 50)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--shapes-per-step", m.shapes_per_step, "matcher: shapes per step (0: 4)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--matcher-lr", m.learning_rate, "matcher: Adam learning rate (0: 1e-3)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--coupling-weight", m.coupling_weight, "matcher: coupling term weight (0: off)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--matcher-seed", m.seed, "matcher: seed of weights, groups and dropout");
  cmd->add_option("--k1", r.k1, "spectral basis size (0: the dataset's default, 48; GALLOP 33)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--k2", r.k2, "latent basis size (0: the dataset's default, 45; GALLOP 26)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--split", r.split, "split name (server dataset: its train shapes; upload: its test shapes held out)");
  cmd->add_option("--detail", r.detail, "linear codec decoder detail")->check(CLI::IsMember({"none", "template"}));
  // Not checked here: the server knows its kinds and answers an unknown one with the list (a thin client needs no
  // change when the server gains a kind).
  cmd->add_option("--kind", r.kind, "model kind: linear (default), autoencoder, global-pooling, matcher, ...");
  AutoencoderOptionsData& ae = r.autoencoder;
  cmd->add_option("--pooling", ae.pooling, "autoencoder pooling (default spectral: a k2 x F code; global: 1 x F)")
      ->check(CLI::IsMember({"spectral", "global"}));
  cmd->add_option("--epochs", ae.epochs, "autoencoder training epochs (0: server default 150)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--latent-features", ae.latent_features, "autoencoder latent features F (0: 22)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--width", ae.width, "DiffusionNet width (0: 128)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--blocks", ae.blocks, "DiffusionNet blocks (0: 4)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--lr", ae.learning_rate, "Adam learning rate (0: 1e-3)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--lr-step-epochs", ae.lr_step_epochs, "learning rate x gamma every N epochs (0: 50)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--lr-gamma", ae.lr_gamma, "learning rate decay (0: 0.7; 1: constant)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--distance-loss-weight", args->distance_loss_weight,
                  "lambda of the distance loss (default: 0 with ground-truth maps, 10 otherwise)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--distance-form", ae.distance_loss_form,
                  "distances of the distance loss: squared (the server's default, the paper's) or euclidean")
      ->check(CLI::IsMember({"squared", "euclidean"}));
  cmd->add_option("--loss-reduction", ae.loss_reduction,
                  "reduce the loss terms by mean (the server's default) or sum (the paper's Frobenius norms)")
      ->check(CLI::IsMember({"mean", "sum"}));
  cmd->add_option("--seed", ae.seed, "autoencoder seed (weights, shuffles)");
  cmd->add_flag("--dropout", ae.dropout, "autoencoder dropout (default off)");
  cmd->add_option("--dropout-probability", ae.dropout_probability,
                  "probability of each dropout layer, in [0, 1) (0: the server's 0.5); turns --dropout on")
      ->check(CLI::Range(0.0, 1.0))
      ->each([args](const std::string&) { args->request.autoencoder.dropout = true; });
  cmd->add_flag("--xyz-in-code", ae.xyz_in_code,
               "autoencoder: the code's last 3 features are the input's xyz, pooled (the linear codec's code; "
               "default off)");
  cmd->add_option("--augment-rotation", ae.augment_rotation_axis,
                  "turn each training input by a random angle about this axis (x, y or z; default off)")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_option("--augment-scale", ae.augment_scale,
                  "autoencoder: stretch training inputs along x, y, z by random factors in [1/(1+S), 1+S] "
                  "(default off)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--weight-average", ae.weight_average_decay,
                  "autoencoder: publish a moving average of the weights with this decay per step, e.g. 0.999 "
                  "(default off)")
      ->check(CLI::Range(0.0, 0.999999));
  cmd->add_option("--matmul-precision", ae.matmul_precision,
                  "autoencoder: precision of the network's products while training, float32 (default) or bfloat16 "
                  "(faster on CPUs with AMX / AVX-512 BF16)")
      ->check(CLI::IsMember({"float32", "bfloat16"}));
  cmd->add_option("--k-eig", ae.k_eig, "eigenpairs DiffusionNet diffuses with (0: 128)")->check(CLI::NonNegativeNumber);
  cmd->add_flag("--wait", args->wait, "follow the job with a progress bar; exit non-zero unless it succeeds");
  cmd->add_option("--upload-deadline-seconds", args->upload_deadline_seconds, "deadline of the Train call itself")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--retry-seconds", args->retry_seconds,
                  "keep sending a Train the server refuses as busy (or cannot take: connection refused) for up to "
                  "this long, with backoff; 0: give up at once")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([&global, &exit_code, args] {
    if (args->request.local_dataset_dir.empty() && args->request.server_dataset.empty() &&
        args->request.resume_operation.empty()) {
      std::fprintf(stderr, "train: one of --dataset, --server-dataset or --resume is required\n");
      exit_code = 2;
      return;
    }
    if (args->distance_loss_weight >= 0) args->request.autoencoder.distance_loss_weight = args->distance_loss_weight;
    exit_code = RunTrain(global, *args);
  });
}

}  // namespace meshae::cli
