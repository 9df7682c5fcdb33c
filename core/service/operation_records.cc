#include "core/service/operation_records.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <random>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/common/file_util.h"
#include "core/common/json_depth.h"
#include "core/common/quoted.h"
#include "core/common/status_macros.h"
#include "core/common/utc_time.h"
#include "spdlog/spdlog.h"

namespace meshae {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

constexpr char kFormat[] = "meshae-operation";
constexpr int kFormatVersion = 1;
constexpr int64_t kMaxRecordBytes = int64_t{64} << 20;  // the front end's request is small (uploads are on disk)

std::string ThisProcess() {
  char host[256] = {};
  ::gethostname(host, sizeof(host) - 1);
  return absl::StrCat(host, "-", ::getpid());
}

// flock(LOCK_EX | LOCK_NB) on `fd`: true when taken, false when another open file holds it.
absl::StatusOr<bool> TryLock(int fd, const std::string& path) {
  while (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    if (errno == EINTR) continue;
    if (errno == EWOULDBLOCK) return false;
    return absl::InternalError(absl::StrCat("cannot lock ", path, ": ", std::strerror(errno)));
  }
  return true;
}

Json StatusToJson(const absl::Status& s) {
  return Json{{"code", static_cast<int>(s.code())}, {"message", std::string(s.message())}};
}

absl::Status StatusFromJson(const Json& j) {
  const int code = j.value("code", 0);
  if (code <= 0 || code > 16) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(code), j.value("message", std::string()));
}

Json RecordToJson(const OperationRecord& r) {
  const OperationStatus& s = r.status;
  return Json{{"format", kFormat},
              {"format_version", kFormatVersion},
              {"id", s.id},
              {"model_name", s.model_name},
              {"state", OperationStateName(s.state)},
              {"stage", s.stage},
              {"step", s.step},
              {"total_steps", s.total_steps},
              {"epoch", s.epoch},
              {"epochs", s.epochs},
              {"loss", s.loss},
              {"eta_seconds", s.eta_seconds},
              {"elapsed_seconds", s.elapsed_seconds},
              {"error", StatusToJson(s.error)},
              {"result_version", s.result_version},
              {"created_utc", s.created_utc},
              {"revision", s.revision},
              {"resumptions", s.resumptions},
              {"owner", r.owner},
              {"updated_utc", r.updated_utc},
              {"dataset_dir", r.dataset_dir},
              {"dataset_description", r.dataset_description},
              {"owns_dataset", r.owns_dataset},
              {"front_end_request_base64", absl::Base64Escape(r.front_end_request)}};
}

absl::StatusOr<OperationRecord> RecordFromJson(const Json& j, const std::string& path) {
  // Compared as JSON values, so a field of the wrong type is a refusal, not an exception.
  if (!j.is_object() || !j.contains("format") || j.at("format") != Json(kFormat)) {
    return absl::DataLossError(absl::StrCat(path, " is not an operation record"));
  }
  if (!j.contains("format_version") || j.at("format_version") != Json(kFormatVersion)) {
    return absl::DataLossError(absl::StrCat(path, ": format_version ",
                                            Quoted(j.contains("format_version") ? j.at("format_version").dump() : "-"),
                                            ", this build reads ", kFormatVersion));
  }
  OperationRecord r;
  OperationStatus& s = r.status;
  try {
    s.id = j.at("id").get<std::string>();
    s.model_name = j.at("model_name").get<std::string>();
    MESHAE_ASSIGN_OR_RETURN(s.state, ParseOperationState(j.at("state").get<std::string>()));
    s.stage = j.at("stage").get<std::string>();
    s.step = j.at("step").get<int64_t>();
    s.total_steps = j.at("total_steps").get<int64_t>();
    s.epoch = j.at("epoch").get<int>();
    s.epochs = j.at("epochs").get<int>();
    s.loss = j.at("loss").get<double>();
    s.eta_seconds = j.at("eta_seconds").get<double>();
    s.elapsed_seconds = j.at("elapsed_seconds").get<double>();
    s.error = StatusFromJson(j.at("error"));
    s.result_version = j.at("result_version").get<int64_t>();
    s.created_utc = j.at("created_utc").get<std::string>();
    s.revision = j.at("revision").get<uint64_t>();
    s.resumptions = j.at("resumptions").get<int>();
    r.owner = j.at("owner").get<std::string>();
    r.updated_utc = j.at("updated_utc").get<std::string>();
    r.dataset_dir = j.at("dataset_dir").get<std::string>();
    r.dataset_description = j.at("dataset_description").get<std::string>();
    r.owns_dataset = j.at("owns_dataset").get<bool>();
    if (!absl::Base64Unescape(j.at("front_end_request_base64").get<std::string>(), &r.front_end_request)) {
      return absl::DataLossError(absl::StrCat(path, ": front_end_request_base64 is not base64"));
    }
  } catch (const Json::exception& e) {
    return absl::DataLossError(absl::StrCat(path, " is damaged: ", e.what()));
  }
  return r;
}

// Seconds since the file was last written; 0 when it cannot be read.
double AgeSeconds(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return 0;
  return std::difftime(std::time(nullptr), st.st_mtime);
}

}  // namespace

const char* OperationStateName(OperationState state) {
  switch (state) {
    case OperationState::kPending: return "pending";
    case OperationState::kRunning: return "running";
    case OperationState::kSucceeded: return "succeeded";
    case OperationState::kFailed: return "failed";
    case OperationState::kCancelled: return "cancelled";
    case OperationState::kInterrupted: return "interrupted";
  }
  return "unknown";
}

absl::StatusOr<OperationState> ParseOperationState(const std::string& name) {
  for (OperationState s : {OperationState::kPending, OperationState::kRunning, OperationState::kSucceeded,
                           OperationState::kFailed, OperationState::kCancelled, OperationState::kInterrupted}) {
    if (name == OperationStateName(s)) return s;
  }
  return absl::InvalidArgumentError(absl::StrCat("unknown operation state ", Quoted(name)));
}

OperationLease::~OperationLease() {
  if (fd_ >= 0) ::close(fd_);  // drops the flock
}

absl::StatusOr<std::unique_ptr<OperationRecords>> OperationRecords::Open(const std::string& dir,
                                                                        OperationRecordsOptions options) {
  if (dir.empty()) return absl::InvalidArgumentError("operation records directory is empty");
  if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST) {
    return absl::InternalError(absl::StrCat("cannot create ", dir, ": ", std::strerror(errno)));
  }
  return std::unique_ptr<OperationRecords>(new OperationRecords(dir, options));
}

std::string OperationRecords::NewId() {
  const std::string utc = UtcTimestamp();  // 2026-12-24T18:51:45Z
  std::string compact;
  for (char c : utc) {
    if (c != '-' && c != ':' && c != 'Z') compact.push_back(c);
  }
  std::random_device rd;
  return absl::StrFormat("op-%s-%08x", compact, rd());
}

absl::Status OperationRecords::CheckId(const std::string& id) {
  bool ok = id.size() > 3 && id.size() <= 64 && id.compare(0, 3, "op-") == 0;
  for (char c : id) {
    ok = ok && ((c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '-');
  }
  if (!ok) return absl::InvalidArgumentError(absl::StrCat(Quoted(id), " is not an operation id (op-...)"));
  return absl::OkStatus();
}

std::string OperationRecords::RecordPath(const std::string& id) const { return absl::StrCat(dir_, "/", id, ".json"); }
std::string OperationRecords::LockPath(const std::string& id) const { return absl::StrCat(dir_, "/", id, ".lock"); }
std::string OperationRecords::FilesDirectory(const std::string& id) const { return absl::StrCat(dir_, "/", id); }

absl::StatusOr<std::unique_ptr<OperationLease>> OperationRecords::Create(const std::string& id) {
  MESHAE_RETURN_IF_ERROR(CheckId(id));
  const std::string lock = LockPath(id);
  const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) {
    if (errno == EEXIST) return absl::AlreadyExistsError(absl::StrCat("operation ", id, " exists"));
    return absl::InternalError(absl::StrCat("cannot create ", lock, ": ", std::strerror(errno)));
  }
  auto lease = std::make_unique<OperationLease>(fd);
  MESHAE_ASSIGN_OR_RETURN(const bool locked, TryLock(fd, lock));
  if (!locked) return absl::AlreadyExistsError(absl::StrCat("operation ", id, " is locked by another process"));
  const std::string files = FilesDirectory(id);
  if (::mkdir(files.c_str(), 0755) != 0 && errno != EEXIST) {
    return absl::InternalError(absl::StrCat("cannot create ", files, ": ", std::strerror(errno)));
  }
  return lease;
}

absl::Status OperationRecords::Write(const OperationRecord& record) {
  OperationRecord r = record;
  r.owner = ThisProcess();
  r.updated_utc = UtcTimestamp();
  return WriteFileAtomically(RecordPath(r.status.id), RecordToJson(r).dump());
}

absl::StatusOr<OperationRecord> OperationRecords::ReadFile(const std::string& id) const {
  const std::string path = RecordPath(id);
  absl::StatusOr<std::string> text = ReadFileToString(path, kMaxRecordBytes);
  if (!text.ok()) {
    if (absl::IsNotFound(text.status()) || !fs::exists(path)) {
      return absl::NotFoundError(absl::StrCat("no operation ", Quoted(id)));
    }
    return text.status();
  }
  if (absl::Status deep = CheckJsonDepth(*text, path.c_str()); !deep.ok()) return absl::DataLossError(deep.message());
  const Json j = Json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::DataLossError(absl::StrCat(path, " is not valid JSON"));
  MESHAE_ASSIGN_OR_RETURN(OperationRecord record, RecordFromJson(j, path));
  if (record.status.id != id) return absl::DataLossError(absl::StrCat(path, " holds operation ", Quoted(record.status.id)));
  return record;
}

absl::StatusOr<OperationRecord> OperationRecords::ReportIfAbandoned(OperationRecord record) {
  if (record.status.done()) return record;
  const std::string id = record.status.id;
  const std::string lock = LockPath(id);
  const int fd = ::open(lock.c_str(), O_RDWR | O_CLOEXEC);
  OperationLease lease(fd);  // closes it
  if (fd >= 0) {
    MESHAE_ASSIGN_OR_RETURN(const bool locked, TryLock(fd, lock));
    if (!locked) return record;  // its owner runs it
  } else if (errno != ENOENT) {
    return absl::InternalError(absl::StrCat("cannot open ", lock, ": ", std::strerror(errno)));
  }
  // Nobody owns it. Read again under the lock: it may have ended between the first read and the lock.
  MESHAE_ASSIGN_OR_RETURN(record, ReadFile(id));
  if (record.status.done()) return record;
  OperationStatus& s = record.status;
  const std::string where = s.state == OperationState::kPending ? "while queued"
                            : s.epochs > 0 ? absl::StrCat("in stage ", s.stage, ", epoch ", s.epoch, " of ", s.epochs)
                                           : absl::StrCat("in stage ", s.stage);
  s.state = OperationState::kInterrupted;
  s.error = absl::AbortedError(absl::StrCat("interrupted ", where, ": the server running it (", record.owner,
                                            ") stopped; Train with resume_operation ", id,
                                            " continues it from its last checkpoint"));
  s.eta_seconds = -1;
  ++s.revision;
  spdlog::warn("operation {} ({}) was interrupted {}", id, s.model_name, where);
  if (fd >= 0) {
    if (absl::Status w = Write(record); !w.ok()) spdlog::warn("cannot record operation {}: {}", id, w.ToString());
  }
  return record;
}

absl::StatusOr<OperationRecord> OperationRecords::Read(const std::string& id) {
  MESHAE_RETURN_IF_ERROR(CheckId(id).ok() ? absl::OkStatus()
                                          : absl::NotFoundError(absl::StrCat("no operation ", Quoted(id))));
  MESHAE_ASSIGN_OR_RETURN(OperationRecord record, ReadFile(id));
  return ReportIfAbandoned(std::move(record));
}

absl::StatusOr<std::pair<std::unique_ptr<OperationLease>, OperationRecord>> OperationRecords::ClaimInterrupted(
    const std::string& id) {
  MESHAE_RETURN_IF_ERROR(CheckId(id));
  MESHAE_ASSIGN_OR_RETURN(OperationRecord record, ReadFile(id));
  const auto refuse_ended = [&id](const OperationRecord& r) {
    return absl::FailedPreconditionError(absl::StrCat("operation ", id, " ", OperationStateName(r.status.state),
                                                      "; only an interrupted operation can be resumed"));
  };
  if (record.status.done() && record.status.state != OperationState::kInterrupted) return refuse_ended(record);
  const std::string lock = LockPath(id);
  const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return absl::InternalError(absl::StrCat("cannot open ", lock, ": ", std::strerror(errno)));
  auto lease = std::make_unique<OperationLease>(fd);
  MESHAE_ASSIGN_OR_RETURN(const bool locked, TryLock(fd, lock));
  if (!locked) {
    return absl::FailedPreconditionError(
        absl::StrCat("operation ", id, " is ", OperationStateName(record.status.state), " on ", record.owner));
  }
  MESHAE_ASSIGN_OR_RETURN(record, ReadFile(id));
  if (record.status.done() && record.status.state != OperationState::kInterrupted) return refuse_ended(record);
  return std::make_pair(std::move(lease), std::move(record));
}

void OperationRecords::RemoveFiles(const std::string& id) {
  // Costs only disk space when it fails; the record stands either way.
  (void)RemoveDirectoryRecursively(FilesDirectory(id));
}

void OperationRecords::RemoveLock(const std::string& id) { ::unlink(LockPath(id).c_str()); }

void OperationRecords::Remove(const std::string& id) {
  RemoveFiles(id);
  RemoveLock(id);
  ::unlink(RecordPath(id).c_str());
}

std::vector<OperationRecord> OperationRecords::Recover() {
  std::vector<OperationRecord> interrupted;
  std::vector<std::pair<std::string, OperationRecord>> ended;  // (created, record)
  const double max_age = std::chrono::duration<double>(options_.max_age).count();
  std::error_code ec;
  for (fs::directory_iterator it(dir_, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= 5 || name.substr(name.size() - 5) != ".json") continue;
    const std::string id = name.substr(0, name.size() - 5);
    if (!CheckId(id).ok()) continue;
    absl::StatusOr<OperationRecord> record = Read(id);
    if (!record.ok()) {
      spdlog::warn("operation records: skipping {}: {}", name, record.status().ToString());
      continue;
    }
    if (AgeSeconds(RecordPath(id)) > max_age && record->status.done()) {
      Remove(id);
      continue;
    }
    if (record->status.state == OperationState::kInterrupted) {
      interrupted.push_back(*std::move(record));
    } else if (record->status.done()) {
      ended.emplace_back(record->status.created_utc, *std::move(record));
    }
  }
  std::sort(ended.begin(), ended.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (size_t i = static_cast<size_t>(std::max(0, options_.retained)); i < ended.size(); ++i) {
    Remove(ended[i].second.status.id);
  }
  std::sort(interrupted.begin(), interrupted.end(),
            [](const OperationRecord& a, const OperationRecord& b) { return a.status.created_utc < b.status.created_utc; });
  return interrupted;
}

}  // namespace meshae
