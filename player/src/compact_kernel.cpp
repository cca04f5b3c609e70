#include "compact_kernel.h"

#include <algorithm>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "relume/cache_format/format.h"

namespace relume::detail {

namespace {
constexpr uint32_t kPixels = cache::kPixelsPerTile;
constexpr uint32_t kRows = cache::kCompactRows;
}  // namespace

void compactTileScalar(const CompactTileFactors32& f, const float* w, float* y, float* acc) {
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

__attribute__((target("avx,f16c"))) void compactTileF16c(const CompactTileFactors16& f,
                                                         const float* w, float* y, float* acc) {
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

#else

void compactTileF16c(const CompactTileFactors16&, const float*, float*, float*) {}

#endif

}  // namespace relume::detail
