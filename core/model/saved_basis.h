// A saved latent basis: everything needed to encode new shapes into a collection's CCLB and decode codes onto its
// templates, without the training collection (docs/design.md sections 4, 5 and 9). It is the linear codec's whole
// model and the spectral part of the autoencoder's.
//
// On disk, a directory:
//   manifest.json        {"format": "meshae-basis", "format_version": 1, "config": {...}, "limit_eigenvalues":
//                        [...], "templates": [{"category", "shape", "file", "bytes", "xxh3_128"}], ...}: human
//                        readable; it names every data file with its size and checksum.
//   basis.bin            the numeric globals (limit eigenvalues) in binary, so that the reload is bit-identical.
//   template-<i>.bin     per category template i: category, shape name, the normalisation removed from the
//                        dataset file, the category's bounding box, Ytilde_t, and the template's mesh + operators
//                        (SerializeMeshOperators: mesh, mass, L, evals, evecs, frames, gradients), so Phi_t[:, :k1]
//                        is operators.evecs.leftCols(k1).
// Every file is checksummed (XXH3-128 in the manifest) and verified on read. A directory is written complete
// in a temporary sibling, fsynced, then renamed into place (PublishDirectory), so a reader never sees half of one.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/mesh/normalization.h"
#include "core/mesh/tri_mesh.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

// How the basis was made; stored in manifest.json "config" and compared field by field on reload.
struct SavedBasisConfig {
  int k1 = 48;
  int k2 = 45;
  std::string maps = "gt";       // "gt" | "axiomatic": where the network's point maps came from
  std::string dataset;           // dataset name (its directory's base name), informational
  std::string split;             // split whose train shapes formed the network
  int num_shapes = 0;            // shapes in the network
  int num_edges = 0;             // directed edges
  double consistency_error = 0;  // LatentBasisConsistencyError of Ytilde over the network
  double clb_constraint_error = 0;
  std::string created_utc;       // ISO 8601, e.g. "2026-12-14T21:50:00Z"
};

struct BasisTemplate {
  std::string category;
  std::string shape_name;
  // What area normalisation removed from the dataset's file: mesh.V = normalization.Apply(file V).
  SimilarityTransform normalization;
  // The category's bounding box over all its dataset shapes in file coordinates: the paper's [-1,1] metric box.
  // May be invalid (never extended) when unknown.
  BoundingBox metric_box;
  TriMesh mesh;               // area-normalised template mesh (the one the operators describe)
  MeshOperators operators;    // operators.k() >= k1
  Eigen::MatrixXd Ytilde;     // k1 by k2
};

struct SavedBasis {
  SavedBasisConfig config;
  Eigen::VectorXd limit_eigenvalues;  // k2
  std::vector<BasisTemplate> templates;

  // Index of the template of `category`; NotFound listing the categories there are.
  absl::StatusOr<int> TemplateIndex(const std::string& category) const;
};

// InvalidArgument (naming the field) when the basis is inconsistent: k2 outside [1, k1], no template, a template
// whose Ytilde is not k1 by k2 or non-finite, operators narrower than k1 or not matching the mesh's vertex count,
// duplicate categories, limit eigenvalues not of length k2. Also refused, because they could not be stored or
// would be unsafe to use after a reload: config.maps other than "gt"/"axiomatic", negative counts, non-finite
// config errors or limit eigenvalues (JSON has no NaN), a non-finite or non-positive normalization, NaN in the
// metric box, an empty or non-finite mesh, face indices out of range, non-finite eigenpairs or mass.
absl::Status CheckSavedBasis(const SavedBasis& basis);

// Checks the basis, then writes the directory `dir` atomically: a temporary sibling directory, every file
// fsynced, the directory fsynced, renamed onto `dir`. An existing `dir` is replaced only when it is itself a
// saved basis (has a manifest.json whose format is meshae-basis) or empty; anything else: FailedPrecondition
// (never delete a user's unrelated directory).
absl::Status WriteSavedBasis(const SavedBasis& basis, const std::string& dir);

struct SavedBasisReadOptions {
  int64_t max_manifest_bytes = int64_t{16} << 20;
  int64_t max_file_bytes = int64_t{4} << 30;  // per data file
};

// Reads and verifies a directory written by WriteSavedBasis. NotFound for a missing directory or manifest;
// DataLoss naming the file for a checksum or size mismatch, truncation or garbage; InvalidArgument for a
// manifest of another format or version, unknown keys, or contents that fail CheckSavedBasis; ResourceExhausted
// over the size caps. The result equals what was written bit for bit.
absl::StatusOr<SavedBasis> ReadSavedBasis(const std::string& dir, const SavedBasisReadOptions& options = {});

}  // namespace meshae
