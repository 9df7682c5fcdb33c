// Draco streams for the codec tests that EncodeDraco never writes: raw float positions, raw or entropy-coded
// indices, extra per-corner attributes, NaN coordinates. Built with Draco's own encoder, so they are streams Draco
// itself considers valid; the tests then patch or cut them. Shared by draco_codec_test.cc and
// draco_hostile_corpus_test.cc (which is also compiled into the ASan binary).
#pragma once

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/mesh/tri_mesh.h"
#include "draco/compression/config/compression_shared.h"
#include "draco/compression/expert_encode.h"
#include "draco/core/encoder_buffer.h"
#include "draco/core/varint_encoding.h"
#include "draco/mesh/mesh.h"

namespace meshae::draco_test {

struct StreamOptions {
  int method = draco::MESH_SEQUENTIAL_ENCODING;
  int position_bits = 0;               // 0: positions are stored as raw floats
  bool compress_connectivity = false;  // sequential only: entropy-coded rather than raw indices
  int speed = 5;                       // Draco's 0 (smallest) .. 10 (fastest)
  // Per-corner attributes besides positions (a normal, then generics), each with seams along every face edge
  // whose corners differ, so that edgebreaker encodes an attribute connectivity for each.
  int extra_attributes = 0;
};

inline std::unique_ptr<draco::Mesh> ToDracoMesh(const TriMesh& mesh, int extra_attributes) {
  const uint32_t nv = static_cast<uint32_t>(mesh.num_vertices()), nf = static_cast<uint32_t>(mesh.num_faces());
  auto owned = std::make_unique<draco::Mesh>();
  draco::Mesh& out = *owned;
  out.SetNumFaces(nf);
  out.set_num_points(3 * nf);  // one point per corner; DeduplicatePointIds merges them back below
  draco::GeometryAttribute position;
  position.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, 12, 0);
  draco::PointAttribute* positions = out.attribute(out.AddAttribute(position, false, nv));
  for (uint32_t v = 0; v < nv; ++v) {
    const float xyz[3] = {static_cast<float>(mesh.V(v, 0)), static_cast<float>(mesh.V(v, 1)),
                          static_cast<float>(mesh.V(v, 2))};
    positions->SetAttributeValue(draco::AttributeValueIndex(v), xyz);
  }
  std::vector<draco::PointAttribute*> extras;
  for (int a = 0; a < extra_attributes; ++a) {
    draco::GeometryAttribute extra;
    extra.Init(a == 0 ? draco::GeometryAttribute::NORMAL : draco::GeometryAttribute::GENERIC, nullptr, 3,
               draco::DT_FLOAT32, false, 12, 0);
    draco::PointAttribute* values = out.attribute(out.AddAttribute(extra, false, 3 * nf));
    for (uint32_t c = 0; c < 3 * nf; ++c) {
      const float value[3] = {static_cast<float>(c % 7), static_cast<float>((c + a) % 5), 1.0f};
      values->SetAttributeValue(draco::AttributeValueIndex(c), value);
    }
    extras.push_back(values);
  }
  for (uint32_t f = 0; f < nf; ++f) {
    draco::Mesh::Face face;
    for (int c = 0; c < 3; ++c) {
      face[c] = draco::PointIndex(3 * f + c);
      positions->SetPointMapEntry(face[c], draco::AttributeValueIndex(static_cast<uint32_t>(mesh.F(f, c))));
      for (draco::PointAttribute* values : extras) {
        values->SetPointMapEntry(face[c], draco::AttributeValueIndex(3 * f + c));
      }
    }
    out.SetFace(draco::FaceIndex(f), face);
  }
  out.DeduplicatePointIds();
  return owned;
}

inline std::string EncodeWithDraco(const draco::Mesh& mesh, const StreamOptions& options) {
  draco::ExpertEncoder encoder(mesh);
  encoder.SetEncodingMethod(options.method);
  encoder.SetSpeedOptions(options.speed, options.speed);
  encoder.options().SetGlobalBool("compress_connectivity", options.compress_connectivity);
  for (int a = 0; a < mesh.num_attributes(); ++a) {
    const bool is_position = mesh.attribute(a)->attribute_type() == draco::GeometryAttribute::POSITION;
    const int bits = is_position ? options.position_bits : 10;
    if (bits > 0) encoder.SetAttributeQuantization(a, bits);
  }
  draco::EncoderBuffer buffer;
  const draco::Status status = encoder.EncodeToBuffer(&buffer);
  EXPECT_TRUE(status.ok()) << status.error_msg_string();
  return std::string(buffer.data(), buffer.size());
}

inline std::string Stream(const TriMesh& mesh, const StreamOptions& options) {
  return EncodeWithDraco(*ToDracoMesh(mesh, options.extra_attributes), options);
}

// The 11-byte header of a mesh stream as Draco 1.5.5 writes it.
inline std::string Header(int method, uint8_t major = 2, uint8_t minor = 2, uint16_t flags = 0) {
  std::string h = "DRACO";
  h += static_cast<char>(major);
  h += static_cast<char>(minor);
  h += static_cast<char>(draco::TRIANGULAR_MESH);
  h += static_cast<char>(method);
  h += static_cast<char>(flags & 0xff);
  h += static_cast<char>(flags >> 8);
  return h;
}

inline std::string Varint(uint32_t value) {
  draco::EncoderBuffer buffer;
  draco::EncodeVarint(value, &buffer);
  return std::string(buffer.data(), buffer.size());
}

inline std::string Float(float value) {
  std::string bytes(sizeof(value), '\0');
  std::memcpy(bytes.data(), &value, sizeof(value));
  return bytes;
}

}  // namespace meshae::draco_test
