#include "core/mesh/validation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace meshae {
namespace {

class UnionFind {
 public:
  explicit UnionFind(int64_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  int64_t Find(int64_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void Union(int64_t a, int64_t b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<int64_t> parent_;
};

class ReportBuilder {
 public:
  ReportBuilder(MeshReport* report, int max_listed) : report_(report), max_listed_(max_listed) {}
  void Add(MeshIssueKind kind, int64_t index, std::string detail) {
    int64_t& n = report_->counts[static_cast<int>(kind)];
    if (n++ < max_listed_) report_->issues.push_back(MeshIssue{kind, index, std::move(detail)});
  }
  // Avoids building the detail string once the kind's list is full.
  bool Listing(MeshIssueKind kind) const { return report_->counts[static_cast<int>(kind)] < max_listed_; }

 private:
  MeshReport* report_;
  int max_listed_;
};

uint64_t EdgeKey(int a, int b) {
  const uint32_t lo = static_cast<uint32_t>(std::min(a, b)), hi = static_cast<uint32_t>(std::max(a, b));
  return (static_cast<uint64_t>(hi) << 32) | lo;
}

void InspectTopology(const TriMesh& mesh, MeshReport& report, ReportBuilder& out) {
  const int64_t nv = mesh.num_vertices(), nf = mesh.num_faces();
  const FaceMatrix& F = mesh.F;

  // Duplicate faces: same vertex set, whatever the order or orientation.
  struct Triple {
    std::array<int, 3> v;
    int64_t face;
  };
  std::vector<Triple> sorted(nf);
  for (int64_t f = 0; f < nf; ++f) {
    std::array<int, 3> t = {F(f, 0), F(f, 1), F(f, 2)};
    std::sort(t.begin(), t.end());
    sorted[f] = {t, f};
  }
  std::sort(sorted.begin(), sorted.end(), [](const Triple& a, const Triple& b) {
    return a.v != b.v ? a.v < b.v : a.face < b.face;
  });
  std::vector<char> is_duplicate(nf, 0);
  for (int64_t i = 1; i < nf; ++i) {
    if (sorted[i].v == sorted[i - 1].v) {
      is_duplicate[sorted[i].face] = 1;
    }
  }
  for (int64_t f = 0; f < nf; ++f) {
    if (!is_duplicate[f]) continue;
    out.Add(MeshIssueKind::kDuplicateFace, f,
            out.Listing(MeshIssueKind::kDuplicateFace)
                ? absl::StrFormat("face %d (%d %d %d) repeats the vertex set of an earlier face", f, F(f, 0),
                                  F(f, 1), F(f, 2))
                : std::string());
  }

  // Edges -> incident faces. Faces with a repeated vertex have no proper edges and are skipped.
  std::unordered_map<uint64_t, std::vector<int64_t>> edge_faces;
  edge_faces.reserve(static_cast<size_t>(nf) * 2);
  std::vector<char> referenced(nv, 0);
  UnionFind vertex_sets(nv);
  for (int64_t f = 0; f < nf; ++f) {
    const int a = F(f, 0), b = F(f, 1), c = F(f, 2);
    referenced[a] = referenced[b] = referenced[c] = 1;
    vertex_sets.Union(a, b);
    vertex_sets.Union(b, c);
    if (a == b || b == c || a == c || is_duplicate[f]) continue;
    for (int k = 0; k < 3; ++k) edge_faces[EdgeKey(F(f, k), F(f, (k + 1) % 3))].push_back(f);
  }

  for (int64_t v = 0; v < nv; ++v) {
    if (referenced[v]) continue;
    out.Add(MeshIssueKind::kUnreferencedVertex, v,
            out.Listing(MeshIssueKind::kUnreferencedVertex)
                ? absl::StrFormat("vertex %d is in no face", v)
                : std::string());
  }
  {
    std::vector<char> root_seen(nv, 0);
    int components = 0;
    for (int64_t v = 0; v < nv; ++v) {
      if (!referenced[v]) continue;
      const int64_t r = vertex_sets.Find(v);
      if (!root_seen[r]) {
        root_seen[r] = 1;
        ++components;
      }
    }
    report.num_components = components;
  }

  // Non-manifold edges, and fans around each vertex: corners (f, k) of one vertex are joined when their faces
  // share a manifold edge through that vertex. More than one group of corners at a vertex = several fans.
  UnionFind corners(nf * 3);
  auto corner_of = [&](int64_t f, int v) -> int64_t {
    for (int k = 0; k < 3; ++k)
      if (F(f, k) == v) return f * 3 + k;
    return -1;
  };
  std::vector<char> nonmanifold_edge_vertex(nv, 0);
  for (const auto& [key, faces] : edge_faces) {
    const int a = static_cast<int>(key & 0xffffffffu), b = static_cast<int>(key >> 32);
    if (faces.size() == 1) {
      ++report.num_boundary_edges;
    } else if (faces.size() == 2) {
      for (int v : {a, b}) corners.Union(corner_of(faces[0], v), corner_of(faces[1], v));
    } else {
      nonmanifold_edge_vertex[a] = nonmanifold_edge_vertex[b] = 1;
      out.Add(MeshIssueKind::kNonManifoldEdge, faces[0],
              out.Listing(MeshIssueKind::kNonManifoldEdge)
                  ? absl::StrFormat("edge (%d, %d) is shared by %d faces", a, b, faces.size())
                  : std::string());
    }
  }
  std::vector<int64_t> first_root(nv, -1);
  std::vector<char> flagged(nv, 0);
  for (int64_t f = 0; f < nf; ++f) {
    if (F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2) || is_duplicate[f]) continue;
    for (int k = 0; k < 3; ++k) {
      const int v = F(f, k);
      const int64_t root = corners.Find(f * 3 + k);
      if (first_root[v] < 0) {
        first_root[v] = root;
      } else if (first_root[v] != root && !flagged[v] && !nonmanifold_edge_vertex[v]) {
        flagged[v] = 1;
        out.Add(MeshIssueKind::kNonManifoldVertex, v,
                out.Listing(MeshIssueKind::kNonManifoldVertex)
                    ? absl::StrFormat("vertex %d joins several separate fans of faces", v)
                    : std::string());
      }
    }
  }
  report.topology_checked = true;
}

}  // namespace

const char* MeshIssueKindName(MeshIssueKind kind) {
  switch (kind) {
    case MeshIssueKind::kEmptyMesh: return "empty_mesh";
    case MeshIssueKind::kTooManyVertices: return "too_many_vertices";
    case MeshIssueKind::kTooManyFaces: return "too_many_faces";
    case MeshIssueKind::kNonFiniteCoordinate: return "non_finite_coordinate";
    case MeshIssueKind::kIndexOutOfRange: return "index_out_of_range";
    case MeshIssueKind::kDegenerateFace: return "degenerate_face";
    case MeshIssueKind::kDuplicateFace: return "duplicate_face";
    case MeshIssueKind::kUnreferencedVertex: return "unreferenced_vertex";
    case MeshIssueKind::kNonManifoldEdge: return "non_manifold_edge";
    case MeshIssueKind::kNonManifoldVertex: return "non_manifold_vertex";
  }
  return "unknown";
}

bool IsAlwaysFatal(MeshIssueKind kind) {
  return kind == MeshIssueKind::kEmptyMesh || kind == MeshIssueKind::kTooManyVertices ||
         kind == MeshIssueKind::kTooManyFaces || kind == MeshIssueKind::kNonFiniteCoordinate ||
         kind == MeshIssueKind::kIndexOutOfRange;
}

bool MeshReport::clean() const {
  for (int64_t c : counts)
    if (c) return false;
  return true;
}

MeshReport InspectMesh(const TriMesh& mesh, const InspectOptions& options) {
  MeshReport report;
  report.num_vertices = mesh.num_vertices();
  report.num_faces = mesh.num_faces();
  ReportBuilder out(&report, options.max_listed_per_kind);
  const int64_t nv = mesh.num_vertices(), nf = mesh.num_faces();

  if (nv == 0 || nf == 0) {
    out.Add(MeshIssueKind::kEmptyMesh, -1, absl::StrFormat("mesh has %d vertices and %d faces", nv, nf));
  }
  if (nv > options.limits.max_vertices) {
    out.Add(MeshIssueKind::kTooManyVertices, -1,
            absl::StrFormat("%d vertices exceed the limit of %d", nv, options.limits.max_vertices));
  }
  if (nf > options.limits.max_faces) {
    out.Add(MeshIssueKind::kTooManyFaces, -1,
            absl::StrFormat("%d faces exceed the limit of %d", nf, options.limits.max_faces));
  }
  if (report.count(MeshIssueKind::kTooManyVertices) || report.count(MeshIssueKind::kTooManyFaces)) return report;

  for (int64_t v = 0; v < nv; ++v) {
    for (int c = 0; c < 3; ++c) {
      if (std::isfinite(mesh.V(v, c))) continue;
      out.Add(MeshIssueKind::kNonFiniteCoordinate, v,
              out.Listing(MeshIssueKind::kNonFiniteCoordinate)
                  ? absl::StrFormat("vertex %d has coordinate %c = %f", v, "xyz"[c], mesh.V(v, c))
                  : std::string());
      break;
    }
  }
  bool indices_ok = true;
  for (int64_t f = 0; f < nf; ++f) {
    for (int c = 0; c < 3; ++c) {
      const int i = mesh.F(f, c);
      if (i >= 0 && i < nv) continue;
      indices_ok = false;
      out.Add(MeshIssueKind::kIndexOutOfRange, f,
              out.Listing(MeshIssueKind::kIndexOutOfRange)
                  ? absl::StrFormat("face %d refers to vertex %d, outside [0, %d)", f, i, nv)
                  : std::string());
      break;
    }
  }
  if (!indices_ok) return report;

  // Degenerate faces, relative to the mesh's own scale so that the test does not depend on units.
  const bool coordinates_ok = report.count(MeshIssueKind::kNonFiniteCoordinate) == 0;
  if (coordinates_ok && nf > 0) {
    double edge_sum = 0;
    for (int64_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) edge_sum += (mesh.V.row(mesh.F(f, k)) - mesh.V.row(mesh.F(f, (k + 1) % 3))).norm();
    const double mean_edge = edge_sum / (3.0 * nf);
    const double min_area = options.degenerate_area_ratio * mean_edge * mean_edge;
    for (int64_t f = 0; f < nf; ++f) {
      const int a = mesh.F(f, 0), b = mesh.F(f, 1), c = mesh.F(f, 2);
      if (a == b || b == c || a == c) {
        out.Add(MeshIssueKind::kDegenerateFace, f,
                out.Listing(MeshIssueKind::kDegenerateFace)
                    ? absl::StrFormat("face %d (%d %d %d) repeats a vertex", f, a, b, c)
                    : std::string());
        continue;
      }
      const Eigen::RowVector3d e1 = mesh.V.row(b) - mesh.V.row(a), e2 = mesh.V.row(c) - mesh.V.row(a);
      const double area = 0.5 * e1.cross(e2).norm();
      if (area <= min_area) {
        out.Add(MeshIssueKind::kDegenerateFace, f,
                out.Listing(MeshIssueKind::kDegenerateFace)
                    ? absl::StrFormat("face %d (%d %d %d) has area %g", f, a, b, c, area)
                    : std::string());
      }
    }
  }
  if (nv > 0 && nf > 0) InspectTopology(mesh, report, out);
  return report;
}

ValidationPolicy ValidationPolicy::Strict() {
  ValidationPolicy p;
  p.allow_degenerate_faces = p.allow_duplicate_faces = p.allow_unreferenced_vertices = false;
  p.allow_non_manifold = p.allow_multiple_components = false;
  return p;
}

absl::Status ValidateMesh(const TriMesh& mesh, const ValidationPolicy& policy, MeshReport* report_out) {
  MeshReport report = InspectMesh(mesh, policy.inspect);
  auto refused = [&](MeshIssueKind kind) {
    if (IsAlwaysFatal(kind)) return true;
    switch (kind) {
      case MeshIssueKind::kDegenerateFace: return !policy.allow_degenerate_faces;
      case MeshIssueKind::kDuplicateFace: return !policy.allow_duplicate_faces;
      case MeshIssueKind::kUnreferencedVertex: return !policy.allow_unreferenced_vertices;
      case MeshIssueKind::kNonManifoldEdge:
      case MeshIssueKind::kNonManifoldVertex: return !policy.allow_non_manifold;
      default: return false;
    }
  };
  constexpr int kMaxShown = 5;  // issues named in the message; the total is given when there are more
  std::string message;
  bool resource = false;
  int shown = 0;
  int64_t refused_total = 0;
  for (int k = 0; k < kNumMeshIssueKinds; ++k) {
    const auto kind = static_cast<MeshIssueKind>(k);
    if (report.counts[k] && refused(kind)) refused_total += report.counts[k];
  }
  for (const MeshIssue& issue : report.issues) {
    if (!refused(issue.kind)) continue;
    if (issue.kind == MeshIssueKind::kTooManyVertices || issue.kind == MeshIssueKind::kTooManyFaces) resource = true;
    if (shown < kMaxShown) {
      absl::StrAppend(&message, shown ? "; " : "", MeshIssueKindName(issue.kind), ": ", issue.detail);
      ++shown;
    }
  }
  if (refused_total > shown && shown > 0) absl::StrAppend(&message, " (", refused_total, " problems in all)");
  if (message.empty() && !policy.allow_multiple_components && report.num_components > 1) {
    message = absl::StrFormat("mesh has %d connected components, one is required", report.num_components);
  }
  if (report_out) *report_out = std::move(report);
  if (message.empty()) return absl::OkStatus();
  return resource ? absl::ResourceExhaustedError(absl::StrCat("invalid mesh: ", message))
                  : absl::InvalidArgumentError(absl::StrCat("invalid mesh: ", message));
}

std::string FormatReport(const MeshReport& report) {
  std::string s = absl::StrFormat("%d vertices, %d faces, %d component(s), %d boundary edges\n", report.num_vertices,
                                  report.num_faces, report.num_components, report.num_boundary_edges);
  if (report.clean()) {
    absl::StrAppend(&s, "no problems found\n");
    return s;
  }
  for (int k = 0; k < kNumMeshIssueKinds; ++k) {
    if (!report.counts[k]) continue;
    const auto kind = static_cast<MeshIssueKind>(k);
    absl::StrAppend(&s, absl::StrFormat("%s: %d%s\n", MeshIssueKindName(kind), report.counts[k],
                                        IsAlwaysFatal(kind) ? " (fatal)" : ""));
    for (const MeshIssue& issue : report.issues)
      if (issue.kind == kind) absl::StrAppend(&s, "  ", issue.detail, "\n");
  }
  if (!report.topology_checked) absl::StrAppend(&s, "topology not analysed (indices or coordinates invalid)\n");
  return s;
}

}  // namespace meshae
