#include "compact_kernel.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "relume/cache_format/format.h"
#include "relume/core/cpu.h"
#include "relume/core/simd.h"

namespace relume::detail {

namespace {
constexpr uint32_t kPixels = cache::kPixelsPerTile;
constexpr uint32_t kRows = cache::kCompactRows;
}  // namespace

void compactCoefficientsScalar(const CompactTileFactors32& f, const float* w, float* y) {
    const size_t n = f.columns;
    const float* wr = w;
    const float* wg = w + n;
    const float* wb = w + 2 * n;
    for (uint32_t j = 0; j < f.rank; ++j) {
        const float* row = f.vt + size_t{j} * n;
        float sr[8] = {}, sg[8] = {}, sb[8] = {};
        size_t i = 0;
        for (; i + 8 <= n; i += 8)
            for (int k = 0; k < 8; ++k) {
                const float v = row[i + k];
                sr[k] = sr[k] + v * wr[i + k];
                sg[k] = sg[k] + v * wg[i + k];
                sb[k] = sb[k] + v * wb[i + k];
            }
        for (; i < n; ++i) {
            sr[0] = sr[0] + row[i] * wr[i];
            sg[0] = sg[0] + row[i] * wg[i];
            sb[0] = sb[0] + row[i] * wb[i];
        }
        float yr = 0, yg = 0, yb = 0;
        for (int k = 0; k < 8; ++k) yr += sr[k], yg += sg[k], yb += sb[k];
        y[j] = f.sigma[j] * yr, y[f.rank + j] = f.sigma[j] * yg,
        y[2 * f.rank + j] = f.sigma[j] * yb;
    }
}

void compactTileScalar(const CompactTileFactors32& f, const float* w, float* y, float* acc) {
    compactCoefficientsScalar(f, w, y);
    std::fill(acc, acc + kRows, 0.0f);
    for (uint32_t j = 0; j < f.rank; ++j) {
        const float* u = f.u + size_t{j} * kRows;
        for (uint32_t c = 0; c < 3; ++c) {
            const float yc = y[c * f.rank + j];
            for (uint32_t p = 0; p < kPixels; ++p)
                acc[c * kPixels + p] = acc[c * kPixels + p] + u[c * kPixels + p] * yc;
        }
    }
}

#if defined(__x86_64__)

__attribute__((target("avx,f16c"))) void compactCoefficientsF16c(const CompactTileFactors16& f,
                                                                 const float* w, float* y) {
    const size_t n = f.columns;
    const float* wr = w;
    const float* wg = w + n;
    const float* wb = w + 2 * n;
    for (uint32_t j = 0; j < f.rank; ++j) {
        const uint16_t* row = f.vt + size_t{j} * n;
        __m256 ar = _mm256_setzero_ps(), ag = _mm256_setzero_ps(), ab = _mm256_setzero_ps();
        size_t i = 0;
        for (; i + 8 <= n; i += 8) {
            const __m256 v =
                _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + i)));
            ar = _mm256_add_ps(ar, _mm256_mul_ps(v, _mm256_loadu_ps(wr + i)));
            ag = _mm256_add_ps(ag, _mm256_mul_ps(v, _mm256_loadu_ps(wg + i)));
            ab = _mm256_add_ps(ab, _mm256_mul_ps(v, _mm256_loadu_ps(wb + i)));
        }
        alignas(32) float sr[8], sg[8], sb[8];
        _mm256_store_ps(sr, ar);
        _mm256_store_ps(sg, ag);
        _mm256_store_ps(sb, ab);
        for (; i < n; ++i) {
            const float v = _cvtsh_ss(row[i]);
            sr[0] = sr[0] + v * wr[i];
            sg[0] = sg[0] + v * wg[i];
            sb[0] = sb[0] + v * wb[i];
        }
        float yr = 0, yg = 0, yb = 0;
        for (int k = 0; k < 8; ++k) yr += sr[k], yg += sg[k], yb += sb[k];
        y[j] = f.sigma[j] * yr, y[f.rank + j] = f.sigma[j] * yg,
        y[2 * f.rank + j] = f.sigma[j] * yb;
    }
}

__attribute__((target("avx,f16c"))) void floatsFromHalves(const uint16_t* h, size_t count,
                                                          float* out) {
    size_t i = 0;
    for (; i + 8 <= count; i += 8)
        _mm256_storeu_ps(out + i,
                         _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(h + i))));
    for (; i < count; ++i) out[i] = _cvtsh_ss(h[i]);
}

__attribute__((target("avx,f16c"))) void compactTileF16c(const CompactTileFactors16& f,
                                                         const float* w, float* y, float* acc) {
    compactCoefficientsF16c(f, w, y);
    for (uint32_t p = 0; p < kRows; p += 8) _mm256_storeu_ps(acc + p, _mm256_setzero_ps());
    for (uint32_t j = 0; j < f.rank; ++j) {
        const uint16_t* u = f.u + size_t{j} * kRows;
        for (uint32_t c = 0; c < 3; ++c) {
            const __m256 yc = _mm256_set1_ps(y[c * f.rank + j]);
            float* out = acc + c * kPixels;
            const uint16_t* uc = u + c * kPixels;
            for (uint32_t p = 0; p < kPixels; p += 8) {
                const __m256 uv =
                    _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(uc + p)));
                _mm256_storeu_ps(out + p,
                                 _mm256_add_ps(_mm256_loadu_ps(out + p), _mm256_mul_ps(uv, yc)));
            }
        }
    }
}

namespace {

// Σ of a vector's lanes.
__attribute__((target("avx"))) inline float sum8(__m256 v) {
    const __m128 h = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    const __m128 q = _mm_add_ps(h, _mm_movehl_ps(h, h));
    return _mm_cvtss_f32(_mm_add_ss(q, _mm_movehdup_ps(q)));
}

// Lanes [0, m) set: for maskload of a row's last m < 8 columns.
__attribute__((target("avx2"))) inline __m256i firstLanes8(size_t m) {
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(m)),
                              _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

// GCC 12's _mm512_cvtph_ps, _mm512_castps512_ps256 and _mm512_reduce_add_ps pass an undefined
// vector that -Wmaybe-uninitialized reports; the zero-masked forms do not.
constexpr __mmask16 kAll16 = 0xFFFF;

__attribute__((target("avx512f"))) inline float sum16(__m512 v) {
    const __m512d d = _mm512_castps_pd(v);
    return sum8(_mm256_add_ps(_mm256_castpd_ps(_mm512_maskz_extractf64x4_pd(0xF, d, 0)),
                              _mm256_castpd_ps(_mm512_maskz_extractf64x4_pd(0xF, d, 1))));
}

// Halves ahead of each stream a pass prefetches (2 KiB): far enough to cover
// the memory's latency at the rate one core reads (~0.2 µs at ~10 GB/s),
// near enough to stay in L1 (8 streams × 2 KiB) until used.
constexpr size_t kPrefetchHalves = 1024;

// y_c[j..j+R) = σ ⊙ (Vᵀ rows j..j+R) · w_c: each weight vector loaded once for
// R rows, three FMA chains per row (8 lanes each), the last n mod 8 columns
// through a zero-padded copy (no load past the row: the last row of the
// mapping may end the file).
template <int R>
__attribute__((target("avx2,fma,f16c"))) inline void vtRowsAvx2(const CompactTileFactors16& f,
                                                                const float* w, uint32_t j,
                                                                float* y) {
    const size_t n = f.columns;
    const float* wr = w;
    const float* wg = w + n;
    const float* wb = w + 2 * n;
    const uint16_t* row[R];
    __m256 a[R][3];
    for (int k = 0; k < R; ++k) {
        row[k] = f.vt + size_t{j + static_cast<uint32_t>(k)} * n;
        a[k][0] = a[k][1] = a[k][2] = _mm256_setzero_ps();
    }
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        const __m256 xr = _mm256_loadu_ps(wr + i), xg = _mm256_loadu_ps(wg + i),
                     xb = _mm256_loadu_ps(wb + i);
        for (int k = 0; k < R; ++k) {
            if ((i & 31) == 0)
                _mm_prefetch(reinterpret_cast<const char*>(row[k] + i + kPrefetchHalves),
                             _MM_HINT_T0);
            const __m256 v =
                _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row[k] + i)));
            a[k][0] = _mm256_fmadd_ps(v, xr, a[k][0]);
            a[k][1] = _mm256_fmadd_ps(v, xg, a[k][1]);
            a[k][2] = _mm256_fmadd_ps(v, xb, a[k][2]);
        }
    }
    if (i < n) {
        const size_t m = n - i;
        const __m256i mask = firstLanes8(m);
        const __m256 xr = _mm256_maskload_ps(wr + i, mask), xg = _mm256_maskload_ps(wg + i, mask),
                     xb = _mm256_maskload_ps(wb + i, mask);
        for (int k = 0; k < R; ++k) {
            alignas(16) uint16_t tail[8] = {};
            std::memcpy(tail, row[k] + i, m * sizeof(uint16_t));
            const __m256 v =
                _mm256_cvtph_ps(_mm_load_si128(reinterpret_cast<const __m128i*>(tail)));
            a[k][0] = _mm256_fmadd_ps(v, xr, a[k][0]);
            a[k][1] = _mm256_fmadd_ps(v, xg, a[k][1]);
            a[k][2] = _mm256_fmadd_ps(v, xb, a[k][2]);
        }
    }
    for (int k = 0; k < R; ++k) {
        const uint32_t jk = j + static_cast<uint32_t>(k);
        for (uint32_t c = 0; c < 3; ++c) y[c * f.rank + jk] = f.sigma[jk] * sum8(a[k][c]);
    }
}

// acc[channel c] += Σ_{k<R} U[:, j+k] · y_c[j+k]: each accumulator loaded and
// stored once for R columns of U.
template <int R>
__attribute__((target("avx2,fma,f16c"))) inline void uColumnsAvx2(const CompactTileFactors16& f,
                                                                  const float* y, uint32_t j,
                                                                  float* acc) {
    const uint16_t* u[R];
    for (int k = 0; k < R; ++k) u[k] = f.u + size_t{j + static_cast<uint32_t>(k)} * kRows;
    for (uint32_t c = 0; c < 3; ++c) {
        __m256 yc[R];
        for (int k = 0; k < R; ++k)
            yc[k] = _mm256_set1_ps(y[c * f.rank + j + static_cast<uint32_t>(k)]);
        for (uint32_t p = c * kPixels; p < (c + 1) * kPixels; p += 8) {
            __m256 a = _mm256_load_ps(acc + p);
            for (int k = 0; k < R; ++k) {
                if ((p & 31) == 0)
                    _mm_prefetch(reinterpret_cast<const char*>(u[k] + p + kPrefetchHalves),
                                 _MM_HINT_T0);
                const __m256 uv =
                    _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(u[k] + p)));
                a = _mm256_fmadd_ps(uv, yc[k], a);
            }
            _mm256_store_ps(acc + p, a);
        }
    }
}

template <int R>
__attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,f16c,fma"))) inline void vtRowsAvx512(
    const CompactTileFactors16& f, const float* w, uint32_t j, float* y) {
    const size_t n = f.columns;
    const float* wr = w;
    const float* wg = w + n;
    const float* wb = w + 2 * n;
    const uint16_t* row[R];
    __m512 a[R][3];
    for (int k = 0; k < R; ++k) {
        row[k] = f.vt + size_t{j + static_cast<uint32_t>(k)} * n;
        a[k][0] = a[k][1] = a[k][2] = _mm512_setzero_ps();
    }
    size_t i = 0;
    for (; i + 16 <= n; i += 16) {
        const __m512 xr = _mm512_loadu_ps(wr + i), xg = _mm512_loadu_ps(wg + i),
                     xb = _mm512_loadu_ps(wb + i);
        for (int k = 0; k < R; ++k) {
            if ((i & 31) == 0)
                _mm_prefetch(reinterpret_cast<const char*>(row[k] + i + kPrefetchHalves),
                             _MM_HINT_T0);
            const __m512 v = _mm512_maskz_cvtph_ps(
                kAll16, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row[k] + i)));
            a[k][0] = _mm512_fmadd_ps(v, xr, a[k][0]);
            a[k][1] = _mm512_fmadd_ps(v, xg, a[k][1]);
            a[k][2] = _mm512_fmadd_ps(v, xb, a[k][2]);
        }
    }
    if (i < n) {
        // Masked loads: the lanes past the row are neither read nor faulted.
        const __mmask16 mask = static_cast<__mmask16>((1u << (n - i)) - 1u);
        const __m512 xr = _mm512_maskz_loadu_ps(mask, wr + i),
                     xg = _mm512_maskz_loadu_ps(mask, wg + i),
                     xb = _mm512_maskz_loadu_ps(mask, wb + i);
        for (int k = 0; k < R; ++k) {
            const __m512 v =
                _mm512_maskz_cvtph_ps(kAll16, _mm256_maskz_loadu_epi16(mask, row[k] + i));
            a[k][0] = _mm512_fmadd_ps(v, xr, a[k][0]);
            a[k][1] = _mm512_fmadd_ps(v, xg, a[k][1]);
            a[k][2] = _mm512_fmadd_ps(v, xb, a[k][2]);
        }
    }
    for (int k = 0; k < R; ++k) {
        const uint32_t jk = j + static_cast<uint32_t>(k);
        for (uint32_t c = 0; c < 3; ++c) y[c * f.rank + jk] = f.sigma[jk] * sum16(a[k][c]);
    }
}

template <int R>
__attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,f16c,fma"))) inline void uColumnsAvx512(
    const CompactTileFactors16& f, const float* y, uint32_t j, float* acc) {
    const uint16_t* u[R];
    for (int k = 0; k < R; ++k) u[k] = f.u + size_t{j + static_cast<uint32_t>(k)} * kRows;
    for (uint32_t c = 0; c < 3; ++c) {
        __m512 yc[R];
        for (int k = 0; k < R; ++k)
            yc[k] = _mm512_set1_ps(y[c * f.rank + j + static_cast<uint32_t>(k)]);
        for (uint32_t p = c * kPixels; p < (c + 1) * kPixels; p += 16) {
            __m512 a = _mm512_load_ps(acc + p);
            for (int k = 0; k < R; ++k) {
                if ((p & 31) == 0)
                    _mm_prefetch(reinterpret_cast<const char*>(u[k] + p + kPrefetchHalves),
                                 _MM_HINT_T0);
                const __m512 uv = _mm512_maskz_cvtph_ps(
                    kAll16, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(u[k] + p)));
                a = _mm512_fmadd_ps(uv, yc[k], a);
            }
            _mm512_store_ps(acc + p, a);
        }
    }
}

}  // namespace

__attribute__((target("avx2,fma,f16c"))) void compactCoefficientsAvx2(const CompactTileFactors16& f,
                                                                      const float* w, float* y) {
    uint32_t j = 0;
    for (; j + 4 <= f.rank; j += 4) vtRowsAvx2<4>(f, w, j, y);
    for (; j < f.rank; ++j) vtRowsAvx2<1>(f, w, j, y);
}

__attribute__((target("avx2,fma,f16c"))) void compactTileAvx2(const CompactTileFactors16& f,
                                                              const float* w, float* y,
                                                              float* acc) {
    compactCoefficientsAvx2(f, w, y);
    for (uint32_t p = 0; p < kRows; p += 8) _mm256_store_ps(acc + p, _mm256_setzero_ps());
    uint32_t j = 0;
    for (; j + 4 <= f.rank; j += 4) uColumnsAvx2<4>(f, y, j, acc);
    for (; j < f.rank; ++j) uColumnsAvx2<1>(f, y, j, acc);
}

__attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,f16c,fma"))) void
compactCoefficientsAvx512(const CompactTileFactors16& f, const float* w, float* y) {
    uint32_t j = 0;
    for (; j + 8 <= f.rank; j += 8) vtRowsAvx512<8>(f, w, j, y);
    for (; j + 4 <= f.rank; j += 4) vtRowsAvx512<4>(f, w, j, y);
    for (; j < f.rank; ++j) vtRowsAvx512<1>(f, w, j, y);
}

__attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,f16c,fma"))) void compactTileAvx512(
    const CompactTileFactors16& f, const float* w, float* y, float* acc) {
    compactCoefficientsAvx512(f, w, y);
    for (uint32_t p = 0; p < kRows; p += 16) _mm512_store_ps(acc + p, _mm512_setzero_ps());
    uint32_t j = 0;
    for (; j + 8 <= f.rank; j += 8) uColumnsAvx512<8>(f, y, j, acc);
    for (; j + 4 <= f.rank; j += 4) uColumnsAvx512<4>(f, y, j, acc);
    for (; j < f.rank; ++j) uColumnsAvx512<1>(f, y, j, acc);
}

bool compactKernelSupported(CompactKernel kernel) {
    switch (kernel) {
        case CompactKernel::Best:
        case CompactKernel::Scalar:
            return true;
        case CompactKernel::F16c:
            return cpu::hasAvxF16c();
        case CompactKernel::Avx2:
            return cpu::hasAvx2Fma() && cpu::hasAvxF16c();
        case CompactKernel::Avx512:
            return cpu::hasAvx512Skx() && cpu::hasAvxF16c();
    }
    return false;
}

#else

void floatsFromHalves(const uint16_t*, size_t, float*) {}
void compactCoefficientsF16c(const CompactTileFactors16&, const float*, float*) {}
void compactCoefficientsAvx2(const CompactTileFactors16&, const float*, float*) {}
void compactCoefficientsAvx512(const CompactTileFactors16&, const float*, float*) {}
void compactTileF16c(const CompactTileFactors16&, const float*, float*, float*) {}
void compactTileAvx2(const CompactTileFactors16&, const float*, float*, float*) {}
void compactTileAvx512(const CompactTileFactors16&, const float*, float*, float*) {}

bool compactKernelSupported(CompactKernel kernel) {
    return kernel == CompactKernel::Best || kernel == CompactKernel::Scalar;
}

#endif

CompactKernel bestCompactKernel() {
    static const CompactKernel best = [] {
        const SimdLimit limit = simdLimit();
        if (limit == SimdLimit::Native && compactKernelSupported(CompactKernel::Avx512))
            return CompactKernel::Avx512;
        if (limit != SimdLimit::Scalar && compactKernelSupported(CompactKernel::Avx2))
            return CompactKernel::Avx2;
        if (limit != SimdLimit::Scalar && compactKernelSupported(CompactKernel::F16c))
            return CompactKernel::F16c;
        return CompactKernel::Scalar;
    }();
    return best;
}

const char* compactKernelName(CompactKernel kernel) {
    switch (kernel) {
        case CompactKernel::Best:
            return "best";
        case CompactKernel::Scalar:
            return "scalar";
        case CompactKernel::F16c:
            return "f16c";
        case CompactKernel::Avx2:
            return "avx2";
        case CompactKernel::Avx512:
            return "avx512";
    }
    return "?";
}

double compactKernelErrorBound(uint32_t rank, uint32_t columns) {
    // ⌈n/8⌉ + 8: a lane's share of the columns and at most 7 tail columns
    // added to one lane; 16: the partial sums added (sequentially in the
    // scalar kernel); 1: σ; rank + 1: U's sum and its products.
    const double k = std::ceil(columns / 8.0) + 8 + 16 + 1 + rank + 1;
    const double u = std::ldexp(1.0, -24);
    return k * u / (1 - k * u);
}

}  // namespace relume::detail
