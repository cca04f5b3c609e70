// accumulateRgbeRun never reads the chunks of zero-weight trees: their pages
// are made inaccessible (PROT_NONE), so any load from them would fault.
#include <sys/mman.h>
#include <unistd.h>

#include <cstring>

#include <gtest/gtest.h>

#include "relume/cache_format/rgbe.h"

using namespace relume::cache;

TEST(RunKernel, ZeroWeightChunksAreNeverRead) {
    const uint32_t count = 9;
    auto* chunks = static_cast<uint8_t*>(
        mmap(nullptr, count * kChunkBytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0));
    ASSERT_NE(chunks, MAP_FAILED);
    ASSERT_EQ(static_cast<long>(kChunkBytes) % sysconf(_SC_PAGESIZE), 0);
    for (uint32_t i = 0; i < count; ++i)
        for (uint32_t p = 0; p < kPixelsPerTile; ++p) {
            uint8_t* px = chunks + i * kChunkBytes + 4 * p;
            px[0] = 128, px[1] = 64, px[2] = 32, px[3] = 129;  // (m + 0.5) · 2^−7
        }
    std::vector<uint32_t> trees(count);
    std::vector<float> weights(3 * count, 0.0f);
    for (uint32_t i = 0; i < count; ++i) trees[i] = i;
    // Trees 0, 3, 4 and 8 weigh something; the others' pages are locked away.
    for (uint32_t i : {0u, 3u, 4u, 8u}) weights[3 * i] = weights[3 * i + 1] = weights[3 * i + 2] = 1.0f;
    for (uint32_t i = 0; i < count; ++i) {
        if (weights[3 * i] == 0.0f) {
            ASSERT_EQ(mprotect(chunks + i * kChunkBytes, kChunkBytes, PROT_NONE), 0);
        }
    }
    for (SimdPath path : {SimdPath::Scalar, SimdPath::Avx2}) {
        if (!simdPathSupported(path)) continue;
        std::vector<float> acc(3 * kPixelsPerTile, 0.0f);
        EXPECT_EQ(accumulateRgbeRun(chunks, trees.data(), count, weights.data(), acc.data(), path), 4u);
        EXPECT_FLOAT_EQ(acc[0], 4.0f * 128.5f / 128.0f) << simdPathName(path);
        EXPECT_FLOAT_EQ(acc[2 * kPixelsPerTile], 4.0f * 32.5f / 128.0f) << simdPathName(path);
    }
    munmap(chunks, count * kChunkBytes);
}
