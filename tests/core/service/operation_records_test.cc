// OperationRecords: records written and read back, an operation whose owner is gone reported INTERRUPTED (its
// record rewritten so), one whose owner lives left alone, the claim of an interrupted operation, and the retention
// of ended records at start.
#include "core/service/operation_records.h"

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/common/file_util.h"
#include "tests/testing/scratch_dir.h"

namespace meshae {
namespace {

using ::testing::HasSubstr;

OperationRecord RunningRecord(const std::string& id) {
  OperationRecord r;
  r.status.id = id;
  r.status.model_name = "shapes";
  r.status.state = OperationState::kRunning;
  r.status.stage = "training";
  r.status.epoch = 3;
  r.status.epochs = 10;
  r.status.loss = 0.25;
  r.status.created_utc = "2026-12-24T10:00:00Z";
  r.status.revision = 7;
  r.dataset_dir = "/data/set";
  r.dataset_description = "server dataset 'set'";
  r.front_end_request = std::string("\x00\x01 bytes\xff", 9);
  return r;
}

std::unique_ptr<OperationRecords> Open(const std::string& dir, OperationRecordsOptions options = {}) {
  auto records = OperationRecords::Open(dir, options);
  EXPECT_TRUE(records.ok()) << records.status();
  return std::move(records).value();
}

TEST(OperationRecordsTest, IdsAreUniqueAndChecked) {
  std::set<std::string> ids;
  for (int i = 0; i < 100; ++i) {
    const std::string id = OperationRecords::NewId();
    EXPECT_TRUE(OperationRecords::CheckId(id).ok()) << id;
    ids.insert(id);
  }
  EXPECT_EQ(ids.size(), 100u);
  for (const std::string& bad : std::vector<std::string>{"", "op-", "../op-1", "op-1/2", "op-1.json", "x-1",
                                                         std::string(80, 'o')}) {
    EXPECT_FALSE(OperationRecords::CheckId(bad).ok()) << bad;
  }
}

TEST(OperationRecordsTest, ARecordReadsBackAsWritten) {
  testing::ScratchDir scratch("operation_records_test");
  auto records = Open(scratch.Sub("ops"));
  const std::string id = OperationRecords::NewId();
  auto lease = records->Create(id);
  ASSERT_TRUE(lease.ok()) << lease.status();
  EXPECT_TRUE(std::filesystem::is_directory(records->FilesDirectory(id)));
  OperationRecord written = RunningRecord(id);
  written.status.error = absl::DataLossError("a reason");
  ASSERT_TRUE(records->Write(written).ok());
  const OperationRecord read = records->Read(id).value();  // the owner (this lease) lives: as written
  EXPECT_EQ(read.status.state, OperationState::kRunning);
  EXPECT_EQ(read.status.stage, "training");
  EXPECT_EQ(read.status.epoch, 3);
  EXPECT_EQ(read.status.loss, 0.25);
  EXPECT_EQ(read.status.revision, 7u);
  EXPECT_EQ(read.status.error, absl::DataLossError("a reason"));
  EXPECT_EQ(read.front_end_request, written.front_end_request);
  EXPECT_EQ(read.dataset_dir, "/data/set");
  EXPECT_FALSE(read.owner.empty());
  EXPECT_TRUE(absl::IsAlreadyExists(records->Create(id).status()));
  EXPECT_TRUE(absl::IsNotFound(records->Read(OperationRecords::NewId()).status()));
  EXPECT_TRUE(absl::IsNotFound(records->Read("../../etc/passwd").status()));
}

TEST(OperationRecordsTest, AnOperationWhoseOwnerIsGoneIsInterrupted) {
  testing::ScratchDir scratch("operation_records_test");
  const std::string dir = scratch.Sub("ops");
  const std::string id = OperationRecords::NewId();
  {
    auto records = Open(dir);
    auto lease = records->Create(id).value();
    ASSERT_TRUE(records->Write(RunningRecord(id)).ok());
  }  // the process "dies": its lock is released without the record ending
  auto records = Open(dir);
  const OperationRecord read = records->Read(id).value();
  EXPECT_EQ(read.status.state, OperationState::kInterrupted);
  EXPECT_TRUE(read.status.done());
  EXPECT_EQ(read.status.revision, 8u);
  EXPECT_THAT(std::string(read.status.error.message()), HasSubstr("epoch 3 of 10"));
  EXPECT_THAT(std::string(read.status.error.message()), HasSubstr("resume_operation " + id));
  // Rewritten: a reader that does not check the lock sees it too.
  EXPECT_THAT(ReadFileToString(dir + "/" + id + ".json").value(), HasSubstr("\"interrupted\""));
}

TEST(OperationRecordsTest, AClaimTakesAnInterruptedOperationOnly) {
  testing::ScratchDir scratch("operation_records_test");
  auto records = Open(scratch.Sub("ops"));
  const std::string id = OperationRecords::NewId();
  {
    auto lease = records->Create(id).value();
    ASSERT_TRUE(records->Write(RunningRecord(id)).ok());
    // Its owner lives: not claimable.
    const absl::Status held = records->ClaimInterrupted(id).status();
    EXPECT_TRUE(absl::IsFailedPrecondition(held)) << held;
  }
  auto claimed = records->ClaimInterrupted(id);
  ASSERT_TRUE(claimed.ok()) << claimed.status();
  EXPECT_EQ(claimed->second.status.id, id);
  // While claimed, a reader sees its owner alive: not reported interrupted again.
  EXPECT_EQ(records->Read(id).value().status.state, OperationState::kRunning);
  EXPECT_TRUE(absl::IsFailedPrecondition(records->ClaimInterrupted(id).status()));

  OperationRecord ended = claimed->second;
  ended.status.state = OperationState::kSucceeded;
  ASSERT_TRUE(records->Write(ended).ok());
  claimed->first.reset();
  const absl::Status succeeded = records->ClaimInterrupted(id).status();
  EXPECT_TRUE(absl::IsFailedPrecondition(succeeded)) << succeeded;
  EXPECT_THAT(std::string(succeeded.message()), HasSubstr("succeeded"));
}

TEST(OperationRecordsTest, RecoverReportsTheInterruptedAndKeepsTheNewestEnded) {
  testing::ScratchDir scratch("operation_records_test");
  const std::string dir = scratch.Sub("ops");
  OperationRecordsOptions options;
  options.retained = 2;
  std::vector<std::string> ended;
  std::string abandoned;
  {
    auto records = Open(dir, options);
    for (int i = 0; i < 4; ++i) {
      const std::string id = OperationRecords::NewId();
      auto lease = records->Create(id).value();
      OperationRecord r = RunningRecord(id);
      r.status.state = OperationState::kSucceeded;
      r.status.created_utc = "2026-12-24T10:00:0" + std::to_string(i) + "Z";
      ASSERT_TRUE(records->Write(r).ok());
      records->RemoveFiles(id);
      ended.push_back(id);
    }
    abandoned = OperationRecords::NewId();
    auto lease = records->Create(abandoned).value();
    ASSERT_TRUE(records->Write(RunningRecord(abandoned)).ok());
  }
  ASSERT_TRUE(WriteFileAtomically(dir + "/op-garbage.json", "{not json").ok());  // skipped, not fatal
  auto records = Open(dir, options);
  const std::vector<OperationRecord> interrupted = records->Recover();
  ASSERT_EQ(interrupted.size(), 1u);
  EXPECT_EQ(interrupted[0].status.id, abandoned);
  EXPECT_TRUE(std::filesystem::is_directory(records->FilesDirectory(abandoned)));  // kept for the resumption
  EXPECT_TRUE(absl::IsNotFound(records->Read(ended[0]).status()));
  EXPECT_TRUE(absl::IsNotFound(records->Read(ended[1]).status()));
  EXPECT_TRUE(records->Read(ended[2]).ok());
  EXPECT_TRUE(records->Read(ended[3]).ok());
}

TEST(OperationRecordsTest, DamagedRecordsAreRefusedNotThrown) {
  testing::ScratchDir scratch("operation_records_test");
  const std::string dir = scratch.Sub("ops");
  auto records = Open(dir);
  const std::vector<std::pair<std::string, std::string>> damaged = {
      {OperationRecords::NewId(), R"({"format": 5, "format_version": 1})"},
      {OperationRecords::NewId(), R"({"format": "meshae-operation", "format_version": "1"})"},
      {OperationRecords::NewId(), R"({"format": "meshae-operation", "format_version": 1, "id": 3})"},
      {OperationRecords::NewId(), "[" + std::string(100000, '[') + std::string(100001, ']')},
  };
  for (const auto& [id, text] : damaged) {
    ASSERT_TRUE(WriteFileAtomically(dir + "/" + id + ".json", text).ok());
    const absl::Status read = records->Read(id).status();
    EXPECT_TRUE(absl::IsDataLoss(read)) << text.substr(0, 60) << ": " << read;
  }
  EXPECT_TRUE(records->Recover().empty());  // skipped, logged, not fatal
}

}  // namespace
}  // namespace meshae
