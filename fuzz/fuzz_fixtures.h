// The files model_manifest_files_fuzz writes next to manifest.json, and their contents: its valid seed
// (seed_writer.cc) lists them with these sizes and checksums.
#pragma once

namespace meshae::fuzz {

inline constexpr char kListedWeightsPath[] = "weights.bin";
inline constexpr char kListedWeights[] = "meshae fuzz weights\n";
inline constexpr char kListedBasisPath[] = "basis/basis.bin";
inline constexpr char kListedBasis[] = "meshae fuzz basis\n";

}  // namespace meshae::fuzz
