// Which build of the SIMD kernels runs: the AVX2 + FMA one where the CPU has both, unless the
// environment says CG_SIMD=baseline (so that the tests and a user can run the baseline kernels
// on any machine, and compare).
#pragma once

namespace cg {

bool use_avx2();

} // namespace cg
