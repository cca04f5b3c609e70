// The compact combine's per-tile kernel (docs/player.md, "Compact combine"):
//   acc_c = U · (σ ⊙ (Vᵀ · w_c)),  c = R, G, B,
// U (3072 × r, column j contiguous), Vᵀ (r × n, row j contiguous), w_c the
// tile's tree weights per channel (planar). Four implementations:
//   Scalar  float factors (decoded once at load), no FMA, 8 partial sums;
//   F16c    AVX + F16C on the mapped binary16 factors in place (half the
//           bytes), the scalar kernel's bits exactly (same sums, same order);
//   Avx2    AVX2 + FMA + F16C on the binary16 factors: Vᵀ four rows per pass
//           (each weight load serves four rows), U four columns per pass
//           (each accumulator load and store serves four), prefetched;
//   Avx512  AVX-512 F/BW/VL the same way, eight rows and columns per pass,
//           the column tails by masked loads.
// Every one is within the bound of compactKernelErrorBound of the exact sum
// of the same factors; the FMA kernels' bits differ from the others'.
// None allocates or throws; each may run on many threads at once (no shared
// state).
#pragma once

#include <cstddef>
#include <cstdint>

#include "relume/player/player.h"

namespace relume::detail {

struct CompactTileFactors16 {
    uint32_t rank = 0, columns = 0;
    const float* sigma = nullptr;
    const uint16_t* u = nullptr;   // binary16
    const uint16_t* vt = nullptr;  // binary16
};

struct CompactTileFactors32 {
    uint32_t rank = 0, columns = 0;
    const float* sigma = nullptr;
    const float* u = nullptr;
    const float* vt = nullptr;
};

// `w`: 3 planes of `columns` weights; `y`: scratch for 3 × rank floats;
// `acc`: 3072 floats, 64-byte aligned, overwritten.
void compactTileScalar(const CompactTileFactors32& f, const float* w, float* y, float* acc);
// The next three may run where compactKernelSupported says so.
void compactTileF16c(const CompactTileFactors16& f, const float* w, float* y, float* acc);
void compactTileAvx2(const CompactTileFactors16& f, const float* w, float* y, float* acc);
void compactTileAvx512(const CompactTileFactors16& f, const float* w, float* y, float* acc);

// The first stage alone, y_c = σ ⊙ (Vᵀ · w_c) into `y` (3 × rank: the
// planes R, G, B), the same bits as the whole kernel's: for a combine that
// takes U's rows elsewhere (the reduced preview's block means, player.cpp).
void compactCoefficientsScalar(const CompactTileFactors32& f, const float* w, float* y);
void compactCoefficientsF16c(const CompactTileFactors16& f, const float* w, float* y);
void compactCoefficientsAvx2(const CompactTileFactors16& f, const float* w, float* y);
void compactCoefficientsAvx512(const CompactTileFactors16& f, const float* w, float* y);

// `count` binary16 values to float (exact), with F16C: where any of the
// three binary16 kernels runs.
void floatsFromHalves(const uint16_t* h, size_t count, float* out);

// Whether this CPU runs `kernel` (RELUME_SIMD aside; CompactKernel::Best: true).
bool compactKernelSupported(CompactKernel kernel);
// The best kernel this CPU runs under RELUME_SIMD's limit (core/simd.h):
// Avx512 (native), Avx2 (avx2 or native), F16c, else Scalar.
CompactKernel bestCompactKernel();
// "scalar", "f16c", "avx2", "avx512" ("best" for Best).
const char* compactKernelName(CompactKernel kernel);

// The bound every kernel keeps to, per output value acc_c[p]:
//   |acc − exact| ≤ γ_k · Σ_j |U_pj| σ_j Σ_i |V_ji| |w_ci|,  γ_k = k·u / (1 − k·u),
// u = 2^−24 (float's unit roundoff), k the longest chain of roundings one
// output passes through: a dot product over `columns` in L interleaved
// partial sums (L ≤ 16 lanes) rounds ⌈columns / L⌉ times per partial sum,
// log2(16) = 4 times adding the partials, once in σ_j · (…); U's sum over
// the rank rounds `rank` times (once more for a product without FMA). The
// binary16 factors convert to float exactly, so the factors themselves add
// nothing (Higham, "Accuracy and Stability of Numerical Algorithms", §3.1).
// Returns γ_k.
double compactKernelErrorBound(uint32_t rank, uint32_t columns);

}  // namespace relume::detail
