// meshae::client without a server: CODE.json round trip and refusals, batch input listing, client creation, the
// UNAVAILABLE path and the upload quantisation default.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "client/meshae_client.h"
#include "wire/draco_wire.h"

namespace meshae::client {
namespace {

namespace fs = std::filesystem;

CodeFile SampleCode() {
  CodeFile file;
  file.code.model = "toy";
  file.code.model_version = 3;
  file.code.rows = 2;
  file.code.cols = 3;
  file.code.values = {0.1f, -2.5f, 3.0e-8f, 1.0e20f, -0.0f, 7.0f / 3.0f};
  file.template_category = "dog";
  file.normalization = Normalization{{0.25, -1.5, 1.0 / 3.0}, 0.7};
  return file;
}

fs::path TempDir(const std::string& name) {
  fs::path dir = fs::temp_directory_path() / ("meshae_client_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(CodeFileTest, JsonRoundTripIsExact) {
  const CodeFile in = SampleCode();
  absl::StatusOr<std::string> text = CodeFileToJson(in);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<CodeFile> out = CodeFileFromJson(*text);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->code.model, "toy");
  EXPECT_EQ(out->code.model_version, 3);
  EXPECT_EQ(out->code.rows, 2);
  EXPECT_EQ(out->code.cols, 3);
  EXPECT_EQ(out->code.values, in.code.values);  // bit-exact floats
  EXPECT_EQ(out->template_category, "dog");
  ASSERT_TRUE(out->normalization.has_value());
  EXPECT_EQ(out->normalization->center[0], 0.25);
  EXPECT_EQ(out->normalization->center[1], -1.5);
  EXPECT_EQ(out->normalization->center[2], 1.0 / 3.0);
  EXPECT_EQ(out->normalization->scale, 0.7);
}

TEST(CodeFileTest, OptionalFieldsMayBeAbsent) {
  CodeFile in = SampleCode();
  in.template_category.clear();
  in.normalization.reset();
  absl::StatusOr<std::string> text = CodeFileToJson(in);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->find("normalization"), std::string::npos);
  absl::StatusOr<CodeFile> out = CodeFileFromJson(*text);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_TRUE(out->template_category.empty());
  EXPECT_FALSE(out->normalization.has_value());
}

TEST(CodeFileTest, FileRoundTrip) {
  const fs::path dir = TempDir("file");
  const std::string path = (dir / "code.json").string();
  ASSERT_TRUE(WriteCodeFile(path, SampleCode()).ok());
  absl::StatusOr<CodeFile> out = ReadCodeFile(path);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->code.values, SampleCode().code.values);
  EXPECT_EQ(ReadCodeFile((dir / "missing.json").string()).status().code(), absl::StatusCode::kNotFound);
  fs::remove_all(dir);
}

const char* const kGood =
    R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
        "values": [1.0, 2.0]})";

TEST(CodeFileTest, AcceptsMinimalFile) { EXPECT_TRUE(CodeFileFromJson(kGood).ok()); }

TEST(CodeFileTest, RefusesMalformedFiles) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"not json", "not valid JSON"},
      {"[1, 2]", "not a JSON object"},
      {R"({"format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2, "values": [1, 2]})",
       "\"format\" is missing"},
      {R"({"format": "other", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, 2]})", "\"format\""},
      {R"({"format": "meshae-code", "format_version": 2, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, 2]})", "\"format_version\""},
      {R"({"format": "meshae-code", "format_version": 1, "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, 2]})", "\"model\" is missing"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "rows": 1, "cols": 2, "values": [1, 2]})",
       "\"model_version\" is missing"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "cols": 2,
           "values": [1, 2]})", "\"rows\" is missing"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2})",
       "\"values\" is missing"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 2, "cols": 2,
           "values": [1, 2]})", "rows * cols = 4"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 0, "cols": 2,
           "values": []})", "\"rows\""},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, null]})", "entry 1"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, "2"]})", "entry 1"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, 1e300]})", "finite float"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, 2], "extra": 1})", "\"extra\""},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, 2], "normalization": {"center": [0, 0], "scale": 1}})", "center"},
      {R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,
           "values": [1, 2], "normalization": {"center": [0, 0, 0], "scale": -1}})", "scale"},
  };
  for (const auto& [text, message] : cases) {
    absl::StatusOr<CodeFile> file = CodeFileFromJson(text);
    EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument) << text;
    EXPECT_THAT(std::string(file.status().message()), testing::HasSubstr(message)) << text;
  }
}

TEST(CodeFileTest, WriterRefusesInvalidCodes) {
  CodeFile bad = SampleCode();
  bad.code.values.pop_back();
  EXPECT_EQ(CodeFileToJson(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = SampleCode();
  bad.code.values[2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(CodeFileToJson(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = SampleCode();
  bad.code.values[0] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(ValidateLatentCode(bad.code).code(), absl::StatusCode::kInvalidArgument);
}

void Touch(const fs::path& p) { std::ofstream(p) << "x\n"; }

TEST(BatchInputsTest, DirectoryListsMeshFilesSorted) {
  const fs::path dir = TempDir("dir");
  Touch(dir / "b.obj");
  Touch(dir / "a.ply");
  Touch(dir / "c.OFF");
  Touch(dir / "notes.txt");
  fs::create_directories(dir / "sub.obj");  // a directory, not a mesh file
  absl::StatusOr<std::vector<std::string>> inputs = ListBatchInputs(dir.string());
  ASSERT_TRUE(inputs.ok()) << inputs.status();
  EXPECT_THAT(*inputs, testing::ElementsAre((dir / "a.ply").string(), (dir / "b.obj").string(),
                                            (dir / "c.OFF").string()));
  const fs::path empty = TempDir("empty");
  EXPECT_EQ(ListBatchInputs(empty.string()).status().code(), absl::StatusCode::kInvalidArgument);
  fs::remove_all(dir);
  fs::remove_all(empty);
}

TEST(BatchInputsTest, ListFileSkipsBlankAndCommentLines) {
  const fs::path dir = TempDir("list");
  const fs::path list = dir / "inputs.txt";
  std::ofstream(list) << "# meshes\n/data/x.obj\n\n   \n  /data/y.ply  \n#/data/skipped.off\nrel/z.off\n";
  absl::StatusOr<std::vector<std::string>> inputs = ListBatchInputs(list.string());
  ASSERT_TRUE(inputs.ok()) << inputs.status();
  EXPECT_THAT(*inputs, testing::ElementsAre("/data/x.obj", "/data/y.ply", "rel/z.off"));
  std::ofstream(dir / "comments.txt") << "# nothing\n\n";
  EXPECT_EQ(ListBatchInputs((dir / "comments.txt").string()).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ListBatchInputs((dir / "missing").string()).status().code(), absl::StatusCode::kNotFound);
  fs::remove_all(dir);
}

TEST(ClientTest, CreateRefusesBadOptions) {
  ClientOptions options;
  EXPECT_EQ(Client::Create(options).status().code(), absl::StatusCode::kInvalidArgument);
  options.target = "127.0.0.1:1";
  options.tls_ca_file = "/nonexistent/ca.pem";
  EXPECT_EQ(Client::Create(options).status().code(), absl::StatusCode::kInvalidArgument);  // CA without TLS
  options.tls = true;
  EXPECT_EQ(Client::Create(options).status().code(), absl::StatusCode::kNotFound);
}

TEST(ClientTest, UnreachableServerIsUnavailableAfterRetries) {
  ClientOptions options;
  options.target = "127.0.0.1:1";  // nothing listens on port 1
  options.max_attempts = 3;
  options.initial_backoff = std::chrono::milliseconds(10);
  options.deadline = std::chrono::milliseconds(5000);
  absl::StatusOr<std::unique_ptr<Client>> client = Client::Create(options);
  ASSERT_TRUE(client.ok()) << client.status();
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<bool> health = (*client)->Health();
  EXPECT_EQ(health.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(health.status().message()), testing::HasSubstr("after 3 attempts"));
  EXPECT_EQ((*client)->ListModels().status().code(), absl::StatusCode::kUnavailable);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_EQ(StatusCodeName(absl::StatusCode::kUnavailable), "UNAVAILABLE");
}

// The public header spells the wire's default as a literal, so that it need not include wire/.
TEST(ClientTest, UploadPositionBitsDefaultIsTheWires) {
  EXPECT_EQ(ClientOptions{}.upload_position_bits, wire::kDefaultPositionBits);
}

TEST(ClientTest, OversizedUploadIsRefusedBeforeSending) {
  ClientOptions options;
  options.target = "127.0.0.1:1";
  options.max_message_bytes = 1000;
  absl::StatusOr<std::unique_ptr<Client>> client = Client::Create(options);
  ASSERT_TRUE(client.ok());
  TriMesh mesh;
  const int n = 200;
  mesh.V.resize(n, 3);
  mesh.F.resize(n - 2, 3);
  for (int i = 0; i < n; ++i) mesh.V.row(i) << std::cos(i * 0.1), std::sin(i * 0.1), i * 0.01;
  for (int i = 0; i + 2 < n; ++i) mesh.F.row(i) << i, i + 1, i + 2;
  absl::StatusOr<EncodeResult> result = (*client)->Encode(mesh, "m");
  EXPECT_EQ(result.status().code(), absl::StatusCode::kResourceExhausted) << result.status();
}

}  // namespace
}  // namespace meshae::client
