#include "core/mesh/draco_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <memory>
#include <new>
#include <stdexcept>
#include <type_traits>

#include "absl/strings/str_cat.h"
#include "core/common/status_macros.h"
#include "draco/compression/config/compression_shared.h"
#include "draco/compression/encode.h"
#include "draco/compression/mesh/mesh_edgebreaker_decoder.h"
#include "draco/compression/mesh/mesh_sequential_decoder.h"
#include "draco/core/decoder_buffer.h"
#include "draco/core/draco_types.h"
#include "draco/core/varint_decoding.h"
#include "draco/mesh/mesh.h"

namespace meshae {
namespace {

// Draco 1.5.5 writes mesh bitstream 2.2 and nothing else. It can still decode 1.x to 2.1, but those lay the
// connectivity header out differently (fixed-width counts, fields that moved or went away), so the declared counts
// could not be pre-checked by the same parse: older streams are refused rather than decoded unchecked.
constexpr uint8_t kBitstreamMajor = 2;
constexpr uint8_t kBitstreamMinor = 2;

// Attributes a stream may declare (position, normal, colours, texture coordinates, ...). Files carry a handful;
// each non-position attribute costs the edgebreaker decoder a seam table over every corner.
constexpr int kMaxAttributes = 16;

// Coarse per-element costs of Draco 1.5.5's decoding structures, for the estimate checked against
// DracoDecodeOptions::max_decoder_bytes. They are about twice the peak RSS measured over Draco's decodes of a large
// icosphere (sequential and edgebreaker, positions alone and with more attributes; docs/benchmarks.md, "Figures
// recorded from earlier measurements"); an estimate with margin, not an exact size.
constexpr int64_t kSequentialBytesPerFace = 40;     // faces, the entropy-decoded index buffer
constexpr int64_t kSequentialBytesPerPoint = 16;    // point sequence, attribute mapping
constexpr int64_t kEdgebreakerBytesPerCorner = 32;  // corner table, opposite corners, traversal state
constexpr int64_t kEdgebreakerBytesPerVertex = 32;  // vertex corners, hole flags, valences, encoding data
constexpr int64_t kSeamTableBytesPerCorner = 48;    // per non-position attribute: its own corner table
// Each decoded attribute component: the value itself, its int32 portable copy and the prediction scratch.
constexpr int64_t kAttributeScratchBytesPerComponent = 12;

// What the connectivity header declares, read without running the decoder.
struct DeclaredCounts {
  uint8_t method = 0;
  int64_t num_faces = 0;
  int64_t num_vertices = 0;        // points (sequential) or encoded vertices (edgebreaker)
  int64_t connectivity_bytes = 0;  // estimated decoder memory for the connectivity
};

absl::Status Truncated(const char* what) {
  return absl::InvalidArgumentError(absl::StrCat("Draco stream truncated in ", what));
}

absl::Status OverCap(const char* what, int64_t declared, int64_t cap) {
  return absl::ResourceExhaustedError(
      absl::StrCat("Draco stream declares ", declared, " ", what, ", over the cap of ", cap));
}

// The 11-byte header: "DRACO", major, minor, encoder type, encoder method, uint16 flags. Only metadata has a flag
// bit in bitstream 2.2; any other bit set is corruption.
absl::Status CheckHeader(draco::DecoderBuffer& in, uint8_t* method) {
  char magic[5];
  uint8_t major, minor, encoder_type;
  uint16_t flags;
  if (!in.Decode(magic, sizeof(magic)) || !in.Decode(&major) || !in.Decode(&minor) || !in.Decode(&encoder_type) ||
      !in.Decode(method) || !in.Decode(&flags)) {
    return Truncated("its 11-byte header");
  }
  if (std::memcmp(magic, "DRACO", sizeof(magic)) != 0) {
    return absl::InvalidArgumentError("not a Draco stream: the first 5 bytes are not \"DRACO\"");
  }
  if (major != kBitstreamMajor || minor != kBitstreamMinor) {
    return absl::InvalidArgumentError(absl::StrCat("unsupported Draco bitstream version ", int{major}, ".", int{minor},
                                                   " (only ", int{kBitstreamMajor}, ".", int{kBitstreamMinor},
                                                   ", written by Draco 1.5, is accepted)"));
  }
  if (encoder_type == draco::POINT_CLOUD) {
    return absl::InvalidArgumentError("Draco stream holds a point cloud, not a triangle mesh");
  }
  if (encoder_type != draco::TRIANGULAR_MESH) {
    return absl::InvalidArgumentError(absl::StrCat("unknown Draco geometry type ", int{encoder_type}));
  }
  if (*method != draco::MESH_SEQUENTIAL_ENCODING && *method != draco::MESH_EDGEBREAKER_ENCODING) {
    return absl::InvalidArgumentError(absl::StrCat("unknown Draco mesh encoding method ", int{*method}));
  }
  // Metadata sits between the header and the connectivity, so the counts below could only be reached by parsing
  // it (nested, variable-length entries); meshae has no use for it, so streams carrying it are refused.
  if (flags & METADATA_FLAG_MASK) {
    return absl::InvalidArgumentError("Draco stream carries metadata, which is not supported");
  }
  if (flags != 0) {
    return absl::InvalidArgumentError(absl::StrCat("unknown Draco header flags 0x", absl::Hex(flags)));
  }
  return absl::OkStatus();
}

// Layout (bitstream 2.2, MeshSequentialDecoder::DecodeConnectivity): varint faces, varint points, one byte for
// the connectivity method (0 entropy-coded indices, 1 raw indices), then the indices.
absl::Status CheckSequentialCounts(draco::DecoderBuffer& in, const MeshLimits& limits, DeclaredCounts* out) {
  uint32_t num_faces, num_points;
  if (!draco::DecodeVarint(&num_faces, &in) || !draco::DecodeVarint(&num_points, &in)) {
    return Truncated("the sequential connectivity header");
  }
  if (num_faces > limits.max_faces) return OverCap("faces", num_faces, limits.max_faces);
  if (num_points > limits.max_vertices) return OverCap("points", num_points, limits.max_vertices);
  if (num_faces == 0 || num_points == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco stream declares an empty mesh (", num_faces, " faces, ", num_points, " points)"));
  }
  // Two relations Draco 1.5.5 itself enforces here, checked before it runs so that the byte length bounds both
  // counts: at least three bytes follow per face, and there are no more points than corners.
  if (num_faces > in.remaining_size() / 3) {
    return absl::InvalidArgumentError(absl::StrCat("Draco stream declares ", num_faces, " faces, but only ",
                                                   in.remaining_size(), " bytes follow"));
  }
  if (num_points > int64_t{3} * num_faces) {
    return absl::InvalidArgumentError(absl::StrCat("Draco stream declares ", num_points, " points for ", num_faces,
                                                   " faces, more than their corners"));
  }
  uint8_t connectivity_method;
  if (!in.Decode(&connectivity_method)) return Truncated("the sequential connectivity header");
  if (connectivity_method > 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown Draco sequential connectivity method ", int{connectivity_method}));
  }
  if (connectivity_method == 1) {
    // Raw indices take a fixed minimum width that depends on the point count (one byte each below 256 points,
    // two below 65536, varints of at least one byte below 2^21, four bytes above), so the face count must fit
    // in the bytes that follow.
    const int64_t min_index_bytes = num_points < 256 ? 1 : num_points < (1 << 16) ? 2 : num_points < (1 << 21) ? 1 : 4;
    const int64_t needed = int64_t{3} * num_faces * min_index_bytes;
    if (needed > in.remaining_size()) {
      return absl::InvalidArgumentError(absl::StrCat("Draco stream declares ", num_faces,
                                                     " faces of raw indices, needing at least ", needed,
                                                     " bytes, but only ", in.remaining_size(), " follow"));
    }
  }
  out->num_faces = num_faces;
  out->num_vertices = num_points;
  out->connectivity_bytes = kSequentialBytesPerFace * num_faces + kSequentialBytesPerPoint * num_points;
  return absl::OkStatus();
}

// Layout (bitstream 2.2, MeshEdgebreakerDecoder::InitializeDecoder and MeshEdgebreakerDecoderImpl::
// DecodeConnectivity / DecodeHoleAndTopologySplitEvents): one byte for the traversal, varint encoded vertices,
// varint faces, one byte for the number of non-position attribute connectivities, varint symbols, varint split
// symbols, varint topology splits. The decoder sizes its corner table from these before reading any symbol.
absl::Status CheckEdgebreakerCounts(draco::DecoderBuffer& in, const MeshLimits& limits, DeclaredCounts* out) {
  uint8_t traversal;
  uint32_t num_vertices, num_faces, num_symbols, num_split_symbols, num_topology_splits;
  uint8_t num_attribute_data;
  if (!in.Decode(&traversal) || !draco::DecodeVarint(&num_vertices, &in) || !draco::DecodeVarint(&num_faces, &in) ||
      !in.Decode(&num_attribute_data) || !draco::DecodeVarint(&num_symbols, &in) ||
      !draco::DecodeVarint(&num_split_symbols, &in) || !draco::DecodeVarint(&num_topology_splits, &in)) {
    return Truncated("the edgebreaker connectivity header");
  }
  // The predictive traversal is deprecated: Draco 1.5.5 no longer writes it.
  if (traversal != draco::MESH_EDGEBREAKER_STANDARD_ENCODING && traversal != draco::MESH_EDGEBREAKER_VALENCE_ENCODING) {
    return absl::InvalidArgumentError(absl::StrCat("unsupported Draco edgebreaker traversal ", int{traversal}));
  }
  if (num_faces > limits.max_faces) return OverCap("faces", num_faces, limits.max_faces);
  if (num_vertices > limits.max_vertices) return OverCap("vertices", num_vertices, limits.max_vertices);
  if (num_attribute_data >= kMaxAttributes) {
    return OverCap("attribute connectivities", int{num_attribute_data}, kMaxAttributes - 1);
  }
  if (num_faces == 0 || num_vertices == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco stream declares an empty mesh (", num_faces, " faces, ", num_vertices, " vertices)"));
  }
  // Relations every stream the decoder accepts satisfies: each symbol adds one face, and the faces beyond the
  // symbols are interior start faces, at most one per component, each opened by a symbol; split symbols are
  // symbols; Draco itself refuses more topology splits than faces.
  const int64_t symbols = num_symbols;
  if (symbols > num_faces || num_faces > 2 * symbols) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco stream declares ", num_symbols, " edgebreaker symbols for ", num_faces, " faces"));
  }
  if (num_split_symbols > num_symbols) {
    return absl::InvalidArgumentError(absl::StrCat("Draco stream declares ", num_split_symbols,
                                                   " split symbols among ", num_symbols, " symbols"));
  }
  if (num_topology_splits > num_faces) {
    return absl::InvalidArgumentError(absl::StrCat("Draco stream declares ", num_topology_splits,
                                                   " topology splits for ", num_faces, " faces"));
  }
  const int64_t corners = int64_t{3} * num_faces;
  out->num_faces = num_faces;
  out->num_vertices = num_vertices;
  out->connectivity_bytes = kEdgebreakerBytesPerCorner * corners +
                            kEdgebreakerBytesPerVertex * (int64_t{num_vertices} + num_split_symbols) +
                            kSeamTableBytesPerCorner * corners * num_attribute_data;
  return absl::OkStatus();
}

absl::Status CheckDeclaredCounts(std::string_view bytes, const DracoDecodeOptions& options, DeclaredCounts* out) {
  draco::DecoderBuffer in;
  in.Init(bytes.data(), bytes.size());
  MESHAE_RETURN_IF_ERROR(CheckHeader(in, &out->method));
  MESHAE_RETURN_IF_ERROR(out->method == draco::MESH_SEQUENTIAL_ENCODING
                             ? CheckSequentialCounts(in, options.limits, out)
                             : CheckEdgebreakerCounts(in, options.limits, out));
  if (out->connectivity_bytes > options.max_decoder_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat("Draco stream declares ", out->num_faces, " faces and ",
                                                     out->num_vertices, " vertices, needing about ",
                                                     out->connectivity_bytes, " bytes to decode, over the cap of ",
                                                     options.max_decoder_bytes));
  }
  return absl::OkStatus();
}

// Runs Draco's own decoder for `Base` (sequential or edgebreaker) but stops before the attribute values are decoded
// if their declarations would make it allocate more than the budget. Draco sizes every attribute buffer from the
// point count and the declared component count and type before reading a single value, so a small stream could
// otherwise ask for gigabytes (an example: docs/benchmarks.md, "Figures recorded from earlier measurements"). The
// declarations sit right after the connectivity, which has been decoded (its size bounded by the header check) by
// the time DecodePointAttributes runs.
template <class Base>
class GuardedDecoder final : public Base {
 public:
  GuardedDecoder(int64_t budget_bytes, int64_t connectivity_bytes)
      : budget_bytes_(budget_bytes), connectivity_bytes_(connectivity_bytes) {}

  // Why DecodePointAttributes refused, OK when it did not.
  const absl::Status& guard_status() const { return guard_status_; }

 protected:
  bool DecodePointAttributes() override {
    guard_status_ = CheckAttributeDeclarations();
    return guard_status_.ok() && Base::DecodePointAttributes();
  }

 private:
  static constexpr bool kEdgebreaker = std::is_base_of_v<draco::MeshEdgebreakerDecoder, Base>;

  // Layout (PointCloudDecoder::DecodePointAttributes, AttributesDecoder::DecodeAttributesDecoderData and
  // SequentialAttributeDecodersController::DecodeAttributesDecoderData): one byte for the number of attribute
  // decoders; for edgebreaker three bytes per decoder (attribute data id, element type, traversal method); then per
  // decoder a varint attribute count, per attribute four bytes (type, data type, components, normalized) and a
  // varint unique id, and finally one byte per attribute for its value coder.
  absl::Status CheckAttributeDeclarations() {
    draco::DecoderBuffer in = *this->buffer();  // a copy: the real decoder reads the same bytes again
    uint8_t num_decoders;
    if (!in.Decode(&num_decoders)) return Truncated("the attribute declarations");
    if (num_decoders == 0) return absl::InvalidArgumentError("Draco stream declares no attributes");
    if (kEdgebreaker) {
      if (in.remaining_size() < 3 * num_decoders) return Truncated("the attribute declarations");
      in.Advance(3 * num_decoders);
    }

    // Draco allocates each attribute for every point, and edgebreaker's per-vertex attributes for every vertex of
    // its corner table; the larger of the two bounds the value count.
    int64_t num_values = this->point_cloud()->num_points();
    if (const draco::CornerTable* table = this->GetCornerTable()) {
      num_values = std::max<int64_t>(num_values, table->num_vertices());
    }
    int64_t total_attributes = 0, estimated_bytes = connectivity_bytes_, raw_bytes = 0;
    bool has_position = false;
    for (int d = 0; d < num_decoders; ++d) {
      uint32_t num_attributes;
      if (!draco::DecodeVarint(&num_attributes, &in)) return Truncated("the attribute declarations");
      total_attributes += num_attributes;
      if (total_attributes > kMaxAttributes) return OverCap("attributes", total_attributes, kMaxAttributes);
      int64_t entry_bytes[kMaxAttributes];
      for (uint32_t a = 0; a < num_attributes; ++a) {
        uint8_t type, data_type, num_components, normalized;
        uint32_t unique_id;
        if (!in.Decode(&type) || !in.Decode(&data_type) || !in.Decode(&num_components) || !in.Decode(&normalized) ||
            !draco::DecodeVarint(&unique_id, &in)) {
          return Truncated("the attribute declarations");
        }
        if (data_type <= draco::DT_INVALID || data_type >= draco::DT_TYPES_COUNT) {
          return absl::InvalidArgumentError(
              absl::StrCat("Draco attribute declares unknown data type ", int{data_type}));
        }
        has_position |= type == draco::GeometryAttribute::POSITION;
        const int64_t type_bytes = draco::DataTypeLength(static_cast<draco::DataType>(data_type));
        entry_bytes[a] = type_bytes * num_components;
        estimated_bytes += num_values * num_components * (type_bytes + kAttributeScratchBytesPerComponent);
      }
      for (uint32_t a = 0; a < num_attributes; ++a) {
        uint8_t coder;
        if (!in.Decode(&coder)) return Truncated("the attribute declarations");
        // The generic coder stores every value raw, so the sequential decoder (which decodes exactly one value per
        // point) needs them all in the bytes that remain.
        if (!kEdgebreaker && coder == draco::SEQUENTIAL_ATTRIBUTE_ENCODER_GENERIC) {
          raw_bytes += num_values * entry_bytes[a];
        }
      }
    }
    if (!has_position) return absl::InvalidArgumentError("Draco stream declares no position attribute");
    if (raw_bytes > in.remaining_size()) {
      return absl::InvalidArgumentError(absl::StrCat("Draco stream declares ", raw_bytes,
                                                     " bytes of raw attribute values, but only ",
                                                     in.remaining_size(), " follow"));
    }
    if (estimated_bytes > budget_bytes_) {
      return absl::ResourceExhaustedError(absl::StrCat(
          "Draco stream declares ", total_attributes, " attributes over ", num_values, " values, needing about ",
          estimated_bytes, " bytes to decode, over the cap of ", budget_bytes_));
    }
    return absl::OkStatus();
  }

  int64_t budget_bytes_;
  int64_t connectivity_bytes_;
  absl::Status guard_status_;
};

template <class Base>
absl::StatusOr<std::unique_ptr<draco::Mesh>> RunDecoder(std::string_view bytes, const DeclaredCounts& declared,
                                                        const DracoDecodeOptions& options) {
  draco::DecoderBuffer buffer;
  buffer.Init(bytes.data(), bytes.size());
  GuardedDecoder<Base> decoder(options.max_decoder_bytes, declared.connectivity_bytes);
  auto mesh = std::make_unique<draco::Mesh>();
  const draco::DecoderOptions decoder_options;
  const draco::Status status = decoder.Decode(decoder_options, &buffer, mesh.get());
  if (!decoder.guard_status().ok()) return decoder.guard_status();
  if (!status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("Draco could not decode the stream: ", status.error_msg_string()));
  }
  // A stream is one mesh: bytes after it (up to the byte cap of them) are refused, not silently carried along.
  if (buffer.remaining_size() > 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(buffer.remaining_size(), " bytes follow the end of the Draco mesh (", bytes.size(), " in all)"));
  }
  return mesh;
}

absl::StatusOr<TriMesh> ToTriMesh(const draco::Mesh& in, const MeshLimits& limits) {
  const int64_t nv = in.num_points(), nf = in.num_faces();
  // Edgebreaker splits vertices along attribute seams, so the decoded points can outnumber the declared vertices.
  if (nv > limits.max_vertices || nf > limits.max_faces) {
    return absl::ResourceExhaustedError(absl::StrCat("decoded Draco mesh has ", nv, " points and ", nf,
                                                     " faces, over the caps of ", limits.max_vertices, " and ",
                                                     limits.max_faces));
  }
  const draco::PointAttribute* position = in.GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (position == nullptr) return absl::InvalidArgumentError("decoded Draco mesh has no position attribute");
  if (position->num_components() != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("decoded Draco positions have ", position->num_components(), " components, not 3"));
  }
  // A coordinate is never a bool, and Draco converts a bool value by loading its byte as a bool, which is undefined
  // for any byte but 0 and 1: a stream can hold others (found by fuzz/draco_reader_fuzz).
  if (position->data_type() == draco::DT_BOOL) {
    return absl::InvalidArgumentError("decoded Draco positions are of type bool, not numbers");
  }
  // The point-to-value map comes from the stream; Draco reads through it unchecked.
  if (!position->is_mapping_identity() && static_cast<int64_t>(position->indices_map_size()) < nv) {
    return absl::InvalidArgumentError(absl::StrCat("decoded Draco positions map ", position->indices_map_size(),
                                                   " of ", nv, " points"));
  }
  TriMesh mesh;
  mesh.V.resize(nv, 3);
  for (int64_t v = 0; v < nv; ++v) {
    const draco::AttributeValueIndex value = position->mapped_index(draco::PointIndex(static_cast<uint32_t>(v)));
    if (value.value() >= position->size()) {
      return absl::InvalidArgumentError(absl::StrCat("decoded Draco point ", v, " refers to position value ",
                                                     value.value(), " of ", position->size()));
    }
    double xyz[3];
    if (!position->ConvertValue<double, 3>(value, xyz)) {
      return absl::InvalidArgumentError(absl::StrCat("decoded Draco position ", v, " is not convertible to double"));
    }
    mesh.V.row(v) << xyz[0], xyz[1], xyz[2];
  }
  // Indices are left as decoded (clamped into int) for ValidateMesh to judge: Draco does not check them.
  mesh.F.resize(nf, 3);
  for (int64_t f = 0; f < nf; ++f) {
    const draco::Mesh::Face& face = in.face(draco::FaceIndex(static_cast<uint32_t>(f)));
    for (int c = 0; c < 3; ++c) {
      mesh.F(f, c) = static_cast<int>(std::min<uint32_t>(face[c].value(), std::numeric_limits<int>::max()));
    }
  }
  return mesh;
}

}  // namespace

double DracoQuantizationErrorBound(const TriMesh& mesh, int position_quantization_bits) {
  if (position_quantization_bits < 1 || position_quantization_bits > 30) {
    return std::numeric_limits<double>::infinity();
  }
  if (mesh.num_vertices() == 0) return 0.0;
  const double extent = (mesh.V.colwise().maxCoeff() - mesh.V.colwise().minCoeff()).maxCoeff();
  const double magnitude = mesh.V.cwiseAbs().maxCoeff();
  const double half_step = extent / (std::ldexp(1.0, position_quantization_bits) - 1.0) / 2.0;
  return half_step + std::ldexp(extent + magnitude, -20);
}

absl::StatusOr<std::string> EncodeDraco(const TriMesh& mesh, const DracoEncodeOptions& options) {
  if (options.position_quantization_bits < 1 || options.position_quantization_bits > 30) {
    return absl::InvalidArgumentError(absl::StrCat("position_quantization_bits must be in 1..30, got ",
                                                   options.position_quantization_bits));
  }
  if (options.compression_level < 0 || options.compression_level > 10) {
    return absl::InvalidArgumentError(
        absl::StrCat("compression_level must be in 0..10, got ", options.compression_level));
  }
  MESHAE_RETURN_IF_ERROR(ValidateMesh(mesh, ValidationPolicy::Lenient()));
  // Draco stores positions as float and quantises them over their bounding box in float arithmetic: the box's side
  // (max - min) and, when decoding, min + quantised value * step. Near float's limit either overflows: a side
  // beyond float's range crashed Draco 1.5.5's encoder, a side within rounding of it decoded to infinities (both
  // found by fuzz/draco_reader_fuzz). Coordinates within a quarter of float's range keep the side within half of it
  // and every decoded value within three quarters.
  const double max_coordinate = std::numeric_limits<float>::max() / 4;
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
    for (int c = 0; c < 3; ++c) {
      if (std::abs(mesh.V(v, c)) > max_coordinate) {
        return absl::InvalidArgumentError(
            absl::StrCat("vertex ", v, " coordinate ", c, " = ", mesh.V(v, c), " is beyond ", max_coordinate,
                         " (a quarter of float's range), which Draco's float quantisation cannot hold"));
      }
    }
  }

  try {
    const int64_t nv = mesh.num_vertices(), nf = mesh.num_faces();
    draco::Mesh out;
    out.set_num_points(static_cast<uint32_t>(nv));
    draco::GeometryAttribute position;
    position.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, sizeof(float) * 3, 0);
    draco::PointAttribute* attribute = out.attribute(out.AddAttribute(position, true, static_cast<uint32_t>(nv)));
    for (int64_t v = 0; v < nv; ++v) {
      const float xyz[3] = {static_cast<float>(mesh.V(v, 0)), static_cast<float>(mesh.V(v, 1)),
                            static_cast<float>(mesh.V(v, 2))};
      attribute->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(v)), xyz);
    }
    out.SetNumFaces(nf);
    for (int64_t f = 0; f < nf; ++f) {
      draco::Mesh::Face face;
      for (int c = 0; c < 3; ++c) face[c] = draco::PointIndex(static_cast<uint32_t>(mesh.F(f, c)));
      out.SetFace(draco::FaceIndex(static_cast<uint32_t>(f)), face);
    }

    draco::Encoder encoder;
    encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, options.position_quantization_bits);
    const int speed = 10 - options.compression_level;  // Draco's speed 10 (level 0) selects the sequential method
    encoder.SetSpeedOptions(speed, speed);
    draco::EncoderBuffer buffer;
    const draco::Status status = encoder.EncodeMeshToBuffer(out, &buffer);
    if (!status.ok()) {
      return absl::InternalError(absl::StrCat("Draco could not encode the mesh: ", status.error_msg_string()));
    }
    return std::string(buffer.data(), buffer.size());
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError("out of memory while Draco encoded the mesh");
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("Draco encoder failed: ", e.what()));
  }
}

absl::Status PrecheckDracoHeader(std::string_view bytes, const DracoDecodeOptions& options) {
  DeclaredCounts declared;
  return CheckDeclaredCounts(bytes, options, &declared);
}

absl::StatusOr<TriMesh> DecodeDraco(std::string_view bytes, const DracoDecodeOptions& options, MeshReport* report) {
  if (static_cast<int64_t>(bytes.size()) > options.max_bytes) {
    return absl::ResourceExhaustedError(
        absl::StrCat("Draco stream of ", bytes.size(), " bytes is over the cap of ", options.max_bytes));
  }
  DeclaredCounts declared;
  MESHAE_RETURN_IF_ERROR(CheckDeclaredCounts(bytes, options, &declared));

  absl::StatusOr<std::unique_ptr<draco::Mesh>> decoded;
  try {
    decoded = declared.method == draco::MESH_SEQUENTIAL_ENCODING
                  ? RunDecoder<draco::MeshSequentialDecoder>(bytes, declared, options)
                  : RunDecoder<draco::MeshEdgebreakerDecoder>(bytes, declared, options);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError("out of memory while Draco decoded the stream");
  } catch (const std::length_error& e) {
    return absl::ResourceExhaustedError(absl::StrCat("Draco decoder asked for an impossible size: ", e.what()));
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("Draco decoder failed: ", e.what()));
  }
  if (!decoded.ok()) return decoded.status();

  MESHAE_ASSIGN_OR_RETURN(TriMesh mesh, ToTriMesh(**decoded, options.limits));
  ValidationPolicy policy = options.validation;
  MeshLimits& limits = policy.inspect.limits;
  limits.max_vertices = std::min(limits.max_vertices, options.limits.max_vertices);
  limits.max_faces = std::min(limits.max_faces, options.limits.max_faces);
  MESHAE_RETURN_IF_ERROR(ValidateMesh(mesh, policy, report));
  return mesh;
}

}  // namespace meshae
