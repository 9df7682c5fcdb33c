// Spectrum slicing (EigensolverOptions::slice_size > 0): internal to core/spectral/eigensolver.cc.
#pragma once

#include "absl/status/statusor.h"
#include "core/spectral/eigensolver.h"

namespace meshae::eigensolver_internal {

// The k smallest pairs from independent shift-invert runs on slices [sigma_j, sigma_j+1) of [low_shift, upper),
// each slice's count known from the inertia of its factorisation (see eigensolver.h).
absl::StatusOr<EigenBasis> SolveSliced(const LaplacianAndMass& lm, const EigensolverOptions& options, double low_shift);

}  // namespace meshae::eigensolver_internal
