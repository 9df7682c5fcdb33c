// Which BLAS the process runs on, and making sure it runs the right kernels.
//
// meshae links the system BLAS (Debian's alternatives pick OpenBLAS when libopenblas0-pthread is installed, the
// reference BLAS otherwise; LibTorch uses the same library). Two things go wrong silently and make every matrix
// product (eigensolver, matching, DiffusionNet) several times slower (measured: docs/benchmarks.md, "Figures
// recorded from earlier measurements"):
//   - the reference BLAS is selected (libopenblas0-pthread missing);
//   - OpenBLAS's DYNAMIC_ARCH does not recognise a virtual CPU (CPUID model "Intel Xeon Processor") and falls
//     back to its Prescott (SSE3) kernels instead of the SkylakeX ones on AVX-512 cores. OpenBLAS only reads its
//     override (OPENBLAS_CORETYPE) when it loads, so the fix is to set it and re-execute the program once, before
//     anything else runs (EnsureFastMathRuntime).
#pragma once

#include <string>

namespace meshae {

struct BlasInfo {
  std::string library;  // "OpenBLAS", "BLIS", "MKL", "reference" (none of the optimised ones found)
  std::string config;   // the library's own description (OpenBLAS: version, build, kernel core), when it has one
  std::string core;     // OpenBLAS: the kernel set in use ("SkylakeX", "Haswell", "Prescott", ...)
  int threads = 0;      // the library's thread count (OpenBLAS), 0 when unknown
  std::string forced_core;  // OpenBLAS: OPENBLAS_CORETYPE as the environment had it (empty: OpenBLAS chose)
  bool optimized() const { return library != "reference"; }
};

BlasInfo DetectBlas();

// The OpenBLAS kernel set this CPU supports best ("SkylakeX", "Haswell") when OpenBLAS picked an older one
// because it did not recognise the CPU; empty when nothing should change.
std::string BetterOpenBlasCore(const BlasInfo& info);

// Call first thing in main(). Sets, where the user has not, the environment that the math libraries only read
// when they load, and re-executes the program once (execv of /proc/self/exe, same arguments) so that it applies:
//   - OPENBLAS_CORETYPE, when OpenBLAS runs kernels older than the CPU supports (see above);
//   - OMP_WAIT_POLICY=PASSIVE: LibTorch's OpenMP workers otherwise spin between parallel regions, and next to
//     OpenBLAS's own threads on a 2-core machine that made 2 intra-op threads several times slower than 1, and
//     passive waiting as fast as 1 (measured on the DiffusionNet train step: docs/benchmarks.md, "DiffusionNet
//     (LibTorch)").
// Returns when nothing needed changing, after the one re-execution, or when execv failed (the program then goes on
// as it is). MESHAE_NO_BLAS_REEXEC=1 disables it.
void EnsureFastMathRuntime(int argc, char** argv);

// Sets the BLAS library's own thread count (OpenBLAS) so that it does not oversubscribe the cores that the
// caller's thread pools use. No-op for libraries without such a control.
void SetBlasThreads(int threads);

// One line for the start-up log, and a warning text (empty when there is nothing to warn about): the reference
// BLAS; OpenBLAS on kernels older than the CPU supports; or OPENBLAS_CORETYPE in the environment holding OpenBLAS
// on its AVX2 kernels on a CPU with AVX-512 (a VM of this project had OPENBLAS_CORETYPE=Haswell set for it on an
// AMD Zen 5, where OpenBLAS left alone picks AVX-512 kernels and runs float32 products faster: docs/benchmarks.md,
// "Distance loss (L2) and memory reuse").
std::string DescribeBlas(const BlasInfo& info);
std::string BlasWarning(const BlasInfo& info);

}  // namespace meshae
