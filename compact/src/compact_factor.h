// One tile's low-rank factorisation for relume-compact (compact_factor.cpp,
// docs/player.md "Compact combine"): the blocked randomised range finder with
// its error indicator, the singular values and vectors of the small QᵀA from
// the eigenproblem of (QᵀA)(QᵀA)ᵀ, truncation to the smallest rank within the
// tolerance, U and V rounded to binary16 and the residual bounded on the
// rounded values from small products (no further pass over A). The products
// over the tile's rows run in the widest of three builds (compact_products.h)
// the CPU runs, chosen at run time.
#pragma once

#include <cstdint>
#include <vector>

namespace relume::detail {

struct FactorOptions {
    double tolerance = 0.01;  // ‖A − Â‖_F ≤ tolerance · ‖A‖_F
    uint32_t maxRank = 0;     // 0: no cap
    uint32_t blockSize = 16;
    uint64_t seed = 1;  // the sketch's random numbers
    // Optional: extraCount columns (n × extraCount, column-major; borrowed
    // for the call) whose products with A come back in FactorResult::
    // extraProducts (one pass over A, in float).
    const float* extraColumns = nullptr;
    uint32_t extraCount = 0;
    // Optional: A · Ω of firstSketch(n, options) (3072 × its columns,
    // column-major; borrowed for the call), summed by the caller while it
    // made A: taken instead of the factoring's first pass over A.
    const float* firstSketchValues = nullptr;
    // A tile of more bytes than this (3072 × n floats) is read from memory
    // for each pass: the blocks sketched ahead are then orthonormalised
    // together and their rows of B made in one pass (the same result).
    size_t aggregateBytes = size_t{32} << 20;
};

// A sparse sign sketch's Ω: per column of A, `perColumn` entries naming a
// sketch column (bits 0–30) and its sign (bit 31 set: subtracted), as
// ProductKernels::sketch and sketchColumn take them.
struct SketchTargets {
    size_t columns = 0, perColumn = 0;
    std::vector<uint32_t> targets;  // n × perColumn
};
// The first sketch the factoring of n columns under `options` takes (the
// same random numbers): no columns where it starts with a Gaussian block.
SketchTargets firstSketch(uint32_t n, const FactorOptions& options);

struct FactorResult {
    std::vector<float> sigma;  // r
    std::vector<float> u;      // r × 3072, column j contiguous, binary16-exact
    std::vector<float> vt;     // r × n, row j contiguous, binary16-exact
    double residualSquared = 0;  // an upper bound of ‖A − U diag(σ) Vᵀ‖_F²
    bool capped = false;  // the rank cap stopped it above the tolerance
    std::vector<float> extraProducts;  // 3072 × extraCount, column-major: A · extraColumns
};

struct ProductKernels;

// `columns`: the 3072 × n matrix A, column-major (column i the i-th tree's
// image, planar channels); `normSquared` = ‖A‖_F² > 0. Thread-safe.
FactorResult factorImageMatrix(const float* columns, uint32_t n, double normSquared,
                               const FactorOptions& options);
// The same with the products of `kernels` (compact_products.h), which the
// caller's CPU must run.
FactorResult factorImageMatrixWith(const ProductKernels& kernels, const float* columns, uint32_t n,
                                   double normSquared, const FactorOptions& options);
// The same with the AVX2 + FMA products: call only where avx2FactoringUsable().
FactorResult factorImageMatrixAvx2(const float* columns, uint32_t n, double normSquared,
                                   const FactorOptions& options);
// The same with the AVX-512 (F, CD, DQ, BW, VL) products: call only
// where avx512FactoringUsable().
FactorResult factorImageMatrixAvx512(const float* columns, uint32_t n, double normSquared,
                                     const FactorOptions& options);
// The widest kernels this build has of at most `lanes` float lanes (16:
// AVX-512, 8: AVX2 + FMA, 4: portable): call with 16 only where
// avx512FactoringUsable(), with 8 only where avx2FactoringUsable().
const ProductKernels& builtKernels(int lanes);
// The kernels of the widest build that this build has, the CPU runs and
// RELUME_SIMD allows (scalar: the portable one; avx2: at most the AVX2 one).
const ProductKernels& chosenProductKernels();
// Whether this build has the AVX2 + FMA factoring (relume_compact_avx2) and
// the CPU runs it (cpu::hasAvx2Fma, relume/core/cpu.h).
bool avx2FactoringUsable();
// Whether this build has the AVX-512 factoring (relume_compact_avx512) and
// the CPU runs it (cpu::hasAvx512Skx and cpu::hasAvx2Fma).
bool avx512FactoringUsable();

}  // namespace relume::detail
