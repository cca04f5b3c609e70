#include "relume/cache_format/rgbe.h"

#include <cmath>
#include <cstdlib>
#include <cstring>

#include <immintrin.h>

namespace relume::cache {

namespace {

uint32_t floatBits(float f) {
    uint32_t bits;
    std::memcpy(&bits, &f, sizeof bits);
    return bits;
}

float bitsFloat(uint32_t bits) {
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
}

// 2^(E − 136) for E = 1..255 (denormal below E = 10), 0 for E = 0: decoding
// is (m + 0.5) × this, exact in float.
struct DecodeScaleTable {
    float scale[256];
    DecodeScaleTable() {
        scale[0] = 0.0f;
        for (int e = 1; e < 256; ++e) scale[e] = std::ldexp(1.0f, e - 136);
    }
};
const DecodeScaleTable kDecodeScale;

// The combine's scale: 2^(E − 128) for E ≥ 2 and 0 for E ≤ 1, applied with the
// weight pre-multiplied by 2^−8, so that (m + 0.5)·2^(E−128)·(w·2^−8) is the
// same real number as (m + 0.5)·2^(E−136)·w, rounded once: identical results,
// but the scale is a plain normal float whose bits are (E − 1) << 23. E = 1
// (values near 1e-40, which the encoder never writes: anything under 1e-32 is
// black) combines as black.
struct CombineScaleTable {
    float scale[256];
    CombineScaleTable() {
        scale[0] = scale[1] = 0.0f;
        for (int e = 2; e < 256; ++e) scale[e] = std::ldexp(1.0f, e - 128);
    }
};
const CombineScaleTable kCombineScale;
constexpr float kCombineWeightScale = 0x1p-8f;

float sanitize(float c, RgbeEncodeCounts* counts) {
    if (std::isnan(c)) {
        if (counts) ++counts->notANumber;
        return 0.0f;
    }
    if (c < 0.0f) {
        if (counts) ++counts->negative;
        return 0.0f;
    }
    return c;
}

uint8_t mantissa(float c, float scale) {
    const float m = c * scale;                                    // exact: scale is a power of two
    return m >= 255.0f ? uint8_t{255} : static_cast<uint8_t>(m);  // truncation, as Ward
}

bool cpuHasAvx2() {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2");
}

void decodeScalar(const uint8_t* chunk, float* planar) {
    for (uint32_t p = 0; p < kPixelsPerTile; ++p) {
        const uint8_t* px = chunk + 4 * p;
        const float scale = kDecodeScale.scale[px[3]];
        planar[p] = (static_cast<float>(px[0]) + 0.5f) * scale;
        planar[kPixelsPerTile + p] = (static_cast<float>(px[1]) + 0.5f) * scale;
        planar[2 * kPixelsPerTile + p] = (static_cast<float>(px[2]) + 0.5f) * scale;
    }
}

void accumulateScalar(const uint8_t* chunk, const float w[3], float* acc) {
    const float weight[3] = {w[0] * kCombineWeightScale, w[1] * kCombineWeightScale, w[2] * kCombineWeightScale};
    for (uint32_t p = 0; p < kPixelsPerTile; ++p) {
        const uint8_t* px = chunk + 4 * p;
        const float scale = kCombineScale.scale[px[3]];
        for (uint32_t c = 0; c < 3; ++c) {
            const float decoded = (static_cast<float>(px[c]) + 0.5f) * scale;  // exact
            const float weighted = decoded * weight[c];
            acc[c * kPixelsPerTile + p] = acc[c * kPixelsPerTile + p] + weighted;
        }
    }
}

// 2^(E − 136) from the exponent bytes of 8 pixels, built from bits rather than
// a table gather: E ≥ 10 is a normal float with biased exponent E − 9; E in
// 1..9 is the denormal 2^(E−136) = bit (E + 13); E = 0 is 0.
__attribute__((target("avx2"))) inline __m256 decodeScaleAvx2(__m256i e) {
    const __m256i normalBits = _mm256_slli_epi32(_mm256_sub_epi32(e, _mm256_set1_epi32(9)), 23);
    const __m256i denormalBits =
        _mm256_sllv_epi32(_mm256_set1_epi32(1), _mm256_add_epi32(e, _mm256_set1_epi32(13)));
    const __m256i isNormal = _mm256_cmpgt_epi32(e, _mm256_set1_epi32(9));
    const __m256i isBlack = _mm256_cmpeq_epi32(e, _mm256_setzero_si256());
    const __m256i bits = _mm256_blendv_epi8(denormalBits, normalBits, isNormal);
    return _mm256_castsi256_ps(_mm256_andnot_si256(isBlack, bits));
}

struct Decoded8 {
    __m256 c[3];
};

__attribute__((target("avx2"))) inline Decoded8 decode8Avx2(const uint8_t* pixels) {
    const __m256i x = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pixels));
    const __m256i byteMask = _mm256_set1_epi32(0xff);
    const __m256 half = _mm256_set1_ps(0.5f);
    const __m256 scale = decodeScaleAvx2(_mm256_srli_epi32(x, 24));
    Decoded8 d;
    for (int c = 0; c < 3; ++c) {
        const __m256i m = _mm256_and_si256(_mm256_srli_epi32(x, 8 * c), byteMask);
        d.c[c] = _mm256_mul_ps(_mm256_add_ps(_mm256_cvtepi32_ps(m), half), scale);
    }
    return d;
}

__attribute__((target("avx2"))) void decodeAvx2(const uint8_t* chunk, float* planar) {
    for (uint32_t p = 0; p < kPixelsPerTile; p += 8) {
        const Decoded8 d = decode8Avx2(chunk + 4 * p);
        for (uint32_t c = 0; c < 3; ++c) _mm256_storeu_ps(planar + c * kPixelsPerTile + p, d.c[c]);
    }
}

// The combine kernel, arranged for the ports it runs on: bytes are moved into
// lanes by shuffles (port 5) rather than shifts and masks, m + 0.5 is formed
// exactly as float(0x4B000000 | m) − (2^23 − 0.5) instead of a conversion and
// an add, and the scale's bits are max(E − 1, 0) << 23 (kCombineScale). Per 8
// pixels that leaves 14 operations for the two FP ports instead of 22.
__attribute__((target("avx2"))) void accumulateAvx2(const uint8_t* chunk, const float w[3],
                                                    float* acc, const uint8_t* prefetch = nullptr) {
    const __m256 weight[3] = {_mm256_set1_ps(w[0] * kCombineWeightScale),
                              _mm256_set1_ps(w[1] * kCombineWeightScale),
                              _mm256_set1_ps(w[2] * kCombineWeightScale)};
    // Byte c of every 4-byte pixel into the low byte of its lane, zeros above
    // (0x80 makes vpshufb write zero).
    alignas(32) static const uint8_t kLaneBytes[4][32] = {
#define RELUME_LANE(b)                                                                             \
    {b, 0x80, 0x80, 0x80, b + 4, 0x80, 0x80, 0x80, b + 8, 0x80, 0x80, 0x80, b + 12, 0x80, 0x80, 0x80, \
     b, 0x80, 0x80, 0x80, b + 4, 0x80, 0x80, 0x80, b + 8, 0x80, 0x80, 0x80, b + 12, 0x80, 0x80, 0x80}
        RELUME_LANE(0), RELUME_LANE(1), RELUME_LANE(2), RELUME_LANE(3)
#undef RELUME_LANE
    };
    __m256i shuffle[4];
    for (int b = 0; b < 4; ++b) shuffle[b] = _mm256_load_si256(reinterpret_cast<const __m256i*>(kLaneBytes[b]));
    const __m256i magic = _mm256_set1_epi32(0x4B000000);     // 2^23 as float bits
    const __m256 magicMinusHalf = _mm256_set1_ps(8388607.5f);  // 2^23 − 0.5
    const __m256i one = _mm256_set1_epi32(1);
    const __m256i zero = _mm256_setzero_si256();
    for (uint32_t p = 0; p < kPixelsPerTile; p += 8) {
        // One cache line of a chunk further down the run every 16 pixels:
        // spread out, the prefetches never queue up behind each other.
        if (prefetch && (p & 15) == 0) _mm_prefetch(reinterpret_cast<const char*>(prefetch + 4 * p), _MM_HINT_T0);
        const __m256i x = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(chunk + 4 * p));
        const __m256i e = _mm256_shuffle_epi8(x, shuffle[3]);
        const __m256 scale = _mm256_castsi256_ps(
            _mm256_slli_epi32(_mm256_max_epi32(_mm256_sub_epi32(e, one), zero), 23));
        for (uint32_t c = 0; c < 3; ++c) {
            const __m256i m = _mm256_or_si256(_mm256_shuffle_epi8(x, shuffle[c]), magic);
            const __m256 half = _mm256_sub_ps(_mm256_castsi256_ps(m), magicMinusHalf);  // m + 0.5, exact
            const __m256 decoded = _mm256_mul_ps(half, scale);                            // exact
            float* a = acc + c * kPixelsPerTile + p;
            _mm256_storeu_ps(a, _mm256_add_ps(_mm256_loadu_ps(a), _mm256_mul_ps(decoded, weight[c])));
        }
    }
}

}  // namespace

Rgbe encodeRgbe(float r, float g, float b, RgbeEncodeCounts* counts) noexcept {
    r = sanitize(r, counts);
    g = sanitize(g, counts);
    b = sanitize(b, counts);
    float v = r > g ? r : g;
    v = v > b ? v : b;
    if (!(v >= kRgbeBlackThreshold)) return Rgbe{};
    // v is a normal float here; with biased exponent B, frexp's e is B − 126.
    const int biased = static_cast<int>((floatBits(v) >> 23) & 0xff);
    if (biased >= 254) {  // v ≥ 2^127 or +∞: e would exceed 127
        if (counts) {
            counts->overflow += (r >= 0x1p127f) + (g >= 0x1p127f) + (b >= 0x1p127f);
        }
        const float scale = 0x1p-119f;  // 256 / 2^127
        return Rgbe{mantissa(r, scale), mantissa(g, scale), mantissa(b, scale), 255};
    }
    const int e = biased - 126;
    const float scale = bitsFloat(static_cast<uint32_t>(8 - e + 127) << 23);  // 2^(8 − e)
    return Rgbe{mantissa(r, scale), mantissa(g, scale), mantissa(b, scale),
                static_cast<uint8_t>(e + 128)};
}

void decodeRgbe(Rgbe value, float rgb[3]) noexcept {
    const float scale = kDecodeScale.scale[value.e];
    rgb[0] = (static_cast<float>(value.r) + 0.5f) * scale;
    rgb[1] = (static_cast<float>(value.g) + 0.5f) * scale;
    rgb[2] = (static_cast<float>(value.b) + 0.5f) * scale;
}

void encodeRgbeChunk(const float* rgb, uint8_t* chunk, RgbeEncodeCounts* counts) noexcept {
    for (uint32_t p = 0; p < kPixelsPerTile; ++p) {
        const Rgbe v = encodeRgbe(rgb[3 * p], rgb[3 * p + 1], rgb[3 * p + 2], counts);
        chunk[4 * p] = v.r;
        chunk[4 * p + 1] = v.g;
        chunk[4 * p + 2] = v.b;
        chunk[4 * p + 3] = v.e;
    }
}

bool simdPathSupported(SimdPath path) noexcept {
    static const bool avx2 = cpuHasAvx2();
    return path == SimdPath::Scalar || avx2;
}

SimdPath bestSimdPath() noexcept {
    // RELUME_SIMD=scalar caps the choice (core/simd.h states the rule; this
    // library depends on nothing of ours, so it reads the variable itself).
    static const bool scalarForced = [] {
        const char* v = std::getenv("RELUME_SIMD");
        return v && std::strcmp(v, "scalar") == 0;
    }();
    return !scalarForced && simdPathSupported(SimdPath::Avx2) ? SimdPath::Avx2 : SimdPath::Scalar;
}

const char* simdPathName(SimdPath path) noexcept {
    return path == SimdPath::Avx2 ? "avx2" : "scalar";
}

void decodeRgbeChunk(const uint8_t* chunk, float* planar, SimdPath path) noexcept {
    if (path == SimdPath::Avx2 && simdPathSupported(path)) {
        decodeAvx2(chunk, planar);
    } else {
        decodeScalar(chunk, planar);
    }
}

void accumulateRgbeChunk(const uint8_t* chunk, const float weightRgb[3], float* accumulator,
                         SimdPath path) noexcept {
    if (path == SimdPath::Avx2 && simdPathSupported(path)) {
        accumulateAvx2(chunk, weightRgb, accumulator);
    } else {
        accumulateScalar(chunk, weightRgb, accumulator);
    }
}

uint32_t accumulateRgbeRun(const uint8_t* chunks, const uint32_t* treeIndices, uint32_t count,
                           const float* weightsRgb, float* accumulator, SimdPath path) noexcept {
    if (!(path == SimdPath::Avx2 && simdPathSupported(path))) path = SimdPath::Scalar;
    auto weightOf = [&](uint32_t i) { return weightsRgb + 3 * uint64_t{treeIndices[i]}; };
    auto nextWeighted = [&](uint32_t i) {  // the first chunk at or after i with a non-zero weight
        while (i < count) {
            const float* w = weightOf(i);
            if (w[0] != 0.0f || w[1] != 0.0f || w[2] != 0.0f) break;
            ++i;
        }
        return i;
    };
    // Chunks are separate pages, and hardware prefetchers stop at page
    // boundaries: the kernel prefetches the second weighted chunk ahead,
    // spread over its loop. Chunks of zero-weight trees are never touched,
    // not even by a prefetch.
    uint32_t accumulated = 0;
    uint32_t current = nextWeighted(0);
    uint32_t second = current < count ? nextWeighted(current + 1) : count;
    uint32_t third = second < count ? nextWeighted(second + 1) : count;
    while (current < count) {
        const uint8_t* chunk = chunks + uint64_t{current} * kChunkBytes;
        const uint8_t* ahead = third < count ? chunks + uint64_t{third} * kChunkBytes : nullptr;
        if (path == SimdPath::Avx2) {
            accumulateAvx2(chunk, weightOf(current), accumulator, ahead);
        } else {
            if (ahead)
                for (uint32_t line = 0; line < kChunkBytes; line += 64) __builtin_prefetch(ahead + line, 0, 3);
            accumulateScalar(chunk, weightOf(current), accumulator);
        }
        ++accumulated;
        current = second;
        second = third;
        third = third < count ? nextWeighted(third + 1) : count;
    }
    return accumulated;
}

}  // namespace relume::cache
