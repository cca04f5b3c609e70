// The factoring's products (compact_products.h). This file is compiled three
// times: into relume_compact for any x86-64 (SSE2: 4 lanes), and into
// relume_compact_avx2 (8 lanes, FMA) and relume_compact_avx512 (16 lanes),
// shared libraries of their own whose symbols are hidden and bound locally,
// so that nothing else ever runs their code on a CPU without the
// instructions. The lanes are GCC's vector types: the compiler maps them to
// the build's registers, and the register blocks below are sized to fit them
// (16 registers below AVX-512, 32 with it).
#include <algorithm>
#include <cstring>
#include <vector>

#include "compact_products.h"

#ifndef RELUME_PRODUCTS_FUNCTION
#define RELUME_PRODUCTS_FUNCTION productKernels
#define RELUME_PRODUCTS_WIDTH 4
#define RELUME_PRODUCTS_EXPORT
#else
#define RELUME_PRODUCTS_EXPORT __attribute__((visibility("default")))
#endif

namespace relume::detail {

namespace {

constexpr size_t kWidth = RELUME_PRODUCTS_WIDTH;
typedef float VecF __attribute__((vector_size(4 * RELUME_PRODUCTS_WIDTH)));
typedef double VecD __attribute__((vector_size(8 * RELUME_PRODUCTS_WIDTH)));

// Register blocks: the dot products' (columns of x × columns of y) and the
// multiply's (vectors of rows × columns of c), as many accumulators as the
// build's registers hold beside the operands.
constexpr int kDotX = kWidth == 16 ? 4 : 3, kDotY = kWidth == 16 ? 6 : 4;
constexpr int kDotDoubleX = 2, kDotDoubleY = kWidth == 16 ? 6 : 3;
constexpr int kMulRows = kWidth == 8 ? 1 : 2, kMulColumns = kWidth == 4 ? 6 : 12;
constexpr int kSketchRows = 4;

inline VecF loadF(const float* p) {
    VecF v;
    std::memcpy(&v, p, sizeof v);
    return v;
}
inline void storeF(float* p, VecF v) {
    std::memcpy(p, &v, sizeof v);
}

template <class T>
struct Lanes;
template <>
struct Lanes<float> {
    using Vec = VecF;
    static Vec load(const float* p) { return loadF(p); }
};
template <>
struct Lanes<double> {
    using Vec = VecD;
    static Vec load(const float* p) { return __builtin_convertvector(loadF(p), VecD); }
};

// z(i, j) = Σ_r x(r, i) y(r, j) for NX columns of x and NY of y.
template <class T, int NX, int NY>
void dotBlock(const float* x, const float* y, size_t m, T* z, size_t ldz) {
    using L = Lanes<T>;
    typename L::Vec acc[NX][NY] = {};
    size_t r = 0;
    for (; r + kWidth <= m; r += kWidth) {
        typename L::Vec xv[NX];
        for (int a = 0; a < NX; ++a) xv[a] = L::load(x + size_t(a) * m + r);
        for (int b = 0; b < NY; ++b) {
            const typename L::Vec yv = L::load(y + size_t(b) * m + r);
            for (int a = 0; a < NX; ++a) acc[a][b] += xv[a] * yv;
        }
    }
    for (int a = 0; a < NX; ++a)
        for (int b = 0; b < NY; ++b) {
            T s = 0;
            for (size_t l = 0; l < kWidth; ++l) s += acc[a][b][l];
            for (size_t t = r; t < m; ++t)
                s += static_cast<T>(x[size_t(a) * m + t]) * static_cast<T>(y[size_t(b) * m + t]);
            z[size_t(a) + size_t(b) * ldz] = s;
        }
}

template <class T, int NX, int NY>
void dotAny(size_t nx, size_t ny, const float* x, const float* y, size_t m, T* z, size_t ldz) {
    if constexpr (NX > 1)
        if (nx < NX) return dotAny<T, NX - 1, NY>(nx, ny, x, y, m, z, ldz);
    if constexpr (NY > 1)
        if (ny < NY) return dotAny<T, NX, NY - 1>(nx, ny, x, y, m, z, ldz);
    dotBlock<T, NX, NY>(x, y, m, z, ldz);
}

// x, the larger operand where it is a tile, is the outer loop: each group of
// its columns is read from memory once and from the nearer caches for every
// group of y's.
// xᵀx (x and y the same): the blocks on and above the diagonal only, the
// rest mirrored (each entry's sum the same either way: x_i·x_j = x_j·x_i,
// added in the same order).
template <class T, int NX, int NY>
void dotAll(const float* x, size_t p, const float* y, size_t q, size_t m, T* z) {
    const bool gram = x == y && p == q;
    for (size_t i = 0; i < p; i += NX)
        for (size_t j = 0; j < q; j += NY) {
            if (gram && j + NY <= i) continue;  // wholly below the diagonal
            dotAny<T, NX, NY>(std::min<size_t>(NX, p - i), std::min<size_t>(NY, q - j), x + i * m,
                              y + j * m, m, z + i + j * p, p);
        }
    if (gram)
        for (size_t j = 0; j < q; ++j)
            for (size_t i = j + 1; i < p; ++i)
                if ((j / NY + 1) * NY <= i / NX * NX) z[i + j * p] = z[j + i * p];
}

void dot(const float* x, size_t p, const float* y, size_t q, size_t m, float* z) {
    dotAll<float, kDotX, kDotY>(x, p, y, q, m, z);
}
void dotDouble(const float* x, size_t p, const float* y, size_t q, size_t m, double* z) {
    dotAll<double, kDotDoubleX, kDotDoubleY>(x, p, y, q, m, z);
}

// Rows [row, row + R·kWidth) and columns [col, col + NC) of y = alpha y + x c.
template <int R, int NC>
void multiplyBlock(const float* x, size_t p, const float* c, size_t q, size_t m, size_t row,
                   size_t col, float alpha, float* y) {
    VecF acc[R][NC] = {};
    for (size_t j = 0; j < p; ++j) {
        VecF xv[R];
        for (int v = 0; v < R; ++v) xv[v] = loadF(x + j * m + row + size_t(v) * kWidth);
        const float* cj = c + j * q + col;
        for (int k = 0; k < NC; ++k)
            for (int v = 0; v < R; ++v) acc[v][k] += xv[v] * cj[k];
    }
    for (int k = 0; k < NC; ++k)
        for (int v = 0; v < R; ++v) {
            float* out = y + (col + size_t(k)) * m + row + size_t(v) * kWidth;
            storeF(out, alpha != 0 ? acc[v][k] + loadF(out) * alpha : acc[v][k]);
        }
}

template <int R, int NC>
void multiplyAny(size_t nc, const float* x, size_t p, const float* c, size_t q, size_t m,
                 size_t row, size_t col, float alpha, float* y) {
    if constexpr (NC > 1)
        if (nc < NC) return multiplyAny<R, NC - 1>(nc, x, p, c, q, m, row, col, alpha, y);
    multiplyBlock<R, NC>(x, p, c, q, m, row, col, alpha, y);
}

void multiply(const float* x, size_t p, const float* c, size_t q, size_t m, float alpha, float* y) {
    size_t row = 0;
    for (; row + kMulRows * kWidth <= m; row += kMulRows * kWidth)
        for (size_t col = 0; col < q; col += kMulColumns)
            multiplyAny<kMulRows, kMulColumns>(std::min<size_t>(kMulColumns, q - col), x, p, c, q,
                                               m, row, col, alpha, y);
    for (; row + kWidth <= m; row += kWidth)
        for (size_t col = 0; col < q; col += kMulColumns)
            multiplyAny<1, kMulColumns>(std::min<size_t>(kMulColumns, q - col), x, p, c, q, m, row,
                                        col, alpha, y);
    for (; row < m; ++row)
        for (size_t col = 0; col < q; ++col) {
            float s = 0;
            for (size_t j = 0; j < p; ++j) s += x[j * m + row] * c[j * q + col];
            float& out = y[col * m + row];
            out = alpha != 0 ? out * alpha + s : s;
        }
}

// a's columns in panels of kSketchPanel, rows in chunks of kSketchRows
// vectors: each panel's chunk added into a buffer that holds the chunk's
// rows of every sketch column side by side, and stays in the first-level
// cache (y's columns, 12 KB apart, would fall in the same cache sets), while
// the panel, in the second-level cache, is read once for all its targets.
// a is read in order, once; y once per panel. The signs as factors (exact):
// a branch on a random sign would be mispredicted every other time.
void sketch(const float* a, size_t n, size_t m, const uint32_t* targets, size_t perColumn, size_t s,
            float* y) {
    constexpr size_t kChunk = kSketchRows * kWidth, kSketchPanel = 64;
    std::vector<float> buffer(s * kChunk);
    std::vector<float> signs(n * perColumn);
    for (size_t e = 0; e < n * perColumn; ++e) {
        const uint32_t bits = 0x3F800000u | (targets[e] & 0x80000000u);  // ±1
        std::memcpy(&signs[e], &bits, sizeof bits);
    }
    for (size_t col = 0; col < s; ++col) std::memset(y + col * m, 0, m * sizeof(float));
    for (size_t first = 0; first < n; first += kSketchPanel) {
        const size_t last = std::min(n, first + kSketchPanel);
        size_t row = 0;
        for (; row + kChunk <= m; row += kChunk) {
            for (size_t col = 0; col < s; ++col)
                std::memcpy(buffer.data() + col * kChunk, y + col * m + row,
                            kChunk * sizeof(float));
            for (size_t i = first; i < last; ++i) {
                VecF av[kSketchRows];
                for (size_t v = 0; v < kSketchRows; ++v)
                    av[v] = loadF(a + i * m + row + v * kWidth);
                for (size_t t = 0; t < perColumn; ++t) {
                    const size_t e = i * perColumn + t;
                    float* out = buffer.data() + size_t(targets[e] & 0x7FFFFFFFu) * kChunk;
                    for (size_t v = 0; v < kSketchRows; ++v)
                        storeF(out + v * kWidth, loadF(out + v * kWidth) + av[v] * signs[e]);
                }
            }
            for (size_t col = 0; col < s; ++col)
                std::memcpy(y + col * m + row, buffer.data() + col * kChunk,
                            kChunk * sizeof(float));
        }
        for (; row < m; ++row)
            for (size_t i = first; i < last; ++i)
                for (size_t t = 0; t < perColumn; ++t) {
                    const size_t e = i * perColumn + t;
                    y[size_t(targets[e] & 0x7FFFFFFFu) * m + row] += a[i * m + row] * signs[e];
                }
    }
}

// The column (12 KB, just decoded: in the first-level cache) added into each
// of its target columns of y (a sketch of 64 columns: 768 KB, in the second).
void sketchColumn(const float* a, size_t m, const uint32_t* targets, size_t perColumn, float* y) {
    for (size_t t = 0; t < perColumn; ++t) {
        const uint32_t bits = 0x3F800000u | (targets[t] & 0x80000000u);  // ±1
        float sign;
        std::memcpy(&sign, &bits, sizeof sign);
        float* out = y + size_t(targets[t] & 0x7FFFFFFFu) * m;
        size_t row = 0;
        for (; row + kWidth <= m; row += kWidth)
            storeF(out + row, loadF(out + row) + loadF(a + row) * sign);
        for (; row < m; ++row) out[row] += a[row] * sign;
    }
}

// Lane-wise maxima of the magnitudes' bits, which order as unsigned integers
// do for finite values.
float largestMagnitude(const float* x, size_t count) {
    typedef uint32_t VecU __attribute__((vector_size(4 * RELUME_PRODUCTS_WIDTH)));
    VecU most = {};
    size_t i = 0;
    for (; i + kWidth <= count; i += kWidth) {
        VecU bits;
        std::memcpy(&bits, x + i, sizeof bits);
        bits &= 0x7FFFFFFFu;
        most = most > bits ? most : bits;
    }
    uint32_t largest = 0;
    for (size_t l = 0; l < kWidth; ++l) largest = std::max(largest, uint32_t(most[l]));
    for (; i < count; ++i) {
        uint32_t bits;
        std::memcpy(&bits, x + i, sizeof bits);
        largest = std::max(largest, bits & 0x7FFFFFFFu);
    }
    float result;
    std::memcpy(&result, &largest, sizeof result);
    return result;
}

// Two vectors of running sums in double: one sum's chain of additions would
// wait on every add.
double scaleSquares(float* x, size_t count, float f1, float f2) {
    VecD sums[2] = {};
    size_t i = 0;
    for (; i + 2 * kWidth <= count; i += 2 * kWidth)
        for (size_t v = 0; v < 2; ++v) {
            const VecF scaled = (loadF(x + i + v * kWidth) * f1) * f2;
            storeF(x + i + v * kWidth, scaled);
            const VecD d = __builtin_convertvector(scaled, VecD);
            sums[v] += d * d;
        }
    double sum = 0;
    for (size_t l = 0; l < kWidth; ++l) sum += sums[0][l] + sums[1][l];
    for (; i < count; ++i) {
        x[i] = (x[i] * f1) * f2;
        sum += static_cast<double>(x[i]) * static_cast<double>(x[i]);
    }
    return sum;
}

}  // namespace

RELUME_PRODUCTS_EXPORT const ProductKernels& RELUME_PRODUCTS_FUNCTION() {
    static const ProductKernels kernels{dot,          dotDouble,        multiply,    sketch,
                                        sketchColumn, largestMagnitude, scaleSquares};
    return kernels;
}

}  // namespace relume::detail
