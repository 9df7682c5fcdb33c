// Mesh files are parsed and written here, not by OpenMesh's IO module, although OpenMesh 9.0 is linked. Measured
// on Debian 12's libopenmesh 9.0 (PolyMesh with double points, Options default or Binary):
//   - Precision: every reader (OFF, OBJ, PLY ascii and binary, even "property double") and every writer stores
//     coordinates as float32; the OBJ writer also prints fixed-point ("%.17f"), so 1e-20 is written as 0. A
//     double mesh cannot round-trip through it.
//   - Hostile input: an OFF header "1000000000 1000000000 0", a negative count, or a face line "2000000000 0 1 2"
//     (or "-5 ..."), and a binary PLY with a huge element count or an int list count of 2e9 all make it allocate
//     from the declared number and die of std::bad_alloc (or take the machine's memory) in a file of 30 bytes.
//   - Silent corruption: an OFF coordinate that is not a number ("abc", "nan"), or "abc" in ascii STL, leaves the
//     vertex uninitialised and read_mesh returns true; ascii STL turns "nan" and "inf" into 0 and "1e999" into
//     FLT_MAX; an OBJ "v nan 0 0" line is skipped, shifting every later index; truncated OFF and ascii STL files
//     read as shorter meshes with success.
//   - Silent loss: faces with an out-of-range index (OFF, OBJ, PLY), a zero OBJ index, a repeated vertex, or
//     fewer than three corners are dropped with a message on omerr, and read_mesh returns true; a non-manifold
//     ("complex edge") or duplicate face is kept but detached from its neighbours by duplicating its vertices.
// So every format is read from a size-capped buffer by a strict parser (format_off.cc, format_obj.cc,
// format_ply.cc, format_stl.cc) that either returns every face of the file or an error naming the line (or byte)
// and the value, and writers print doubles with MeshWriteOptions::ascii_precision significant digits. The result
// is then validated like any other input (Decode below); this file holds the dispatch, caps and file handling.
#include "core/mesh/mesh_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <string_view>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/string_view.h"
#include "core/common/status_macros.h"
#include "core/mesh/format_common.h"
#include "core/mesh/format_obj.h"
#include "core/mesh/format_off.h"
#include "core/mesh/format_ply.h"
#include "core/mesh/format_stl.h"
#include "spdlog/spdlog.h"

namespace meshae {
namespace {

using mesh_io_internal::EncodeObj;
using mesh_io_internal::EncodeOff;
using mesh_io_internal::EncodePly;
using mesh_io_internal::EncodeStl;
using mesh_io_internal::ParseObj;
using mesh_io_internal::ParseOff;
using mesh_io_internal::ParsePly;
using mesh_io_internal::ParseStl;
using mesh_io_internal::PolygonSoup;

// Fans each polygon from its first corner (exact for convex polygons). Counts are checked before F is allocated:
// a file of many large polygons must not allocate past the caps.
absl::StatusOr<TriMesh> Triangulate(const PolygonSoup& soup, const MeshLimits& limits, int64_t* polygons_triangulated) {
  int64_t triangles = 0, polygons = 0;
  for (int64_t p = 0; p < soup.num_polygons(); ++p) {
    const int64_t n = soup.offsets[p + 1] - soup.offsets[p];
    triangles += n - 2;
    if (n > 3) ++polygons;
  }
  if (soup.num_vertices() > limits.max_vertices) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("%d vertices exceed the limit of %d", soup.num_vertices(), limits.max_vertices));
  }
  if (triangles > limits.max_faces) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("%d triangles exceed the limit of %d", triangles, limits.max_faces));
  }
  TriMesh mesh;
  mesh.V = Eigen::Map<const VertexMatrix>(soup.xyz.data(), soup.num_vertices(), 3);
  mesh.F.resize(triangles, 3);
  int64_t t = 0;
  for (int64_t p = 0; p < soup.num_polygons(); ++p) {
    const int* c = soup.corners.data() + soup.offsets[p];
    const int64_t n = soup.offsets[p + 1] - soup.offsets[p];
    for (int64_t k = 1; k + 1 < n; ++k) mesh.F.row(t++) << c[0], c[k], c[k + 1];
  }
  *polygons_triangulated = polygons;
  return mesh;
}

// ---------------------------------------------------------------------------------------------------------------
// Files.

class FileDescriptor {
 public:
  explicit FileDescriptor(int fd) : fd_(fd) {}
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;
  ~FileDescriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }
  // close() reports write-back errors (e.g. on NFS), so writers call it rather than rely on the destructor.
  int Close() {
    const int rc = ::close(fd_);
    fd_ = -1;
    return rc;
  }

 private:
  int fd_;
};

absl::StatusOr<std::string> ReadFileCapped(const std::string& path, int64_t max_bytes) {
  FileDescriptor fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return absl::ErrnoToStatus(errno, absl::StrCat("cannot open ", path));
  struct stat st;
  if (::fstat(fd.get(), &st) != 0) return absl::ErrnoToStatus(errno, absl::StrCat("cannot stat ", path));
  if (!S_ISREG(st.st_mode)) return absl::InvalidArgumentError(absl::StrCat(path, ": not a regular file"));
  if (st.st_size > max_bytes) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("%s: %d bytes, over the limit of %d", path, static_cast<int64_t>(st.st_size), max_bytes));
  }
  std::string bytes(static_cast<size_t>(st.st_size), '\0');
  size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = ::read(fd.get(), bytes.data() + got, bytes.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return absl::ErrnoToStatus(errno, absl::StrCat("cannot read ", path));
    if (n == 0) break;  // the file shrank since fstat
    got += static_cast<size_t>(n);
  }
  bytes.resize(got);
  return bytes;
}

// Writes to a new file beside `path` and renames it over `path`, so that a failed or interrupted write never
// leaves a partial mesh file behind (rename within a directory is atomic).
absl::Status WriteFileAtomically(const std::string& path, absl::string_view bytes) {
  static std::atomic<uint64_t> counter{0};
  std::string temp;
  int raw_fd = -1;
  while (raw_fd < 0) {
    temp = absl::StrCat(path, ".tmp-", ::getpid(), "-", counter.fetch_add(1));
    raw_fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (raw_fd < 0 && errno != EEXIST) {
      return absl::ErrnoToStatus(errno, absl::StrCat("cannot create a temporary file for ", path));
    }
  }
  FileDescriptor fd(raw_fd);
  auto fail = [&](absl::string_view what) {
    const absl::Status status = absl::ErrnoToStatus(errno, absl::StrCat("cannot ", what, " ", path));
    ::unlink(temp.c_str());
    return status;
  };
  for (size_t done = 0; done < bytes.size();) {
    const ssize_t n = ::write(fd.get(), bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return fail("write");
    done += static_cast<size_t>(n);
  }
  // Without fsync a crash shortly after the rename can leave an empty file under the final name.
  if (::fsync(fd.get()) != 0) return fail("flush");
  if (fd.Close() != 0) return fail("close");
  if (::rename(temp.c_str(), path.c_str()) != 0) return fail("rename the temporary file to");
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------------------------
// Writers.

// Writers produce only files that ReadMesh accepts: nothing to write, NaN or a dangling index is refused here
// rather than discovered when the file is read back.
absl::Status CheckWritable(const TriMesh& mesh) {
  if (mesh.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("cannot write an empty mesh (%d vertices, %d faces)", mesh.num_vertices(), mesh.num_faces()));
  }
  for (int64_t v = 0; v < mesh.num_vertices(); ++v) {
    if (!mesh.V.row(v).allFinite()) {
      return absl::InvalidArgumentError(absl::StrFormat("vertex %d has a non-finite coordinate", v));
    }
  }
  for (int64_t f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (mesh.F(f, k) < 0 || mesh.F(f, k) >= mesh.num_vertices()) {
        return absl::InvalidArgumentError(
            absl::StrFormat("face %d refers to vertex %d, outside [0, %d)", f, mesh.F(f, k), mesh.num_vertices()));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status WithPath(const std::string& path, const absl::Status& status) {
  return absl::Status(status.code(), absl::StrCat(path, ": ", status.message()));
}

int64_t MaxInputBytes(MeshFormat format, const MeshReadOptions& options) {
  return format == MeshFormat::kDraco ? std::min(options.max_file_bytes, options.draco.max_bytes)
                                      : options.max_file_bytes;
}

// ReadMesh and DecodeMesh; `source` names the input in the log.
absl::StatusOr<TriMesh> Decode(absl::string_view bytes, MeshFormat format, const MeshReadOptions& options,
                               MeshReadInfo* info, const std::string& source) {
  if (static_cast<int64_t>(bytes.size()) > MaxInputBytes(format, options)) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("%d bytes, over the limit of %d", bytes.size(), MaxInputBytes(format, options)));
  }
  if (bytes.empty()) return absl::InvalidArgumentError("empty input (0 bytes)");
  const MeshLimits& limits = options.validation.inspect.limits;
  MeshReadInfo read_info;
  absl::StatusOr<TriMesh> mesh;
  if (format == MeshFormat::kDraco) {
    mesh = DecodeDraco(std::string_view(bytes.data(), bytes.size()), options.draco);
  } else {
    absl::StatusOr<PolygonSoup> soup = format == MeshFormat::kOff   ? ParseOff(bytes, limits)
                                       : format == MeshFormat::kObj ? ParseObj(bytes, limits)
                                       : format == MeshFormat::kPly ? ParsePly(bytes, limits)
                                                                    : ParseStl(bytes, limits);
    if (!soup.ok()) return soup.status();
    mesh = Triangulate(*soup, limits, &read_info.polygons_triangulated);
  }
  if (!mesh.ok()) return mesh.status();
  if (read_info.polygons_triangulated > 0) {
    spdlog::warn("{}: fan-triangulated {} polygons with more than 3 corners ({} triangles in all)", source,
                 read_info.polygons_triangulated, mesh->num_faces());
  }
  const absl::Status valid = ValidateMesh(*mesh, options.validation, &read_info.report);
  if (info != nullptr) *info = std::move(read_info);
  if (!valid.ok()) return valid;
  return mesh;
}

}  // namespace

absl::StatusOr<MeshFormat> MeshFormatFromPath(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  const std::string extension = dot == std::string::npos || (slash != std::string::npos && dot < slash)
                                    ? ""
                                    : absl::AsciiStrToLower(path.substr(dot));
  if (extension == ".off") return MeshFormat::kOff;
  if (extension == ".obj") return MeshFormat::kObj;
  if (extension == ".ply") return MeshFormat::kPly;
  if (extension == ".stl") return MeshFormat::kStl;
  if (extension == ".drc") return MeshFormat::kDraco;
  return absl::InvalidArgumentError(absl::StrFormat("%s: unsupported mesh file extension '%s' (supported: %s)", path,
                                                    extension, absl::StrJoin(SupportedMeshExtensions(), " ")));
}

const char* MeshFormatName(MeshFormat format) {
  switch (format) {
    case MeshFormat::kOff: return "OFF";
    case MeshFormat::kObj: return "OBJ";
    case MeshFormat::kPly: return "PLY";
    case MeshFormat::kStl: return "STL";
    case MeshFormat::kDraco: return "Draco";
  }
  return "unknown";
}

std::vector<std::string> SupportedMeshExtensions() { return {".off", ".obj", ".ply", ".stl", ".drc"}; }

absl::StatusOr<TriMesh> DecodeMesh(std::string_view bytes, MeshFormat format, const MeshReadOptions& options,
                                   MeshReadInfo* info) {
  return Decode(absl::string_view(bytes.data(), bytes.size()), format, options, info,
                absl::StrCat(MeshFormatName(format), " input"));
}

absl::StatusOr<TriMesh> ReadMesh(const std::string& path, const MeshReadOptions& options, MeshReadInfo* info) {
  MESHAE_ASSIGN_OR_RETURN(const MeshFormat format, MeshFormatFromPath(path));
  MESHAE_ASSIGN_OR_RETURN(const std::string bytes, ReadFileCapped(path, MaxInputBytes(format, options)));
  absl::StatusOr<TriMesh> mesh = Decode(bytes, format, options, info, path);
  if (!mesh.ok()) return WithPath(path, mesh.status());
  return mesh;
}

absl::StatusOr<std::string> EncodeMesh(const TriMesh& mesh, MeshFormat format, const MeshWriteOptions& options) {
  // 17 significant digits already reproduce every double exactly; more would only print conversion noise.
  if (options.ascii_precision < 1 || options.ascii_precision > 17) {
    return absl::InvalidArgumentError(
        absl::StrFormat("ascii_precision must be in [1, 17], got %d", options.ascii_precision));
  }
  MESHAE_RETURN_IF_ERROR(CheckWritable(mesh));
  switch (format) {
    case MeshFormat::kOff: return EncodeOff(mesh, options.ascii_precision);
    case MeshFormat::kObj: return EncodeObj(mesh, options.ascii_precision);
    case MeshFormat::kPly: return EncodePly(mesh, options.binary, options.ascii_precision);
    case MeshFormat::kStl: return EncodeStl(mesh, options.binary, options.ascii_precision);
    case MeshFormat::kDraco: return EncodeDraco(mesh, options.draco);
  }
  return absl::InvalidArgumentError("unknown mesh format");
}

absl::Status WriteMesh(const std::string& path, const TriMesh& mesh, const MeshWriteOptions& options) {
  MESHAE_ASSIGN_OR_RETURN(const MeshFormat format, MeshFormatFromPath(path));
  absl::StatusOr<std::string> bytes = EncodeMesh(mesh, format, options);
  if (!bytes.ok()) return WithPath(path, bytes.status());
  return WriteFileAtomically(path, *bytes);
}

}  // namespace meshae
