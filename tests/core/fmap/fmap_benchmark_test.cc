// Measurements behind the defaults of core/fmap (not unit tests: DISABLED_, run them explicitly with
//   build-fmap/bin/fmap_test --gtest_also_run_disabled_tests --gtest_filter='*Benchmark*'
// ). They print tables; the numbers behind core/fmap/nearest_neighbors.h and zoomout.h come from here and are
// kept in docs/benchmarks.md, "Matching".
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include <gtest/gtest.h>

#include "core/common/timer.h"
#include "core/fmap/functional_map.h"
#include "core/fmap/map_conversion.h"
#include "core/fmap/nearest_neighbors.h"
#include "core/fmap/sampling.h"
#include "core/fmap/zoomout.h"
#include "core/mesh/mesh_io.h"
#include "core/spectral/descriptors.h"
#include "fmap_test_shapes.h"

namespace meshae {
namespace {

// Squared distance from each query to its assigned point.
Eigen::VectorXd AssignedDistances(const Eigen::MatrixXd& points, const Eigen::MatrixXd& queries,
                                  const std::vector<int>& nearest) {
  Eigen::VectorXd d(queries.rows());
  for (Eigen::Index q = 0; q < queries.rows(); ++q) d[q] = (points.row(nearest[q]) - queries.row(q)).squaredNorm();
  return d;
}

// 5k x 5k nearest neighbours in eigenfunction embeddings of two tessellations of one synthetic pose: queries are
// the target's Phi[:, :k], points the source's Phi[:, :k] with the sign of each eigenfunction matched (what a
// good C does), i.e. realistic distances and near-ties.
TEST(FmapBenchmark, DISABLED_NearestNeighborBackends) {
  const ShapePose pose = RandomPose(ShapeCategory::kQuadruped, 11);
  const SpectralTestShape s = MakeSpectralTestShape(pose, 5000, 1, 128);
  const SpectralTestShape t = MakeSpectralTestShape(pose, 5000, 2, 128);
  std::printf("source %lld, target %lld vertices\n", (long long)s.ops.num_vertices(), (long long)t.ops.num_vertices());
  std::printf("%5s %12s %12s %12s %12s %14s\n", "dim", "blas_f64_s", "faiss_f32_s", "faiss_build", "mismatch",
              "max_rel_excess");
  for (int k : {30, 60, 120}) {
    const Eigen::MatrixXd queries = t.ops.evecs.leftCols(k);
    // Sign-align the source basis to the target's via the ground-truth-free diagonal of the identity p2p proxy:
    // compare against nearest positions (same pose, so nearest 3D points correspond).
    std::vector<int> proxy(t.ops.num_vertices());
    for (Eigen::Index v = 0; v < t.ops.num_vertices(); ++v) {
      Eigen::Index best;
      (s.shape.mesh.V.rowwise() - t.shape.mesh.V.row(v)).rowwise().squaredNorm().minCoeff(&best);
      proxy[v] = static_cast<int>(best);
    }
    const Eigen::MatrixXd C = FunctionalMapFromPointMap(proxy, s.ops.evecs, t.ops.evecs, t.ops.mass, k, k).value();
    const Eigen::MatrixXd points = s.ops.evecs.leftCols(k) * C.transpose();
    NearestNeighborOptions blas, faiss;
    faiss.backend = NearestNeighborBackend::kFaissFlat;
    double best_blas = 1e9, best_faiss = 1e9, best_build = 1e9;
    std::vector<int> a, b;
    for (int rep = 0; rep < 3; ++rep) {
      Stopwatch w;
      a = NearestNeighbors(points, queries, blas).value();
      best_blas = std::min(best_blas, w.Lap());
      auto index = MakeNearestNeighborIndex(faiss);
      ASSERT_TRUE(index->Build(points).ok());
      best_build = std::min(best_build, w.Lap());
      b = index->Query(queries).value();
      best_faiss = std::min(best_faiss, w.Lap() + best_build);
    }
    int mismatch = 0;
    const Eigen::VectorXd da = AssignedDistances(points, queries, a), db = AssignedDistances(points, queries, b);
    double max_rel = 0;
    for (size_t q = 0; q < a.size(); ++q) {
      if (a[q] != b[q]) ++mismatch;
      max_rel = std::max(max_rel, (db[q] - da[q]) / std::max(da[q], 1e-300));
    }
    std::printf("%5d %12.4f %12.4f %12.4f %12.5f %14.3e\n", k, best_blas, best_faiss, best_build,
                double(mismatch) / a.size(), max_rel);
  }
}

// ZoomOut 30 -> 120 step 3 on FAUST_r tr_reg_000 -> tr_reg_001 (skipped when the data is absent), from a WKS
// functional map at k = 30, exact and accelerated with farthest point samples. Eigensolve excluded from the
// timing. Error: mean Euclidean distance on the (area-normalised) source between the mapped and the true source
// point over the 5000 .vts landmark pairs, x100 (Euclidean, not geodesic).
TEST(FmapBenchmark, DISABLED_ZoomOutFaust) {
  const std::string root = "../shared/data/faust_r/";
  if (!std::ifstream(root + "shapes/tr_reg_000.off")) GTEST_SKIP() << "no FAUST_r under " << root;
  MeshOperators ops[2];
  TriMesh meshes[2];
  std::vector<int> vts[2];
  for (int i = 0; i < 2; ++i) {
    const std::string name = i == 0 ? "tr_reg_000" : "tr_reg_001";
    meshes[i] = ReadMesh(root + "shapes/" + name + ".off").value();
    vts[i] = ReadVtsFile(root + "corres/" + name + ".vts").value();
    ASSERT_TRUE(NormalizeArea(meshes[i]).ok());
    MeshOperatorOptions options;
    options.k_eig = 128;
    options.compute_gradients = false;
    Stopwatch w;
    ops[i] = ComputeMeshOperators(meshes[i], options).value();
    std::printf("shape %d: %lld vertices, operators %.3f s\n", i, (long long)meshes[i].num_vertices(), w.Seconds());
  }
  const MeshOperators &s = ops[0], &t = ops[1];
  auto error_x100 = [&](const std::vector<int>& map) {
    double sum = 0;
    for (size_t k = 0; k < vts[1].size(); ++k) sum += (meshes[0].V.row(map[vts[1][k]]) - meshes[0].V.row(vts[0][k])).norm();
    return 100 * sum / vts[1].size();
  };
  Stopwatch w;
  const Eigen::MatrixXd ds = WaveKernelSignature(s.evals, s.evecs, s.mass).value();
  const Eigen::MatrixXd dt = WaveKernelSignature(t.evals, t.evecs, t.mass).value();
  const double wks_s = w.Lap();
  const Eigen::MatrixXd C0 = FunctionalMapFromDescriptors(s, ds, t, dt, 30, 30).value();
  const double fmap_s = w.Lap();
  std::printf("WKS %.3f s, fmap solve %.3f s, initial map error %.2f\n", wks_s, fmap_s,
              error_x100(PointMapFromFunctionalMap(C0, s.evecs, t.evecs).value()));
  std::vector<int> exact;
  for (NearestNeighborBackend backend : {NearestNeighborBackend::kBlasBruteForce, NearestNeighborBackend::kFaissFlat}) {
    if (backend == NearestNeighborBackend::kFaissFlat && !std::getenv("FMAP_BENCH_FAISS")) continue;
    ZoomOutOptions options;
    options.nearest_neighbors.backend = backend;
    const ZoomOutResult r = ZoomOut(C0, s.evecs, t.evecs, t.mass, options).value();
    if (exact.empty()) exact = r.target_to_source;
    std::printf("ZoomOut exact %s: %.3f s (nearest neighbours %.3f s), %d iterations, error %.2f\n",
                backend == NearestNeighborBackend::kFaissFlat ? "faiss" : "blas", r.seconds,
                r.nearest_neighbor_seconds, r.iterations, error_x100(r.target_to_source));
  }
  // Sampled: FPS on both shapes; "weighted" adds the target samples' Voronoi masses to the fit.
  for (int count : {300, 500, 1000, 2000}) {
    for (bool weighted : {false, true}) {
      Stopwatch ws;
      ZoomOutSamples samples;
      samples.source = FarthestPointSampling(meshes[0].V, count).value();
      WeightedSamples target = FarthestPointSamplingWithWeights(meshes[1].V, t.mass, count).value();
      samples.target = std::move(target.vertices);
      if (weighted) samples.target_weights = target.weights;
      const double sampling_s = ws.Lap();
      const ZoomOutResult r = ZoomOut(C0, s.evecs, t.evecs, t.mass, {}, samples).value();
      double differ = 0;
      for (size_t v = 0; v < exact.size(); ++v) {
        differ += (meshes[0].V.row(exact[v]) - meshes[0].V.row(r.target_to_source[v])).norm();
      }
      std::printf("ZoomOut sampled %d%s: %.3f s + sampling %.3f s (nearest neighbours %.3f s), error %.2f, mean "
                  "distance to the exact map %.2f x100\n",
                  count, weighted ? " weighted" : "", r.seconds, sampling_s, r.nearest_neighbor_seconds,
                  error_x100(r.target_to_source), 100 * differ / exact.size());
    }
  }
}

}  // namespace
}  // namespace meshae
