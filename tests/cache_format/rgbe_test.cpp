#include "relume/cache_format/rgbe.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace relume::cache {
namespace {

float maxOf(const float c[3]) {
    return std::max(c[0], std::max(c[1], c[2]));
}

uint32_t bitsOf(float f) {
    uint32_t b;
    std::memcpy(&b, &f, 4);
    return b;
}

TEST(Rgbe, ZeroAndTinyValuesAreBlack) {
    for (float v : {0.0f, 1e-33f, 9.99e-33f, std::numeric_limits<float>::denorm_min()}) {
        const Rgbe e = encodeRgbe(v, v, v);
        EXPECT_EQ(e.r | e.g | e.b | e.e, 0) << v;
    }
    float rgb[3] = {1, 1, 1};
    decodeRgbe(Rgbe{}, rgb);
    EXPECT_EQ(rgb[0], 0.0f);
    EXPECT_EQ(rgb[1], 0.0f);
    EXPECT_EQ(rgb[2], 0.0f);
    EXPECT_NE(encodeRgbe(kRgbeBlackThreshold, 0, 0).e, 0);
}

TEST(Rgbe, PowersOfTwoEncodeAsWardDoes) {
    // 2^k = 0.5 · 2^(k+1): mantissa 128, exponent byte k + 1 + 128; it decodes
    // to 128.5/128 · 2^k, the bound's worst case (0.39%).
    for (int k = -106; k <= 126; ++k) {
        const float v = std::ldexp(1.0f, k);
        const Rgbe e = encodeRgbe(v, v / 2, 0.0f);
        EXPECT_EQ(e.r, 128) << k;
        EXPECT_EQ(e.g, 64) << k;
        EXPECT_EQ(e.b, 0) << k;
        EXPECT_EQ(e.e, k + 129) << k;
        float rgb[3];
        decodeRgbe(e, rgb);
        EXPECT_EQ(rgb[0], v * (128.5f / 128.0f)) << k;
        EXPECT_LE(std::fabs(rgb[0] - v) / v, 0.004f);
    }
}

TEST(Rgbe, LargestChannelRelativeErrorWithinBound) {
    std::mt19937 rng(1234);
    std::uniform_real_distribution<double> log10v(-30.0, 30.0);
    std::uniform_real_distribution<float> ratio(0.0f, 1.0f);
    double worst = 0.0;
    for (int i = 0; i < 200000; ++i) {
        const float v = static_cast<float>(std::pow(10.0, log10v(rng)));
        const double vd = static_cast<double>(v);
        float in[3] = {v * ratio(rng), v * ratio(rng), v * ratio(rng)};
        in[i % 3] = v;
        float out[3];
        decodeRgbe(encodeRgbe(in[0], in[1], in[2]), out);
        const double error = std::fabs(static_cast<double>(maxOf(out)) - vd) / vd;
        worst = std::max(worst, error);
        ASSERT_LE(error, 0.004) << "v = " << v;
        // Smaller channels: absolute error below one mantissa step of the largest.
        for (int c = 0; c < 3; ++c) {
            ASSERT_LE(std::fabs(static_cast<double>(out[c]) - static_cast<double>(in[c])),
                      vd / 128.0)
                << c;
        }
    }
    EXPECT_GT(worst, 0.003);  // the bound is tight: we did sample near it
}

TEST(Rgbe, EveryEncodableValueRoundTripsExactly) {
    // The encoder's outputs: black, or a largest mantissa M in 128..255 whose
    // decoded value is at least the black threshold. Each must re-encode to
    // itself. Exhaustive over (E, M, other mantissa), the largest channel in
    // each position.
    uint64_t checked = 0;
    for (int e = 1; e < 256; ++e) {
        for (int m = 128; m < 256; ++m) {
            for (int o = 0; o <= m; ++o) {
                const uint8_t M = static_cast<uint8_t>(m), O = static_cast<uint8_t>(o),
                              E = static_cast<uint8_t>(e);
                for (const Rgbe code : {Rgbe{M, O, 0, E}, Rgbe{O, M, O, E}, Rgbe{0, O, M, E}}) {
                    float rgb[3];
                    decodeRgbe(code, rgb);
                    if (maxOf(rgb) < kRgbeBlackThreshold) continue;
                    const Rgbe again = encodeRgbe(rgb[0], rgb[1], rgb[2]);
                    ++checked;
                    if (again.r != code.r || again.g != code.g || again.b != code.b ||
                        again.e != code.e) {
                        FAIL() << "code " << int(code.r) << "," << int(code.g) << "," << int(code.b)
                               << "," << int(code.e) << " re-encodes as " << int(again.r) << ","
                               << int(again.g) << "," << int(again.b) << "," << int(again.e);
                    }
                }
            }
        }
    }
    EXPECT_GT(checked, 17000000u);
}

TEST(Rgbe, DecodingIsExactIncludingDenormals) {
    for (int e = 1; e < 256; ++e) {
        for (int m : {0, 1, 127, 128, 255}) {
            float rgb[3];
            decodeRgbe(Rgbe{static_cast<uint8_t>(m), 0, 0, static_cast<uint8_t>(e)}, rgb);
            const double expected = (m + 0.5) * std::ldexp(1.0, e - 136);
            EXPECT_EQ(static_cast<double>(rgb[0]), expected) << e << " " << m;
        }
    }
}

TEST(Rgbe, CallerBugsAreClampedAndCounted) {
    RgbeEncodeCounts counts;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float inf = std::numeric_limits<float>::infinity();

    Rgbe e = encodeRgbe(-1.0f, 0.5f, nan, &counts);
    EXPECT_EQ(counts.negative, 1u);
    EXPECT_EQ(counts.notANumber, 1u);
    float rgb[3];
    decodeRgbe(e, rgb);
    EXPECT_LT(rgb[0], 0.5f / 128);  // clamped to 0: decodes to half a step
    EXPECT_NEAR(rgb[1], 0.5f, 0.002f);

    e = encodeRgbe(-inf, -inf, -inf, &counts);
    EXPECT_EQ(e.e, 0);
    EXPECT_EQ(counts.negative, 4u);

    e = encodeRgbe(inf, 1.0f, 0.0f, &counts);
    EXPECT_EQ(counts.overflow, 1u);
    EXPECT_EQ(e.r, 255);
    EXPECT_EQ(e.e, 255);
    EXPECT_EQ(e.g, 0);  // 1.0 is far below one step at this exponent

    e = encodeRgbe(std::numeric_limits<float>::max(), 0.0f, 0.0f, &counts);
    EXPECT_EQ(counts.overflow, 2u);
    EXPECT_EQ(e.r, 255);
    EXPECT_EQ(e.e, 255);
    EXPECT_EQ(counts.total(), 7u);

    // Just below 2^127 is still a regular encoding with E = 255.
    const float big = std::nextafter(0x1p127f, 0.0f);
    e = encodeRgbe(big, 0, 0, &counts);
    EXPECT_EQ(e.e, 255);
    EXPECT_EQ(e.r, 255);
    EXPECT_EQ(counts.total(), 7u);

    // Without a counter: the same clamping, no crash.
    e = encodeRgbe(nan, -2.0f, inf);
    EXPECT_EQ(e.e, 255);
}

std::vector<uint8_t> randomChunk(std::mt19937& rng) {
    std::vector<uint8_t> chunk(kChunkBytes);
    for (auto& b : chunk) b = static_cast<uint8_t>(rng());
    return chunk;
}

TEST(Rgbe, ChunkEncodeDecodeMatchesPixelCodec) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> value(0.0f, 100.0f);
    std::vector<float> rgb(3 * kPixelsPerTile);
    for (auto& v : rgb) v = value(rng);
    std::vector<uint8_t> chunk(kChunkBytes);
    encodeRgbeChunk(rgb.data(), chunk.data(), nullptr);
    std::vector<float> planar(3 * kPixelsPerTile);
    decodeRgbeChunk(chunk.data(), planar.data(), SimdPath::Scalar);
    for (uint32_t p = 0; p < kPixelsPerTile; ++p) {
        float expected[3];
        decodeRgbe(Rgbe{chunk[4 * p], chunk[4 * p + 1], chunk[4 * p + 2], chunk[4 * p + 3]},
                   expected);
        for (uint32_t c = 0; c < 3; ++c) {
            ASSERT_EQ(bitsOf(planar[c * kPixelsPerTile + p]), bitsOf(expected[c]));
        }
    }
}

TEST(Rgbe, ScalarAndAvx2DecodeIdentically) {
    if (!simdPathSupported(SimdPath::Avx2)) GTEST_SKIP() << "no AVX2 on this CPU";
    std::mt19937 rng(99);
    std::vector<float> a(3 * kPixelsPerTile), b(3 * kPixelsPerTile);
    for (int trial = 0; trial < 200; ++trial) {
        auto chunk = randomChunk(rng);  // every exponent byte, including 0 and < 10
        if (trial == 0) {
            for (uint32_t p = 0; p < kPixelsPerTile; ++p)
                chunk[4 * p + 3] = static_cast<uint8_t>(p);
        }
        decodeRgbeChunk(chunk.data(), a.data(), SimdPath::Scalar);
        decodeRgbeChunk(chunk.data(), b.data(), SimdPath::Avx2);
        for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(bitsOf(a[i]), bitsOf(b[i])) << i;
    }
}

TEST(Rgbe, ScalarAndAvx2AccumulateIdentically) {
    if (!simdPathSupported(SimdPath::Avx2)) GTEST_SKIP() << "no AVX2 on this CPU";
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> weight(0.0f, 3.0f);
    std::vector<float> a(3 * kPixelsPerTile, 0.0f), b(3 * kPixelsPerTile, 0.0f);
    for (int trial = 0; trial < 100; ++trial) {
        const auto chunk = randomChunk(rng);
        const float w[3] = {weight(rng), weight(rng), weight(rng)};
        accumulateRgbeChunk(chunk.data(), w, a.data(), SimdPath::Scalar);
        accumulateRgbeChunk(chunk.data(), w, b.data(), SimdPath::Avx2);
    }
    for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(bitsOf(a[i]), bitsOf(b[i])) << i;
}

TEST(Rgbe, RunKernelEqualsChunkByChunkAndSkipsZeroWeights) {
    std::mt19937 rng(11);
    const uint32_t count = 9;
    std::vector<uint8_t> chunks;
    for (uint32_t i = 0; i < count; ++i) {
        const auto c = randomChunk(rng);
        chunks.insert(chunks.end(), c.begin(), c.end());
    }
    const uint32_t trees[count] = {0, 2, 3, 5, 8, 9, 10, 12, 13};
    std::vector<float> weights(3 * 14);
    for (size_t i = 0; i < weights.size(); ++i) weights[i] = static_cast<float>(i % 5) * 0.25f;
    weights[3 * 5] = weights[3 * 5 + 1] = weights[3 * 5 + 2] = 0.0f;  // tree 5 has no weight
    for (SimdPath path : {SimdPath::Scalar, SimdPath::Avx2}) {
        if (!simdPathSupported(path)) continue;
        std::vector<float> expected(3 * kPixelsPerTile, 1.0f), run(expected);
        for (uint32_t i = 0; i < count; ++i) {
            if (trees[i] == 5) continue;
            accumulateRgbeChunk(chunks.data() + i * kChunkBytes, &weights[3 * trees[i]],
                                expected.data(), path);
        }
        EXPECT_EQ(accumulateRgbeRun(chunks.data(), trees, count, weights.data(), run.data(), path),
                  count - 1);
        for (size_t i = 0; i < run.size(); ++i) ASSERT_EQ(bitsOf(run[i]), bitsOf(expected[i]));
    }
}

}  // namespace
}  // namespace relume::cache
