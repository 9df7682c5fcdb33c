// meshae_fuzz_seed_writer OUT_DIR: writes the seed corpus of every fuzz target into OUT_DIR/<target>/ (scripts/fuzz
// --seeds writes fuzz/corpus/). Valid seeds come from meshae's own writers, so that the fuzzer starts from files the
// readers accept (EncodeMesh, EncodeDraco, CodeFileToJson, SerializeParameters; a manifest with the store's fields
// and real checksums); a few hand-written ones show it the variants the writers never produce (polygons, comments,
// colours, big-endian PLY, edgebreaker Draco), and a few broken ones the refusals. Everything stays a few hundred
// bytes: small seeds are what the fuzzer mutates fastest.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <unistd.h>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "absl/status/statusor.h"
#include "client/meshae_client.h"
#include "core/common/content_hash.h"
#include "core/mesh/draco_codec.h"
#include "core/mesh/mesh_ingest.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/primitives.h"
#include "core/mesh/tri_mesh.h"
#include "core/nn/mesh_autoencoder.h"
#include "core/nn/parameter_io.h"
#include "core/store/model_store.h"
#include "draco/compression/config/compression_shared.h"
#include "draco/compression/expert_encode.h"
#include "draco/core/encoder_buffer.h"
#include "draco/mesh/mesh.h"
#include "fuzz/fuzz_fixtures.h"
#include "fuzz/fuzz_network.h"
#include "spdlog/spdlog.h"

namespace meshae::fuzz {
namespace {

namespace fs = std::filesystem;

fs::path out_root;

// What a target's reader says of a seed: seeds named "broken_*" must be refused, the others accepted, so that a
// change to a reader that makes a seed pointless is noticed when the seeds are written.
using SeedReader = std::function<absl::Status(const std::string& bytes)>;

void Write(const std::string& target, const std::string& name, const std::string& bytes, const SeedReader& reader) {
  const absl::Status read = reader(bytes);
  const bool broken = name.rfind("broken_", 0) == 0;
  if (read.ok() == broken) {
    std::fprintf(stderr, "seed %s/%s: %s\n", target.c_str(), name.c_str(),
                 broken ? "a broken seed is accepted" : read.ToString().c_str());
    std::exit(1);
  }
  const fs::path dir = out_root / target;
  fs::create_directories(dir);
  std::FILE* f = std::fopen((dir / name).c_str(), "wb");
  if (f == nullptr || std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size() || std::fclose(f) != 0) {
    std::fprintf(stderr, "cannot write %s\n", (dir / name).c_str());
    std::exit(1);
  }
}

SeedReader MeshReader(MeshFormat format) {
  return [format](const std::string& bytes) { return DecodeMesh(bytes, format).status(); };
}

template <class T>
T OrDie(absl::StatusOr<T> value) {
  if (!value.ok()) {
    std::fprintf(stderr, "%s\n", value.status().ToString().c_str());
    std::exit(1);
  }
  return *std::move(value);
}

TriMesh Tetrahedron() {
  TriMesh mesh;
  mesh.V.resize(4, 3);
  mesh.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  mesh.F.resize(4, 3);
  mesh.F << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return mesh;
}

TriMesh Cube() {
  TriMesh mesh;
  mesh.V.resize(8, 3);
  mesh.V << -0.5, -0.5, -0.5, 0.5, -0.5, -0.5, 0.5, 0.5, -0.5, -0.5, 0.5, -0.5, -0.5, -0.5, 0.5, 0.5, -0.5, 0.5,
      0.5, 0.5, 0.5, -0.5, 0.5, 0.5;
  mesh.F.resize(12, 3);
  mesh.F << 0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4, 2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3;
  return mesh;
}

std::string Encode(const TriMesh& mesh, MeshFormat format, bool binary = false, int precision = 17) {
  MeshWriteOptions options;
  options.binary = binary;
  options.ascii_precision = precision;
  return OrDie(EncodeMesh(mesh, format, options));
}

std::string Prefix(const std::string& bytes, double fraction) {
  return bytes.substr(0, static_cast<size_t>(bytes.size() * fraction));
}

void OffSeeds() {
  const std::string t = "off_reader_fuzz";
  const SeedReader reader = MeshReader(MeshFormat::kOff);
  const auto write = [&](const std::string& name, const std::string& bytes) { Write(t, name, bytes, reader); };
  write("tetrahedron.off", Encode(Tetrahedron(), MeshFormat::kOff));
  write("cube.off", Encode(Cube(), MeshFormat::kOff, false, 6));
  write("cube_quads_colours.off",
        "COFF\n# a cube of quads, RGBA vertex colours\n8 6 12\n"
        "-1 -1 -1 255 0 0 255\n1 -1 -1 0 255 0 255\n1 1 -1 0 0 255 255\n-1 1 -1 9 9 9 255\n"
        "-1 -1 1 1 2 3 4\n1 -1 1 5 6 7 8\n1 1 1 1 1 1 1\n-1 1 1 0 0 0 0\n"
        "4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 2 3 7 6\n4 1 2 6 5\n4 0 4 7 3 0.5 0.5 0.5\n");
  write("normals_texture.off",
        "STNOFF 4 2 0\n0 0 0 0 0 1 0 0\n1 0 0 0 0 1 1 0\n1 1 0 0 0 1 1 1\n0 1 0 0 0 1 0 1\n3 0 1 2\n3 0 2 3\n");
  write("broken_truncated.off", Prefix(Encode(Tetrahedron(), MeshFormat::kOff), 0.6));
  write("broken_counts.off", "OFF\n2000000 1 0\n0 0 0\n3 0 0 0\n");
  write("broken_index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
}

void ObjSeeds() {
  const std::string t = "obj_reader_fuzz";
  const SeedReader reader = MeshReader(MeshFormat::kObj);
  const auto write = [&](const std::string& name, const std::string& bytes) { Write(t, name, bytes, reader); };
  write("tetrahedron.obj", Encode(Tetrahedron(), MeshFormat::kObj));
  write("cube.obj", Encode(Cube(), MeshFormat::kObj, false, 6));
  write("quads_slashes_relative.obj",
        "# quads with texture and normal indices\nmtllib none.mtl\no square\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1.0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\ng top\ns off\nusemtl m\n"
        "f 1/1/1 2/2/1 3/3/1 4//1\nv 0 0 1 0.5 0.5 0.5\nf -1 -4 -3\nl 1 2\n");
  write("broken_zero_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
  write("broken_forward_reference.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n");
  write("broken_number.obj", "v 0 0 0\nv 1 0 0\nv 0 1 nan(0x7)\nf 1 2 3\n");
}

// A big-endian binary PLY with float coordinates, an extra vertex property, a uint-counted int list, and an
// element the reader skips: what EncodePly (little-endian doubles) never writes.
std::string BigEndianPly() {
  std::string out =
      "ply\nformat binary_big_endian 1.0\ncomment hand-made\nelement vertex 4\nproperty float x\nproperty float y\n"
      "property float z\nproperty uchar red\nelement face 2\nproperty list uint int vertex_indices\n"
      "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n";
  auto put = [&](uint32_t v, int bytes) {
    for (int i = bytes - 1; i >= 0; --i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  };
  const float xyz[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.25f}};
  for (const auto& v : xyz) {
    for (float c : v) {
      uint32_t bits;
      std::memcpy(&bits, &c, 4);
      put(bits, 4);
    }
    put(200, 1);
  }
  for (const int f : {0, 1}) {
    put(3, 4);
    put(0, 4);
    put(f + 1, 4);
    put(f + 2, 4);
  }
  put(0, 4);
  put(2, 4);
  return out;
}

void PlySeeds() {
  const std::string t = "ply_reader_fuzz";
  const SeedReader reader = MeshReader(MeshFormat::kPly);
  const auto write = [&](const std::string& name, const std::string& bytes) { Write(t, name, bytes, reader); };
  write("tetrahedron_ascii.ply", Encode(Tetrahedron(), MeshFormat::kPly));
  write("tetrahedron_binary_le.ply", Encode(Tetrahedron(), MeshFormat::kPly, true));
  write("square_binary_be.ply", BigEndianPly());
  write("quads_extra_properties_ascii.ply",
        "ply\nformat ascii 1.0\nobj_info made by hand\nelement vertex 5\nproperty double x\nproperty double y\n"
        "property double z\nproperty float nx\nproperty list uchar float tex\nelement face 2\n"
        "property uchar flags\nproperty list ushort uint vertex_index\nend_header\n"
        "0 0 0 1 2 0.5 0.5\n1 0 0 1 0\n1 1 0 1 1 7\n0 1 0 1 0\n0.5 0.5 1 1 0\n1 4 0 1 2 3\n0 3 0 1 4\n");
  write("broken_counts.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 1000000\nproperty double x\nproperty double y\n"
        "property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0000");
  write("broken_truncated_binary.ply", Prefix(Encode(Tetrahedron(), MeshFormat::kPly, true), 0.8));
  write("broken_list_count.ply",
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n255 0 1 2\n");
}

void StlSeeds() {
  const std::string t = "stl_reader_fuzz";
  const SeedReader reader = MeshReader(MeshFormat::kStl);
  const auto write = [&](const std::string& name, const std::string& bytes) { Write(t, name, bytes, reader); };
  write("tetrahedron_ascii.stl", Encode(Tetrahedron(), MeshFormat::kStl));
  write("tetrahedron_binary.stl", Encode(Tetrahedron(), MeshFormat::kStl, true));
  write("cube_binary.stl", Encode(Cube(), MeshFormat::kStl, true));
  write("broken_truncated_ascii.stl", Prefix(Encode(Tetrahedron(), MeshFormat::kStl), 0.7));
  std::string wrong_size = Encode(Tetrahedron(), MeshFormat::kStl, true);
  wrong_size.push_back('\0');
  write("broken_size_binary.stl", wrong_size);
}

// A triangle whose positions Draco stores as bool, one of them the byte 3 (what draco_reader_fuzz found; Draco's
// own encoder writes it, raw): meshae refuses bool positions.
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
  draco::ExpertEncoder encoder(mesh);
  encoder.SetEncodingMethod(draco::MESH_SEQUENTIAL_ENCODING);
  draco::EncoderBuffer buffer;
  if (!encoder.EncodeToBuffer(&buffer).ok()) {
    std::fprintf(stderr, "Draco cannot encode the bool-positions seed\n");
    std::exit(1);
  }
  return std::string(buffer.data(), buffer.size());
}

void DracoSeeds() {
  const std::string t = "draco_reader_fuzz";
  const SeedReader reader = [](const std::string& bytes) {
    return IngestDraco(bytes, MeshIngestPolicy{}).status();
  };
  const auto write = [&](const std::string& name, const std::string& bytes) { Write(t, name, bytes, reader); };
  DracoEncodeOptions sequential;
  sequential.compression_level = 0;
  DracoEncodeOptions edgebreaker;  // level 7, Draco's default speed
  DracoEncodeOptions coarse;
  coarse.compression_level = 10;
  coarse.position_quantization_bits = 8;
  const std::string tetra = OrDie(EncodeDraco(Tetrahedron(), sequential));
  write("tetrahedron_sequential.drc", tetra);
  write("cube_edgebreaker.drc", OrDie(EncodeDraco(Cube(), edgebreaker)));
  write("icosphere_edgebreaker_8bit.drc", OrDie(EncodeDraco(MakeIcosphere(1), coarse)));
  write("broken_truncated.drc", Prefix(tetra, 0.7));
  std::string flipped = tetra;
  flipped[flipped.size() / 2] ^= 0x5a;
  write("broken_flipped_byte.drc", flipped);
  write("broken_trailing_bytes.drc", tetra + "meshae");
  write("broken_bool_positions.drc", BoolPositions());
}

void CodeFileSeeds() {
  const std::string t = "code_file_fuzz";
  const SeedReader reader = [](const std::string& bytes) { return client::CodeFileFromJson(bytes).status(); };
  const auto write = [&](const std::string& name, const std::string& bytes) { Write(t, name, bytes, reader); };
  client::CodeFile full;
  full.code.model = "shapes";
  full.code.model_version = 3;
  full.code.rows = 2;
  full.code.cols = 3;
  full.code.values = {0.5f, -1.25f, 3e-8f, 1e30f, 0.0f, -7.0f};
  full.template_category = "cat";
  full.normalization = client::Normalization{{0.1, -0.2, 0.3}, 1.5};
  write("code_full.json", OrDie(client::CodeFileToJson(full)));
  client::CodeFile minimal;
  minimal.code.model = "m";
  minimal.code.rows = 1;
  minimal.code.cols = 1;
  minimal.code.values = {1.0f};
  write("code_minimal.json", OrDie(client::CodeFileToJson(minimal)));
  write("broken_shape.json",
        R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 2, "cols": 2,)"
        R"( "values": [1, 2, 3]})");
  write("broken_null_value.json",
        R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 2,)"
        R"( "values": [1, null]})");
  write("broken_normalization.json",
        R"({"format": "meshae-code", "format_version": 1, "model": "m", "model_version": 1, "rows": 1, "cols": 1,)"
        R"( "values": [1e39], "normalization": {"center": [0, 0], "scale": -1, "x": 0}})");
}

nlohmann::json Manifest(nlohmann::json files) {
  return {{"format", "meshae-model"},
          {"format_version", 1},
          {"name", "fuzz-model_1.0"},
          {"version", 2},
          {"kind", "autoencoder"},
          {"created_utc", "2024-05-01T12:00:00Z"},
          {"config", {{"k1", 48}, {"k2", 45}, {"maps", "gt"}, {"latent_features", 4}}},
          {"training", {{"dataset", "synthetic"}, {"epochs", {1.5, 1.25}}}},
          {"metrics", nlohmann::json::object()},
          {"files", std::move(files)}};
}

// Format version 2, as ModelStore::Publish writes it: the manifest carries the XXH3-128 of its own compact JSON
// without that key (core/store/model_store.cc). The seed check below notices if the store computes it otherwise.
nlohmann::json WithChecksum(nlohmann::json manifest) {
  manifest["format_version"] = 2;
  const std::string text = manifest.dump();
  manifest["manifest_xxh3_128"] = HashBytes(text.data(), text.size()).Hex();
  return manifest;
}

nlohmann::json Listed(const std::string& path, const std::string& contents) {
  return {{"path", path},
          {"bytes", contents.size()},
          {"xxh3_128", HashBytes(contents.data(), contents.size()).Hex()}};
}

// ReadAndVerifyModelDirectory on a directory that holds the seed as manifest.json, and with `listed_files` the two
// files model_manifest_files_fuzz writes beside it.
SeedReader ManifestReader(bool listed_files) {
  return [listed_files](const std::string& bytes) {
    const fs::path dir = fs::temp_directory_path() / ("meshae-seed-writer-" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir / "basis");
    const auto put = [&](const fs::path& path, const std::string& contents) {
      std::FILE* f = std::fopen(path.c_str(), "wb");
      if (f == nullptr || std::fwrite(contents.data(), 1, contents.size(), f) != contents.size() ||
          std::fclose(f) != 0) {
        std::fprintf(stderr, "cannot write %s\n", path.c_str());
        std::exit(1);
      }
    };
    if (listed_files) {
      put(dir / kListedWeightsPath, kListedWeights);
      put(dir / kListedBasisPath, kListedBasis);
    }
    put(dir / "manifest.json", bytes);
    const absl::Status status = ReadAndVerifyModelDirectory(dir.string(), ModelStoreOptions{}).status();
    fs::remove_all(dir);
    return status;
  };
}

void ManifestSeeds() {
  const std::string t = "model_manifest_fuzz";
  const SeedReader reader = ManifestReader(false);
  const auto write = [&](const std::string& name, const std::string& bytes) { Write(t, name, bytes, reader); };
  write("manifest.json", Manifest(nlohmann::json::array()).dump(2));
  write("manifest_v2.json", WithChecksum(Manifest(nlohmann::json::array())).dump(2));
  nlohmann::json changed = WithChecksum(Manifest(nlohmann::json::array()));
  changed["kind"] = "linear";
  write("broken_own_checksum.json", changed.dump(2));
  nlohmann::json unknown = Manifest(nlohmann::json::array());
  unknown["extra"] = true;
  write("broken_unknown_key.json", unknown.dump());
  nlohmann::json name = Manifest(nlohmann::json::array());
  name["name"] = "../up";
  name["format_version"] = 2;
  write("broken_name_version.json", name.dump());

  const std::string weights = kListedWeights, basis = kListedBasis;
  const std::string u = "model_manifest_files_fuzz";
  const SeedReader reader_listed = ManifestReader(true);
  const auto write_listed = [&](const std::string& name, const std::string& bytes) {
    Write(u, name, bytes, reader_listed);
  };
  write_listed("manifest.json",
               Manifest({Listed(kListedBasisPath, basis), Listed(kListedWeightsPath, weights)}).dump(2));
  write_listed("manifest_v2.json",
               WithChecksum(Manifest({Listed(kListedBasisPath, basis), Listed(kListedWeightsPath, weights)})).dump(2));
  nlohmann::json bad_hash = Manifest({Listed(kListedBasisPath, basis), Listed(kListedWeightsPath, "other")});
  bad_hash["files"][1]["bytes"] = weights.size();
  write_listed("broken_checksum.json", bad_hash.dump(2));
  write_listed("broken_unlisted.json", Manifest({Listed(kListedWeightsPath, weights)}).dump(2));
  write_listed("broken_path.json",
        Manifest({Listed("basis/../weights.bin", weights), Listed(kListedBasisPath, basis)}).dump(2));
}

void WeightsSeeds() {
  const std::string t = "weights_reader_fuzz";
  const SeedReader reader = [](const std::string& bytes) {
    nn::MeshAutoencoder network(FuzzNetworkOptions());
    return nn::LoadParameters(*network, bytes);
  };
  const auto write = [&](const std::string& name, const std::string& bytes) { Write(t, name, bytes, reader); };
  torch::manual_seed(1);
  nn::MeshAutoencoder network(FuzzNetworkOptions());
  const std::string valid = nn::SerializeParameters(*network);
  write("weights.bin", valid);
  write("broken_truncated.bin", Prefix(valid, 0.5));
  nn::MeshAutoencoderOptions wider = FuzzNetworkOptions();
  wider.width = 5;
  write("broken_shapes.bin", nn::SerializeParameters(*nn::MeshAutoencoder(wider)));
  std::string nan = valid;
  const float quiet_nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&nan[nan.size() - sizeof quiet_nan], &quiet_nan, sizeof quiet_nan);
  write("broken_nan.bin", nan);
}

}  // namespace
}  // namespace meshae::fuzz

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR (writes OUT_DIR/<target>/...)\n", argv[0]);
    return 2;
  }
  spdlog::set_level(spdlog::level::err);  // the readers' warnings about the seeds they accept are expected
  meshae::fuzz::out_root = argv[1];
  meshae::fuzz::OffSeeds();
  meshae::fuzz::ObjSeeds();
  meshae::fuzz::PlySeeds();
  meshae::fuzz::StlSeeds();
  meshae::fuzz::DracoSeeds();
  meshae::fuzz::CodeFileSeeds();
  meshae::fuzz::ManifestSeeds();
  meshae::fuzz::WeightsSeeds();
  return 0;
}
