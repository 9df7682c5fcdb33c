#include "core/spectral/mesh_operators.h"

#include <cstring>
#include <exception>

#include "absl/strings/str_format.h"
#include "core/common/binary_io.h"
#include "core/common/status_macros.h"
#include "core/common/timer.h"

namespace meshae {
namespace {

constexpr char kMagic[8] = {'M', 'S', 'H', 'A', 'E', 'O', 'P', 'S'};
constexpr uint32_t kFormatVersion = 1;
// Every array in a serialised blob is bounded by the blob's own size, but cap the dimensions too so a
// corrupt header cannot ask for absurd matrices.
constexpr uint64_t kMaxVertices = uint64_t{1} << 26;
constexpr uint64_t kMaxK = 4096;

void PutSparse(ByteWriter& w, const SparseMatrixD& m) {
  SparseMatrixD c = m;
  c.makeCompressed();
  w.Put<uint64_t>(c.rows());
  w.Put<uint64_t>(c.cols());
  w.PutArray(c.outerIndexPtr(), c.cols() + 1);
  w.PutArray(c.innerIndexPtr(), c.nonZeros());
  w.PutArray(c.valuePtr(), c.nonZeros());
}

absl::Status GetSparse(ByteReader& r, uint64_t expected_rows, SparseMatrixD& m) {
  uint64_t rows = 0, cols = 0;
  if (auto s = r.Get(rows); !s.ok()) return s;
  if (auto s = r.Get(cols); !s.ok()) return s;
  if (rows != expected_rows || cols != expected_rows) {
    return absl::DataLossError(absl::StrFormat("sparse matrix is %dx%d, expected %dx%d", rows, cols, expected_rows,
                                               expected_rows));
  }
  std::vector<int> outer, inner;
  std::vector<double> values;
  if (auto s = r.GetVector(outer, cols + 1); !s.ok()) return s;
  if (outer.size() != cols + 1 || outer[0] != 0) return absl::DataLossError("sparse matrix: bad column pointers");
  for (size_t i = 1; i < outer.size(); ++i)
    if (outer[i] < outer[i - 1]) return absl::DataLossError("sparse matrix: column pointers decrease");
  const uint64_t nnz = static_cast<uint64_t>(outer.back());
  if (auto s = r.GetVector(inner, nnz); !s.ok()) return s;
  if (auto s = r.GetVector(values, nnz); !s.ok()) return s;
  if (inner.size() != nnz || values.size() != nnz) return absl::DataLossError("sparse matrix: wrong entry count");
  for (int i : inner)
    if (i < 0 || static_cast<uint64_t>(i) >= rows) return absl::DataLossError("sparse matrix: row index out of range");
  m = Eigen::Map<const SparseMatrixD>(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols),
                                      static_cast<Eigen::Index>(nnz), outer.data(), inner.data(), values.data());
  return absl::OkStatus();
}

template <typename Matrix>
void PutDense(ByteWriter& w, const Matrix& m) {
  w.Put<uint64_t>(m.rows());
  w.Put<uint64_t>(m.cols());
  w.PutArray(m.data(), static_cast<uint64_t>(m.size()));
}

template <typename Matrix>
absl::Status GetDense(ByteReader& r, uint64_t max_rows, uint64_t max_cols, Matrix& m) {
  uint64_t rows = 0, cols = 0;
  if (auto s = r.Get(rows); !s.ok()) return s;
  if (auto s = r.Get(cols); !s.ok()) return s;
  if (rows > max_rows || cols > max_cols) {
    return absl::DataLossError(absl::StrFormat("dense matrix %dx%d exceeds %dx%d", rows, cols, max_rows, max_cols));
  }
  if (Matrix::ColsAtCompileTime != Eigen::Dynamic && cols != static_cast<uint64_t>(Matrix::ColsAtCompileTime)) {
    return absl::DataLossError(absl::StrFormat("dense matrix has %d columns, expected %d", cols,
                                               static_cast<int>(Matrix::ColsAtCompileTime)));
  }
  if (Matrix::ColsAtCompileTime == 1 && cols != 1) return absl::DataLossError("expected a vector");
  if (rows * cols > r.remaining() / sizeof(typename Matrix::Scalar)) {
    return absl::DataLossError("dense matrix larger than the remaining bytes");
  }
  m.resize(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  return r.GetArray(m.data(), rows * cols);
}

}  // namespace

size_t MeshOperators::ApproximateBytes() const {
  auto sparse = [](const SparseMatrixD& m) { return static_cast<size_t>(m.nonZeros()) * 12 + m.cols() * 4; };
  return sizeof(double) * (mass.size() + evals.size() + evecs.size() + 9 * frames.normals.rows()) + sparse(L) +
         sparse(grad_x) + sparse(grad_y);
}

absl::StatusOr<MeshOperators> ComputeMeshOperators(const TriMesh& mesh, const MeshOperatorOptions& options,
                                                   MeshOperatorTimings* timings) {
  if (mesh.empty()) return absl::InvalidArgumentError("cannot compute operators of an empty mesh");
  Stopwatch watch;
  MeshOperators ops;
  LaplacianAndMass lm = CotanLaplacian(mesh.V, mesh.F);
  const double t_laplacian = watch.Lap();
  MESHAE_RETURN_IF_ERROR(CheckCancel(options.eigensolver.cancel));
  EigensolverOptions eig = options.eigensolver;
  eig.k = options.k_eig;
  absl::StatusOr<EigenBasis> basis;
  try {
    basis = SolveGeneralizedEigenproblem(lm, eig);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("out of memory in the eigensolve of a %d-vertex mesh", mesh.num_vertices()));
  }
  if (!basis.ok()) return basis.status();
  const double t_eigensolve = watch.Lap();
  ops.mass = std::move(lm.M);
  ops.L = std::move(lm.L);
  ops.evals = std::move(basis->values);
  ops.evecs = std::move(basis->vectors);
  MESHAE_RETURN_IF_ERROR(CheckCancel(options.eigensolver.cancel));
  if (options.compute_gradients) {
    ops.frames = ComputeTangentFrames(mesh.V, mesh.F);
    GradientOperators grads = ComputeGradientOperators(mesh.V, mesh.F, ops.frames, options.gradient);
    ops.grad_x = std::move(grads.grad_x);
    ops.grad_y = std::move(grads.grad_y);
  }
  const double t_operators = watch.Lap();
  if (timings) *timings = MeshOperatorTimings{t_laplacian, t_eigensolve, t_operators};
  return ops;
}

ContentHash MeshOperatorKey(const TriMesh& mesh, const MeshOperatorOptions& options) {
  ContentHasher h;
  h.Update("meshae-operators-v1");
  h.UpdateValue<int64_t>(mesh.V.rows());
  h.UpdateValue<int64_t>(mesh.F.rows());
  h.Update(mesh.V.data(), sizeof(double) * mesh.V.size());
  h.Update(mesh.F.data(), sizeof(int) * mesh.F.size());
  // Only the options that change the operators (not thread counts or timing-only knobs).
  h.UpdateValue<int32_t>(options.k_eig);
  h.UpdateValue<double>(options.gradient.regularization);
  h.UpdateValue<int32_t>(options.compute_gradients ? 1 : 0);
  return h.Finish();
}

std::string SerializeMeshOperators(const TriMesh& mesh, const MeshOperators& ops) {
  ByteWriter w;
  w.PutBytes(kMagic, sizeof(kMagic));
  w.Put<uint32_t>(kFormatVersion);
  PutDense(w, mesh.V);
  PutDense(w, mesh.F);
  PutDense(w, ops.mass);
  PutSparse(w, ops.L);
  PutDense(w, ops.evals);
  PutDense(w, ops.evecs);
  const bool has_gradients = ops.frames.normals.rows() > 0;
  w.Put<uint8_t>(has_gradients ? 1 : 0);
  if (has_gradients) {
    PutDense(w, ops.frames.normals);
    PutDense(w, ops.frames.basis_x);
    PutDense(w, ops.frames.basis_y);
    PutSparse(w, ops.grad_x);
    PutSparse(w, ops.grad_y);
  }
  // Checksum of everything before it: catches bit rot and truncation that happens to land on a boundary.
  const ContentHash sum = HashBytes(w.bytes().data(), w.bytes().size());
  w.Put(sum.high);
  w.Put(sum.low);
  return w.Release();
}

absl::StatusOr<MeshOperators> DeserializeMeshOperators(std::string_view bytes, TriMesh* mesh_out) {
  if (bytes.size() < sizeof(kMagic) + 4 + 16 || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return absl::DataLossError("not a meshae operator blob (bad magic or too short)");
  }
  const std::string_view body = bytes.substr(0, bytes.size() - 16);
  ContentHash stored;
  std::memcpy(&stored.high, bytes.data() + body.size(), 8);
  std::memcpy(&stored.low, bytes.data() + body.size() + 8, 8);
  if (HashBytes(body.data(), body.size()) != stored) return absl::DataLossError("operator blob checksum mismatch");

  ByteReader r(body.substr(sizeof(kMagic)));
  uint32_t version = 0;
  if (auto s = r.Get(version); !s.ok()) return s;
  if (version != kFormatVersion) {
    return absl::DataLossError(absl::StrFormat("operator blob version %d, this build reads %d", version, kFormatVersion));
  }
  TriMesh mesh;
  MeshOperators ops;
  if (auto s = GetDense(r, kMaxVertices, 3, mesh.V); !s.ok()) return s;
  if (auto s = GetDense(r, 2 * kMaxVertices, 3, mesh.F); !s.ok()) return s;
  const uint64_t nv = mesh.V.rows();
  if (auto s = GetDense(r, nv, 1, ops.mass); !s.ok()) return s;
  if (static_cast<uint64_t>(ops.mass.size()) != nv) return absl::DataLossError("mass has the wrong size");
  if (auto s = GetSparse(r, nv, ops.L); !s.ok()) return s;
  if (auto s = GetDense(r, kMaxK, 1, ops.evals); !s.ok()) return s;
  if (auto s = GetDense(r, nv, kMaxK, ops.evecs); !s.ok()) return s;
  if (static_cast<uint64_t>(ops.evecs.rows()) != nv || ops.evecs.cols() != ops.evals.size()) {
    return absl::DataLossError("eigenvectors do not match the mesh or the eigenvalues");
  }
  uint8_t has_gradients = 0;
  if (auto s = r.Get(has_gradients); !s.ok()) return s;
  if (has_gradients) {
    for (VertexMatrix* m : {&ops.frames.normals, &ops.frames.basis_x, &ops.frames.basis_y}) {
      if (auto s = GetDense(r, nv, 3, *m); !s.ok()) return s;
      if (static_cast<uint64_t>(m->rows()) != nv) return absl::DataLossError("frames do not match the mesh");
    }
    if (auto s = GetSparse(r, nv, ops.grad_x); !s.ok()) return s;
    if (auto s = GetSparse(r, nv, ops.grad_y); !s.ok()) return s;
  }
  if (r.remaining() != 0) return absl::DataLossError("trailing bytes after the operator blob");
  if (mesh_out) *mesh_out = std::move(mesh);
  return ops;
}

}  // namespace meshae
