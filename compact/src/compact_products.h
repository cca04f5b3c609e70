// The products over a tile's 3072-row matrices that relume-compact's factoring
// spends its time in (compact_factor.cpp), without packing copies: every
// operand is read where it lies, column-major. Three builds of the same code
// (compact_products.cpp): portable (SSE2), AVX2 + FMA and AVX-512, each of
// the latter a shared library of its own whose symbols are hidden, the widest
// the CPU runs chosen at run time (compact_factor.cpp). Sums run in the
// builds' vector lanes, so the builds' results differ in rounding only.
#pragma once

#include <cstddef>
#include <cstdint>

namespace relume::detail {

struct ProductKernels {
    // z (p × q, column-major, leading dimension p) = xᵀ y for x (m × p) and
    // y (m × q), both column-major with leading dimension m; sums in float.
    void (*dot)(const float* x, size_t p, const float* y, size_t q, size_t m, float* z);
    // The same with every product and sum in double (the float inputs are
    // converted first): for Gram matrices, whose use cancels to small terms.
    void (*dotDouble)(const float* x, size_t p, const float* y, size_t q, size_t m, double* z);
    // y (m × q, column-major, leading dimension m) = alpha · y + x · c for x
    // (m × p, column-major) and c (p × q, ROW-major: c[i·q + j]); alpha 0 or 1
    // (0: y is only written).
    void (*multiply)(const float* x, size_t p, const float* c, size_t q, size_t m, float alpha,
                     float* y);
    // The sparse sign sketch y = a · Ω for a (m × n, column-major) and y
    // (m × s, column-major, overwritten): column i of a is added to
    // `perColumn` of y's columns, entry targets[i·perColumn + t] naming the
    // column (bits 0–30) and its sign (bit 31 set: subtracted).
    void (*sketch)(const float* a, size_t n, size_t m, const uint32_t* targets, size_t perColumn,
                   size_t s, float* y);
    // One column's share of the same sketch, for a sketch summed while A's
    // columns are decoded: y_t ← y_t ± a for each of `perColumn` entries of
    // `targets` (as above), a and y's columns m long.
    void (*sketchColumn)(const float* a, size_t m, const uint32_t* targets, size_t perColumn,
                         float* y);
    // The largest |x_i| of `count` finite values.
    float (*largestMagnitude)(const float* x, size_t count);
    // x_i ← (x_i · f1) · f2, each product rounded as float's; returns Σ x_i²
    // of the results, in double.
    double (*scaleSquares)(float* x, size_t count, float f1, float f2);
};

// The portable build's kernels.
const ProductKernels& productKernels();
// The AVX2 + FMA build's: call only where the CPU has AVX2 and FMA.
const ProductKernels& productKernelsAvx2();
// The AVX-512 (F, CD, DQ, BW, VL) build's: call only where the CPU has them.
const ProductKernels& productKernelsAvx512();

}  // namespace relume::detail
