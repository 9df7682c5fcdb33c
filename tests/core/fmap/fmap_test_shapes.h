// Synthetic test shapes with their spectral operators, shared by the fmap tests.
#pragma once

#include <cstdint>

#include <gtest/gtest.h>

#include "core/data/synthetic_collection.h"
#include "core/mesh/normalization.h"
#include "core/spectral/mesh_operators.h"

namespace meshae {

struct SpectralTestShape {
  SyntheticShape shape;  // mesh area-normalised in place
  MeshOperators ops;
};

inline SpectralTestShape MakeSpectralTestShape(const ShapePose& pose, int vertices, uint64_t seed, int k_eig) {
  SpectralTestShape s;
  s.shape = GenerateSyntheticShape(pose, vertices, seed).value();
  EXPECT_TRUE(NormalizeArea(s.shape.mesh).ok());
  MeshOperatorOptions options;
  options.k_eig = k_eig;
  options.compute_gradients = false;
  s.ops = ComputeMeshOperators(s.shape.mesh, options).value();
  return s;
}

}  // namespace meshae
