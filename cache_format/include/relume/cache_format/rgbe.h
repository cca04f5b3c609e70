// RGBE pixels (Greg Ward, "Real Pixels", Graphics Gems II): three 8-bit
// mantissas sharing one 8-bit exponent, 4 bytes per RGB value.
//
// Encoding follows Ward: v = max(r, g, b); v < 1e-32 is black (0,0,0,0);
// otherwise v = f·2^e with f in [0.5, 1) (frexp), mantissas ⌊c·256/2^e⌋ and
// exponent byte e + 128. Decoding: c = (m + 0.5)·2^(E − 136), E = 0 is black.
// The largest channel's relative error is at most 0.5/128 < 0.4%.
//
// Caller bugs (negative, NaN, infinite or ≥ 2^127 channels) never throw, since
// encoding runs in precompute's inner loop: they are clamped and counted in
// RgbeEncodeCounts, which the caller reports as a warning. Negative and NaN
// channels become 0; +∞ and values too large for the exponent byte saturate
// to the largest representable value (mantissa 255 at E = 255).
//
// Decoding is exact (every decoded value is a float without rounding), and the
// scalar and AVX2 paths perform the same IEEE operations in the same order, so
// they give bit-identical results. Both assume the default floating-point
// environment (no flush-to-zero: values with E < 10 decode to denormals).
// All functions are thread-safe (no shared state).
#pragma once

#include <cstdint>

#include "relume/cache_format/format.h"

namespace relume::cache {

struct Rgbe {
    uint8_t r = 0, g = 0, b = 0, e = 0;
};

// Smallest value that encodes as non-black (Ward's threshold).
inline constexpr float kRgbeBlackThreshold = 1e-32f;

// Counts of clamped caller bugs, per channel value.
struct RgbeEncodeCounts {
    uint64_t negative = 0;    // c < 0 (including −∞): encoded as 0
    uint64_t notANumber = 0;  // NaN: encoded as 0
    uint64_t overflow = 0;    // +∞ or max channel ≥ 2^127: saturated
    uint64_t total() const { return negative + notANumber + overflow; }
};

// Encodes one RGB value (linear radiance, any unit). `counts` may be null.
Rgbe encodeRgbe(float r, float g, float b, RgbeEncodeCounts* counts = nullptr) noexcept;

// Decodes one RGBE value into rgb[0..2].
void decodeRgbe(Rgbe value, float rgb[3]) noexcept;

// Encodes a tile: `rgb` is kPixelsPerTile interleaved RGB floats (row-major in
// the tile), `chunk` receives kChunkBytes bytes. `counts` may be null.
void encodeRgbeChunk(const float* rgb, uint8_t* chunk, RgbeEncodeCounts* counts) noexcept;

enum class SimdPath { Scalar, Avx2 };

// The fastest path this CPU supports (AVX2 when present), decided once;
// Scalar when RELUME_SIMD=scalar (core/simd.h: forcing the portable paths).
SimdPath bestSimdPath() noexcept;
// Whether this CPU can run `path` (RELUME_SIMD aside: tests compare paths).
bool simdPathSupported(SimdPath path) noexcept;
const char* simdPathName(SimdPath path) noexcept;

// Decodes one chunk (kChunkBytes) into three planes of kPixelsPerTile floats:
// planar[0..1023] red, [1024..2047] green, [2048..3071] blue. A path the CPU
// does not support falls back to Scalar.
void decodeRgbeChunk(const uint8_t* chunk, float* planar, SimdPath path = bestSimdPath()) noexcept;

// The player's combine kernel: accumulator (planar, as above) +=
// decode(chunk) × weightRgb, computed per channel as acc + (decoded × w), two
// roundings, no fused multiply-add, on every path (bit-identical between
// them). The product is formed as ((m + 0.5)·2^(E−128))·(w·2^−8), the same
// real number rounded once, except that E = 1 (never written: the encoder
// makes everything under 1e-32 black) counts as black, and weights under
// 2^−118 lose precision. See rgbe.cpp for why.
void accumulateRgbeChunk(const uint8_t* chunk, const float weightRgb[3], float* accumulator,
                         SimdPath path = bestSimdPath()) noexcept;

// The combine of one tile run (reader.h TileRun): for each chunk i,
// accumulator += decode(chunks + 4096 i) × weightsRgb[3 × treeIndices[i] ..],
// exactly as accumulateRgbeChunk, skipping chunks whose three weights are 0.
// It prefetches the next chunk while decoding one: chunks are separate pages
// of the page cache, and hardware prefetchers stop at page boundaries.
// Returns the number of chunks accumulated.
uint32_t accumulateRgbeRun(const uint8_t* chunks, const uint32_t* treeIndices, uint32_t count,
                           const float* weightsRgb, float* accumulator,
                           SimdPath path = bestSimdPath()) noexcept;

}  // namespace relume::cache
