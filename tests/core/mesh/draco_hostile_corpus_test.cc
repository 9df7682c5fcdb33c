// DecodeDraco against hostile bytes: a corpus generated in code (empty, every truncation, flipped header bytes,
// random mutations, random bytes, valid headers with garbage, crafted counts and attribute declarations, streams
// patched to hold out-of-range indices or NaN coordinates). Every entry must come back as a status, never a crash,
// and in bounded memory.
//
// This file is compiled twice: into mesh_test, where the corpus runs in a forked child under RLIMIT_AS with a
// peak-RSS check, and into draco_corpus_asan_test (ctest label asan, tests/core/mesh/CMakeLists.txt), where
// AddressSanitizer checks the accesses and its ASAN_OPTIONS turn any large allocation into a failure.
#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/match.h"
#include "core/mesh/draco_codec.h"
#include "core/mesh/primitives.h"
#include "tests/core/mesh/draco_test_streams.h"
#include "draco/compression/entropy/symbol_encoding.h"

#if defined(__SANITIZE_ADDRESS__)
#define MESHAE_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MESHAE_UNDER_ASAN 1
#endif
#endif

namespace meshae {
namespace {

using draco_test::Float;
using draco_test::Header;
using draco_test::Stream;
using draco_test::StreamOptions;
using draco_test::Varint;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

constexpr int kSequential = draco::MESH_SEQUENTIAL_ENCODING;
constexpr int kEdgebreaker = draco::MESH_EDGEBREAKER_ENCODING;

struct Entry {
  std::string name;
  std::string bytes;
  // False only for random mutations past the header: a flipped coordinate byte still decodes to a valid mesh.
  bool must_fail = true;
};

struct Base {
  std::string name;
  std::string bytes;
};

// Valid streams of every layout the decoder accepts, small enough to truncate at every length.
std::vector<Base> BaseStreams() {
  const TriMesh sphere = MakeIcosphere(1), grid = MakeGrid(4, 3);
  return {
      {"edgebreaker", EncodeDraco(sphere, {14, 7}).value()},
      {"edgebreaker_valence", EncodeDraco(MakeIcosphere(3), {11, 10}).value()},
      {"two_components", EncodeDraco(ConcatenateMeshes(sphere, grid), {12, 5}).value()},
      {"sequential_raw", EncodeDraco(grid, {12, 0}).value()},
      {"sequential_compressed", Stream(grid, {kSequential, 12, true})},
      {"sequential_float", Stream(grid, {kSequential, 0, false})},
      {"edgebreaker_float", Stream(sphere, {kEdgebreaker, 0, false, 5})},
      {"edgebreaker_attributes", Stream(sphere, {kEdgebreaker, 10, false, 5, 2})},
      {"sequential_attributes", Stream(MakeGrid(3, 3), {kSequential, 10, true, 5, 2})},
  };
}

std::string RandomBytes(std::mt19937& rng, size_t length) {
  std::uniform_int_distribution<int> byte(0, 255);
  std::string bytes(length, '\0');
  for (char& c : bytes) c = static_cast<char>(byte(rng));
  return bytes;
}

// Offset of the first raw index of a sequential stream with raw connectivity: header, two varints, method byte.
size_t FirstRawIndexOffset(const std::string& bytes) {
  size_t offset = 11;
  for (int varint = 0; varint < 2; ++varint) {
    while (static_cast<uint8_t>(bytes[offset]) & 0x80) ++offset;
    ++offset;
  }
  return offset + 1;
}

// A sequential stream whose connectivity is num_points / 3 degenerate faces (0, 0, 0), entropy-coded into a few
// bytes, then one attribute decoder declaring `num_attributes` float64 attributes of `num_components` components
// each, stored with `coder`, and zeros instead of values (Draco wants three bytes per face to follow). Draco 1.5.5
// sizes every attribute buffer from the point count and these declarations before reading a value, so a stream
// under a megabyte asks for gigabytes (docs/benchmarks.md, "Figures recorded from earlier measurements").
std::string AttributeBomb(uint32_t num_points, int num_attributes, uint8_t num_components, uint8_t coder) {
  const uint32_t num_faces = (num_points + 2) / 3;
  const std::vector<uint32_t> zeros(3 * size_t{num_faces}, 0);
  draco::EncoderBuffer indices;
  draco::EncodeSymbols(zeros.data(), static_cast<int>(zeros.size()), 1, nullptr, &indices);
  std::string s = Header(kSequential) + Varint(num_faces) + Varint(num_points) + '\0' +
                  std::string(indices.data(), indices.size());
  s += "\x01" + Varint(num_attributes);
  for (int a = 0; a < num_attributes; ++a) {
    s += std::string{static_cast<char>(draco::GeometryAttribute::POSITION), static_cast<char>(draco::DT_FLOAT64),
                     static_cast<char>(num_components), '\0'};
    s += Varint(a);
  }
  s += std::string(num_attributes, static_cast<char>(coder));
  return s + std::string(num_points, '\0');
}

// An edgebreaker connectivity header with the given counts and nothing after it but zeros.
std::string EdgebreakerCounts(uint32_t vertices, uint32_t faces, uint8_t attribute_data, uint32_t symbols,
                              uint32_t split_symbols = 0, uint32_t topology_splits = 0) {
  return Header(kEdgebreaker) + '\0' + Varint(vertices) + Varint(faces) + static_cast<char>(attribute_data) +
         Varint(symbols) + Varint(split_symbols) + Varint(topology_splits) + std::string(64, '\0');
}

std::string SequentialCounts(uint32_t faces, uint32_t points, uint8_t method) {
  return Header(kSequential) + Varint(faces) + Varint(points) + static_cast<char>(method) + std::string(64, '\0');
}

// A valid triangle whose positions Draco stores as bool, one of them the byte 3: Draco's conversion to double loads
// it as a bool, which is undefined for any byte but 0 and 1 (found by fuzz/draco_reader_fuzz under UBSan).
std::string BoolPositions() {
  draco::Mesh mesh;
  mesh.set_num_points(3);
  draco::GeometryAttribute position;
  position.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_BOOL, false, 3, 0);
  draco::PointAttribute* values = mesh.attribute(mesh.AddAttribute(position, true, 3));
  const uint8_t xyz[3][3] = {{0, 0, 0}, {3, 0, 0}, {0, 1, 0}};
  for (uint32_t v = 0; v < 3; ++v) values->SetAttributeValue(draco::AttributeValueIndex(v), xyz[v]);
  mesh.SetNumFaces(1);
  mesh.SetFace(draco::FaceIndex(0), {draco::PointIndex(0), draco::PointIndex(1), draco::PointIndex(2)});
  return draco_test::EncodeWithDraco(mesh, {kSequential, 0, false});
}

// The crafted entries, each aimed at one check; the named tests below assert which status each gets.
std::vector<Entry> CraftedEntries() {
  const std::string sequential_float = Stream(MakeGrid(4, 3), {kSequential, 0, false});
  std::string out_of_range = sequential_float;
  out_of_range[FirstRawIndexOffset(out_of_range)] = static_cast<char>(200);  // 20 points
  auto with_float = [&](float value) {
    std::string s = sequential_float;
    const std::string f = Float(value);
    s.replace(s.size() - 20 * 12, 4, f);  // the raw positions end the stream; patch the first coordinate
    return s;
  };
  TriMesh nan_mesh = MakeIcosphere(1);
  nan_mesh.V(3, 1) = std::numeric_limits<double>::quiet_NaN();
  constexpr uint32_t kHuge = 0xffffffffu;
  return {
      {"out_of_range_index", out_of_range},
      {"nan_coordinate", with_float(std::numeric_limits<float>::quiet_NaN())},
      {"inf_coordinate", with_float(std::numeric_limits<float>::infinity())},
      {"nan_mesh_edgebreaker", Stream(nan_mesh, {kEdgebreaker, 0, false, 5})},
      {"sequential_huge_counts", SequentialCounts(kHuge, kHuge, 1)},
      {"sequential_huge_faces", SequentialCounts(kHuge, 3, 0)},
      {"sequential_huge_points", SequentialCounts(1, kHuge, 0)},
      {"sequential_faces_without_bytes", SequentialCounts(4'000'000, 2'000'000, 0)},
      {"sequential_raw_faces_without_bytes", SequentialCounts(1000, 300, 1) + std::string(3000, '\0')},
      {"edgebreaker_huge_counts", EdgebreakerCounts(kHuge, kHuge, 255, kHuge, kHuge, kHuge)},
      {"edgebreaker_huge_vertices", EdgebreakerCounts(kHuge, 2, 0, 1)},
      {"edgebreaker_huge_faces", EdgebreakerCounts(3, kHuge, 0, kHuge)},
      {"edgebreaker_huge_topology_splits", EdgebreakerCounts(3, 1, 0, 1, 0, kHuge)},
      {"edgebreaker_255_attribute_data", EdgebreakerCounts(3, 1, 255, 1)},
      {"edgebreaker_seam_tables_at_caps", EdgebreakerCounts(2'000'000, 4'000'000, 15, 4'000'000)},
      {"edgebreaker_at_caps", EdgebreakerCounts(2'000'000, 4'000'000, 0, 4'000'000)},
      {"edgebreaker_more_symbols_than_faces", EdgebreakerCounts(3, 1, 0, 2)},
      {"edgebreaker_more_split_symbols_than_symbols", EdgebreakerCounts(3, 2, 0, 1, 2)},
      {"attribute_bomb_quantized", AttributeBomb(600'000, 1, 255, draco::SEQUENTIAL_ATTRIBUTE_ENCODER_QUANTIZATION)},
      {"attribute_bomb_integer", AttributeBomb(600'000, 1, 255, draco::SEQUENTIAL_ATTRIBUTE_ENCODER_INTEGER)},
      {"attribute_bomb_raw", AttributeBomb(600'000, 1, 255, draco::SEQUENTIAL_ATTRIBUTE_ENCODER_GENERIC)},
      {"attribute_bomb_many", AttributeBomb(1000, 200, 3, draco::SEQUENTIAL_ATTRIBUTE_ENCODER_QUANTIZATION)},
      {"bool_positions", BoolPositions()},
  };
}

std::vector<Entry> BuildCorpus() {
  std::vector<Entry> corpus = CraftedEntries();
  corpus.push_back({"empty", ""});
  std::mt19937 rng(20240501);
  std::uniform_int_distribution<int> byte(0, 255);
  for (const Base& base : BaseStreams()) {
    const std::string& b = base.bytes;
    for (size_t length = 0; length < b.size(); ++length) {
      corpus.push_back({base.name + "/truncated_" + std::to_string(length), b.substr(0, length)});
    }
    // Every byte of the header and of the connectivity counts after it, under several masks. Only a header byte
    // must make the stream fail: a changed count can still describe a smaller, valid mesh.
    for (size_t offset = 0; offset < std::min<size_t>(b.size(), 24); ++offset) {
      for (int mask : {0x01, 0x02, 0x10, 0x40, 0x80, 0xff}) {
        std::string mutated = b;
        mutated[offset] = static_cast<char>(mutated[offset] ^ mask);
        corpus.push_back({base.name + "/flip_" + std::to_string(offset) + "_" + std::to_string(mask), mutated,
                          offset < 11});
      }
    }
    std::uniform_int_distribution<size_t> position(11, b.size() - 1);
    for (int m = 0; m < 120; ++m) {
      std::string mutated = b;
      for (int k = 0; k <= m % 4; ++k) mutated[position(rng)] = static_cast<char>(byte(rng));
      corpus.push_back({base.name + "/mutated_" + std::to_string(m), mutated, false});
    }
    for (size_t keep : {size_t{11}, size_t{12}, size_t{16}}) {
      for (size_t tail : {0, 1, 7, 64, 300}) {
        corpus.push_back({base.name + "/header_" + std::to_string(keep) + "_garbage_" + std::to_string(tail),
                          b.substr(0, keep) + RandomBytes(rng, tail)});
      }
    }
  }
  for (int r = 0; r < 40; ++r) {
    const std::string tail = RandomBytes(rng, static_cast<size_t>(r * 13));
    corpus.push_back({"random_" + std::to_string(r), RandomBytes(rng, 11) + tail});
    corpus.push_back({"random_after_header_" + std::to_string(r), Header(r % 2) + tail});
  }
  return corpus;
}

// Runs every entry through the pre-check and the decoder; returns a line for each that misbehaved.
std::vector<std::string> RunCorpus(const std::vector<Entry>& corpus) {
  std::vector<std::string> failures;
  for (const Entry& entry : corpus) {
    PrecheckDracoHeader(entry.bytes).IgnoreError();  // must not crash either
    const absl::StatusOr<TriMesh> decoded = DecodeDraco(entry.bytes);
    if (decoded.ok()) {
      if (entry.must_fail) failures.push_back(entry.name + ": decoded");
      // The guarantee every caller relies on: whatever decodes passes the always-fatal checks.
      if (!ValidateMesh(*decoded).ok()) failures.push_back(entry.name + ": decoded an invalid mesh");
    } else if (absl::StrContains(decoded.status().message(), "out of memory") ||
               absl::StrContains(decoded.status().message(), "impossible size")) {
      // Caught, but only because the allocator refused: the checks before the decoder let a blowup through.
      failures.push_back(entry.name + ": " + decoded.status().ToString());
    }
  }
  return failures;
}

TEST(DracoHostileCorpusTest, CraftedEntriesGetTheirStatus) {
  const std::vector<Entry> crafted = CraftedEntries();
  const auto code_of = [&](const std::string& name) {
    for (const Entry& e : crafted) {
      if (e.name == name) return DecodeDraco(e.bytes).status();
    }
    return absl::NotFoundError(name);
  };
  EXPECT_THAT(code_of("out_of_range_index").message(), HasSubstr("index_out_of_range"));
  EXPECT_THAT(code_of("nan_coordinate").message(), HasSubstr("non_finite_coordinate"));
  EXPECT_THAT(code_of("inf_coordinate").message(), HasSubstr("non_finite_coordinate"));
  EXPECT_THAT(code_of("nan_mesh_edgebreaker").message(), HasSubstr("non_finite_coordinate"));
  for (const char* name : {"sequential_huge_counts", "sequential_huge_faces", "edgebreaker_huge_counts",
                           "edgebreaker_huge_faces"}) {
    EXPECT_EQ(code_of(name).code(), absl::StatusCode::kResourceExhausted) << name;
    EXPECT_THAT(code_of(name).message(), HasSubstr("4294967295 faces")) << name;
  }
  EXPECT_THAT(code_of("sequential_huge_points").message(), HasSubstr("4294967295 points"));
  EXPECT_THAT(code_of("edgebreaker_huge_vertices").message(), HasSubstr("4294967295 vertices"));
  EXPECT_THAT(code_of("edgebreaker_255_attribute_data").message(), HasSubstr("255 attribute connectivities"));
  EXPECT_THAT(code_of("edgebreaker_huge_topology_splits").message(), HasSubstr("topology splits"));
  EXPECT_THAT(code_of("edgebreaker_more_symbols_than_faces").message(), HasSubstr("symbols for 1 faces"));
  EXPECT_THAT(code_of("edgebreaker_more_split_symbols_than_symbols").message(), HasSubstr("split symbols"));
  EXPECT_THAT(code_of("sequential_faces_without_bytes").message(), HasSubstr("4000000 faces, but only 65 bytes"));
  EXPECT_THAT(code_of("sequential_raw_faces_without_bytes").message(), HasSubstr("raw indices"));
  EXPECT_EQ(code_of("edgebreaker_seam_tables_at_caps").code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(code_of("edgebreaker_seam_tables_at_caps").message(), HasSubstr("bytes to decode"));
  EXPECT_EQ(code_of("attribute_bomb_quantized").code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(code_of("attribute_bomb_quantized").message(), HasSubstr("1 attributes over 600000 values"));
  EXPECT_EQ(code_of("attribute_bomb_integer").code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(code_of("attribute_bomb_raw").message(), HasSubstr("raw attribute values"));
  EXPECT_THAT(code_of("attribute_bomb_many").message(), HasSubstr("200 attributes"));
  EXPECT_EQ(code_of("bool_positions").code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(code_of("bool_positions").message(), HasSubstr("type bool"));
  // Within every cap, so it reaches Draco, which allocates its decoding structures (how much: docs/benchmarks.md,
  // "Figures recorded from earlier measurements") and then fails on the missing data.
  EXPECT_EQ(code_of("edgebreaker_at_caps").code(), absl::StatusCode::kInvalidArgument);
}

TEST(DracoHostileCorpusTest, BaseStreamsDecode) {
  for (const Base& base : BaseStreams()) {
    EXPECT_TRUE(DecodeDraco(base.bytes).ok()) << base.name;
    if (base.name == "edgebreaker_valence") {
      EXPECT_EQ(base.bytes[11], draco::MESH_EDGEBREAKER_VALENCE_ENCODING);
    }
  }
}

#ifdef MESHAE_UNDER_ASAN

// ASan reserves terabytes of shadow address space, so RLIMIT_AS cannot apply; the ASAN_OPTIONS set by ctest
// (max_allocation_size_mb, hard_rss_limit_mb) make any large allocation abort this binary instead.
TEST(DracoHostileCorpusTest, EveryEntryFailsCleanly) {
  const std::vector<Entry> corpus = BuildCorpus();
  std::printf("%zu corpus entries\n", corpus.size());
  EXPECT_THAT(RunCorpus(corpus), IsEmpty());
}

#else

constexpr rlim_t kAddressSpaceLimit = rlim_t{2} << 30;
constexpr long kMaxPeakRssKb = 512 << 10;

long StatusFieldKb(const char* field) {
  FILE* f = std::fopen("/proc/self/status", "r");
  if (f == nullptr) return -1;
  char line[256];
  long kb = -1;
  while (std::fgets(line, sizeof(line), f)) {
    if (std::strncmp(line, field, std::strlen(field)) == 0) kb = std::atol(line + std::strlen(field));
  }
  std::fclose(f);
  return kb;
}

// Runs in the death-test child: an address-space limit makes any gigabyte allocation fail (and RunCorpus reports
// the resulting status), and the peak RSS, reset at the start, bounds what was actually touched.
[[noreturn]] void RunCorpusUnderLimits(const std::vector<Entry>& corpus) {
  const rlimit limit{kAddressSpaceLimit, kAddressSpaceLimit};
  if (setrlimit(RLIMIT_AS, &limit) != 0) std::_Exit(2);
  if (FILE* f = std::fopen("/proc/self/clear_refs", "w")) {  // resets VmHWM to the current RSS
    std::fputs("5", f);
    std::fclose(f);
  }
  const long rss_before = StatusFieldKb("VmRSS:");
  const std::vector<std::string> failures = RunCorpus(corpus);
  for (const std::string& failure : failures) std::fprintf(stderr, "%s\n", failure.c_str());
  const long peak_growth = StatusFieldKb("VmHWM:") - rss_before;
  std::fprintf(stderr, "%zu entries, %zu failures, peak RSS growth %ld KiB\n", corpus.size(), failures.size(),
               peak_growth);
  std::_Exit(failures.empty() && peak_growth < kMaxPeakRssKb ? 0 : 1);
}

TEST(DracoHostileCorpusTest, EveryEntryFailsCleanlyInBoundedMemory) {
  const std::vector<Entry> corpus = BuildCorpus();
  EXPECT_EXIT(RunCorpusUnderLimits(corpus), ::testing::ExitedWithCode(0), "peak RSS growth");
}

#endif

}  // namespace
}  // namespace meshae
