// The compact combine's per-tile kernel (docs/player.md, "Compact combine"):
//   acc_c = U · (σ ⊙ (Vᵀ · w_c)),  c = R, G, B,
// U (3072 × r, column j contiguous), Vᵀ (r × n, row j contiguous), w_c the
// tile's tree weights per channel (planar). Two implementations that give the
// same bits: a scalar one over float factors (decoded once), and an AVX +
// F16C one reading the mapped binary16 factors in place (half the bytes).
// Both sum Vᵀ · w in eight partial sums, added in lane order, and never
// contract a·b + c into FMA. Neither allocates or throws.
#pragma once

#include <cstddef>
#include <cstdint>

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
// `acc`: 3072 floats, overwritten.
void compactTileScalar(const CompactTileFactors32& f, const float* w, float* y, float* acc);
void compactTileF16c(const CompactTileFactors16& f, const float* w, float* y, float* acc);

// compactTileF16c may run where cpu::hasAvxF16c() (core/cpu.h).

}  // namespace relume::detail
