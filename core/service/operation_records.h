// Training operations that outlive the process that ran them (docs/design.md section 9.3). One directory, shared
// by every server on a model store (<store>/.operations):
//
//   <id>.json   the record: the operation's status, where its data is, and the front end's own copy of the request
//               (opaque bytes), written atomically on every change of state or stage and every few seconds of
//               progress
//   <id>.lock   flocked by the process that owns the operation while it is pending or running
//   <id>/       the operation's files: dataset/ (an uploaded dataset, moved here) and checkpoints/
//
// An operation whose record says pending or running but whose lock nobody holds was abandoned by a process that
// died: it is reported INTERRUPTED (and its record rewritten so), and may be claimed again to resume it. Records of
// ended operations are kept for GetOperation (the newest `retained` of them, and none older than `max_age`); their
// files are removed when they end.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/service/operation_status.h"

namespace meshae {

// What an operation's record holds besides its status: enough to run it again.
struct OperationRecord {
  OperationStatus status;
  std::string owner;                // "<host>-<pid>" of the process that last ran it (for messages)
  std::string updated_utc;
  std::string dataset_dir;          // where its data is (for an upload: <id>/dataset)
  std::string dataset_description;  // how errors name the data
  bool owns_dataset = false;        // the dataset is the operation's own (an upload) and goes with it
  std::string front_end_request;    // opaque: what the front end needs to make the request again
};

// Holding one means owning the operation (its lock). Released on destruction.
class OperationLease {
 public:
  explicit OperationLease(int fd) : fd_(fd) {}
  ~OperationLease();
  OperationLease(const OperationLease&) = delete;
  OperationLease& operator=(const OperationLease&) = delete;

 private:
  int fd_;
};

struct OperationRecordsOptions {
  int retained = 256;                                    // ended records kept, newest first
  std::chrono::hours max_age = std::chrono::hours(24 * 7);  // ended and interrupted records older are removed
};

class OperationRecords {
 public:
  // Creates `dir` when missing (its parent must exist).
  static absl::StatusOr<std::unique_ptr<OperationRecords>> Open(const std::string& dir,
                                                                OperationRecordsOptions options = {});

  // A new, unused operation id: "op-<UTC yyyymmddThhmmss>-<8 hex digits>", so ids sort by creation and never
  // repeat across restarts or servers.
  static std::string NewId();
  // InvalidArgument unless `id` has the shape NewId makes (it becomes a file name).
  static absl::Status CheckId(const std::string& id);

  // Takes the lock of the new operation `id` and makes its files directory. AlreadyExists when the id is in use.
  absl::StatusOr<std::unique_ptr<OperationLease>> Create(const std::string& id);
  // Takes the lock of an interrupted (or abandoned) operation to resume it: FailedPrecondition when its record
  // says it ended otherwise, or another process still runs it; NotFound for an unknown id.
  absl::StatusOr<std::pair<std::unique_ptr<OperationLease>, OperationRecord>> ClaimInterrupted(const std::string& id);

  // Writes the record atomically. The caller holds the operation's lease.
  absl::Status Write(const OperationRecord& record);
  // The record of `id`, with an abandoned one reported (and rewritten) as INTERRUPTED. NotFound naming the id.
  absl::StatusOr<OperationRecord> Read(const std::string& id);

  // The operation's own files directory (<dir>/<id>).
  std::string FilesDirectory(const std::string& id) const;
  // Removes the operation's files directory (when it ended); the record stays.
  void RemoveFiles(const std::string& id);
  // Removes the lock file of an ended operation (after its record says so; the holder's lease stays valid).
  void RemoveLock(const std::string& id);
  // Removes the record and everything of the operation.
  void Remove(const std::string& id);

  // At start: reports every abandoned operation as INTERRUPTED (returned, oldest first) and removes ended records
  // beyond the retention, with their files.
  std::vector<OperationRecord> Recover();

  const std::string& directory() const { return dir_; }

 private:
  OperationRecords(std::string dir, OperationRecordsOptions options) : dir_(std::move(dir)), options_(options) {}
  std::string RecordPath(const std::string& id) const;
  std::string LockPath(const std::string& id) const;
  // Reads and parses the record file, without the abandonment check.
  absl::StatusOr<OperationRecord> ReadFile(const std::string& id) const;
  // When the record is not ended and its lock is free: marks it interrupted (under the lock) and returns it so.
  absl::StatusOr<OperationRecord> ReportIfAbandoned(OperationRecord record);

  const std::string dir_;
  const OperationRecordsOptions options_;
};

// "running" and so on (the names the records use), and back; InvalidArgument for an unknown name.
absl::StatusOr<OperationState> ParseOperationState(const std::string& name);

}  // namespace meshae
