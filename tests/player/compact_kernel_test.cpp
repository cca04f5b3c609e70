// The compact combine's kernels (player/src/compact_kernel.h): each against a
// double-precision evaluation of the same binary16 factors, on random and on
// real-shaped factors, within compactKernelErrorBound; and the player's
// frames with each kernel forced, against each other and against double.
// Every case is deterministic (fixed seeds); the bounds are worst-case
// rounding bounds, not statistical.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "box_cache.h"
#include "compact_kernel.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/format.h"
#include "relume/cache_format/reader.h"
#include "relume/compact/compact.h"
#include "relume/player/player.h"
#include "relume/scene/light.h"
#include "test_support.h"

using namespace relume;

namespace {

constexpr uint32_t kRows = cache::kCompactRows;
constexpr uint32_t kPixels = cache::kPixelsPerTile;
constexpr CompactKernel kKernels[] = {CompactKernel::Scalar, CompactKernel::F16c,
                                      CompactKernel::Avx2, CompactKernel::Avx512};

// One tile's factors as stored (binary16 U and Vᵀ, float σ) and weights.
struct TileCase {
    uint32_t rank = 0, columns = 0;
    std::vector<float> sigma;
    std::vector<uint16_t> u, vt;
    std::vector<float> w;  // 3 planes of columns
};

// The value range of the factors: typical (|x| in [2^−4, 2)), tiny (binary16
// subnormals and the smallest normals) or huge (up to 65504, binary16's largest).
enum class Range { Typical, Tiny, Huge };

TileCase randomTile(uint32_t rank, uint32_t columns, Range range, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    auto factor = [&] {
        const float sign = unit(rng) < 0.5f ? -1.0f : 1.0f;
        float magnitude = 0;
        switch (range) {
            case Range::Typical:
                magnitude = std::ldexp(1.0f + unit(rng), -static_cast<int>(5 * unit(rng)));
                break;
            case Range::Tiny:
                magnitude = std::ldexp(1.0f + unit(rng), -24 + static_cast<int>(12 * unit(rng)));
                break;
            case Range::Huge:
                magnitude = 32768.0f + 32000.0f * unit(rng);
                break;
        }
        return cache::halfFromFloat(sign * magnitude);
    };
    TileCase t;
    t.rank = rank, t.columns = columns;
    for (uint32_t j = 0; j < rank; ++j)
        t.sigma.push_back(range == Range::Huge ? 1.0f + unit(rng) : 1000.0f * unit(rng) + 1e-3f);
    t.u.resize(size_t{kRows} * rank);
    t.vt.resize(size_t{rank} * columns);
    for (uint16_t& h : t.u) h = factor();
    for (uint16_t& h : t.vt) h = factor();
    t.w.resize(3 * size_t{columns});
    for (float& x : t.w)
        x = unit(rng) < 0.3f ? 0.0f : 1e-3f + 10.0f * unit(rng);  // some trees weigh nothing
    return t;
}

// Like relume-compact's factors: orthogonal-looking columns scaled to a
// largest value in [1, 2), σ falling geometrically, positive weights.
TileCase realShapedTile(uint32_t rank, uint32_t columns, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> normal(0.0f, 1.0f);
    TileCase t;
    t.rank = rank, t.columns = columns;
    auto fill = [&](uint16_t* v, size_t count) {
        std::vector<float> x(count);
        float largest = 0;
        for (float& e : x) e = normal(rng), largest = std::max(largest, std::abs(e));
        for (size_t i = 0; i < count; ++i) v[i] = cache::halfFromFloat(1.9f * x[i] / largest);
    };
    t.u.resize(size_t{kRows} * rank);
    t.vt.resize(size_t{rank} * columns);
    for (uint32_t j = 0; j < rank; ++j) {
        t.sigma.push_back(100.0f * std::pow(0.8f, static_cast<float>(j)));
        fill(t.u.data() + size_t{j} * kRows, kRows);
        fill(t.vt.data() + size_t{j} * columns, columns);
    }
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    t.w.resize(3 * size_t{columns});
    for (float& x : t.w) x = unit(rng) < 0.1f ? 0.0f : unit(rng);
    return t;
}

// acc in double, and the same sum of absolute values (the bound's scale).
void reference(const TileCase& t, std::vector<double>& acc, std::vector<double>& scale) {
    acc.assign(kRows, 0.0), scale.assign(kRows, 0.0);
    for (uint32_t j = 0; j < t.rank; ++j)
        for (uint32_t c = 0; c < 3; ++c) {
            double y = 0, ya = 0;
            for (uint32_t i = 0; i < t.columns; ++i) {
                const double v = cache::floatFromHalf(t.vt[size_t{j} * t.columns + i]);
                const double w = t.w[size_t{c} * t.columns + i];
                y += v * w, ya += std::abs(v) * std::abs(w);
            }
            y *= double{t.sigma[j]}, ya *= double{t.sigma[j]};
            for (uint32_t p = c * kPixels; p < (c + 1) * kPixels; ++p) {
                const double u = cache::floatFromHalf(t.u[size_t{j} * kRows + p]);
                acc[p] += u * y, scale[p] += std::abs(u) * ya;
            }
        }
}

void run(CompactKernel kernel, const TileCase& t, float* acc) {
    std::vector<float> y(3 * size_t{t.rank});
    const detail::CompactTileFactors16 f16{t.rank, t.columns, t.sigma.data(), t.u.data(),
                                           t.vt.data()};
    switch (kernel) {
        case CompactKernel::F16c:
            detail::compactTileF16c(f16, t.w.data(), y.data(), acc);
            return;
        case CompactKernel::Avx2:
            detail::compactTileAvx2(f16, t.w.data(), y.data(), acc);
            return;
        case CompactKernel::Avx512:
            detail::compactTileAvx512(f16, t.w.data(), y.data(), acc);
            return;
        default:
            break;
    }
    std::vector<float> u(t.u.size()), vt(t.vt.size());
    for (size_t i = 0; i < u.size(); ++i) u[i] = cache::floatFromHalf(t.u[i]);
    for (size_t i = 0; i < vt.size(); ++i) vt[i] = cache::floatFromHalf(t.vt[i]);
    const detail::CompactTileFactors32 f32{t.rank, t.columns, t.sigma.data(), u.data(), vt.data()};
    detail::compactTileScalar(f32, t.w.data(), y.data(), acc);
}

// The largest |got − exact| / (γ_k · scale) over the tile: ≤ 1 within the bound.
double worstBoundFraction(CompactKernel kernel, const TileCase& t) {
    std::vector<double> exact, scale;
    reference(t, exact, scale);
    alignas(64) float acc[kRows];
    run(kernel, t, acc);
    const double gamma = detail::compactKernelErrorBound(t.rank, t.columns);
    double worst = 0;
    for (uint32_t p = 0; p < kRows; ++p) {
        const double err = std::abs(double{acc[p]} - exact[p]);
        if (err > 0) worst = std::max(worst, err / (gamma * scale[p]));
    }
    return worst;
}

class CompactKernelTest : public ::testing::TestWithParam<CompactKernel> {
  protected:
    void SetUp() override {
        if (!detail::compactKernelSupported(GetParam()))
            GTEST_SKIP() << "this CPU does not run the " << detail::compactKernelName(GetParam())
                         << " kernel";
    }
};

TEST_P(CompactKernelTest, RandomFactorsWithinTheRoundingBoundOfDouble) {
    uint64_t seed = 1;
    for (Range range : {Range::Typical, Range::Tiny, Range::Huge})
        for (uint32_t rank : {1u, 2u, 3u, 4u, 5u, 7u, 8u, 9u, 12u, 17u, 31u, 64u})
            for (uint32_t columns : {1u, 3u, 7u, 8u, 9u, 15u, 16u, 17u, 33u, 127u, 513u}) {
                const TileCase t = randomTile(rank, columns, range, seed++);
                EXPECT_LE(worstBoundFraction(GetParam(), t), 1.0)
                    << "rank " << rank << ", " << columns << " columns, range "
                    << static_cast<int>(range);
            }
}

TEST_P(CompactKernelTest, RealShapedFactorsWithinTheRoundingBoundOfDouble) {
    uint64_t seed = 100;
    for (uint32_t rank : {1u, 6u, 16u, 40u, 64u})
        for (uint32_t columns : {8u, 127u, 512u, 1601u}) {
            const TileCase t = realShapedTile(rank, columns, seed++);
            EXPECT_LE(worstBoundFraction(GetParam(), t), 1.0)
                << "rank " << rank << ", " << columns << " columns";
        }
}

// All weights zero: every kernel gives exactly zero (no stale accumulator).
TEST_P(CompactKernelTest, ZeroWeightsGiveZero) {
    TileCase t = randomTile(9, 21, Range::Typical, 7);
    std::fill(t.w.begin(), t.w.end(), 0.0f);
    alignas(64) float acc[kRows];
    std::fill(std::begin(acc), std::end(acc), 1.0f);
    run(GetParam(), t, acc);
    EXPECT_EQ(*std::max_element(std::begin(acc), std::end(acc)), 0.0f);
    EXPECT_EQ(*std::min_element(std::begin(acc), std::end(acc)), 0.0f);
}

INSTANTIATE_TEST_SUITE_P(Kernels, CompactKernelTest, ::testing::ValuesIn(kKernels),
                         [](const ::testing::TestParamInfo<CompactKernel>& kernel) {
                             return std::string(detail::compactKernelName(kernel.param));
                         });

// A box cache of width × height with a compact part at 2 % tolerance.
std::string compactBoxCache(const test::TempDir& dir, int width, int height) {
    const std::string cacheDir = test::buildBoxCache(dir, width, height, 11);
    PlayerOptions po;
    po.useCompact = false;
    CachePlayer exact(cacheDir, po);
    CompactBuildOptions o;
    o.tolerance = 0.02;
    o.syncToDisk = false;
    buildCompact(exact, cacheDir, o);
    return cacheDir;
}

// The compact combine of the cache's own factors for `weights`, in double,
// per image pixel and channel (3 · (y · width + x) + c): the value and the
// kernels' bound on it, compactKernelErrorBound · Σ|U|σΣ|V||w|.
struct DoubleCombine {
    std::vector<double> value, bound;
};
DoubleCombine doubleCombine(const CachePlayer& player, const std::string& cacheDir,
                            const std::vector<float>& weights) {
    cache::CompactFile file(cacheDir, player.reader().manifest());
    const cache::CompactView& view = file.view();
    const int width = player.width(), height = player.height();
    DoubleCombine out;
    out.value.resize(3 * size_t(width) * size_t(height));
    out.bound.resize(out.value.size());
    for (uint32_t tile = 0; tile < view.tiles.size(); ++tile) {
        TileCase t;
        t.rank = view.tiles[tile].rank, t.columns = view.tiles[tile].columns;
        t.sigma.assign(view.sigma(tile), view.sigma(tile) + t.rank);
        t.u.assign(view.u(tile), view.u(tile) + size_t{kRows} * t.rank);
        t.vt.assign(view.vt(tile), view.vt(tile) + size_t{t.rank} * t.columns);
        t.w.resize(3 * size_t{t.columns});
        for (uint32_t i = 0; i < t.columns; ++i)
            for (uint32_t c = 0; c < 3; ++c)
                t.w[c * size_t{t.columns} + i] = weights[3 * size_t{view.trees(tile)[i]} + c];
        std::vector<double> acc, sc;
        reference(t, acc, sc);
        const cache::TileRect rect = player.reader().tileRect(tile);
        for (uint32_t yy = 0; yy < rect.height; ++yy)
            for (uint32_t x = 0; x < rect.width; ++x)
                for (uint32_t c = 0; c < 3; ++c) {
                    const size_t at =
                        3 * ((size_t{rect.y0} + yy) * size_t(width) + rect.x0 + x) + c;
                    const uint32_t p = c * kPixels + yy * cache::kTileSize + x;
                    out.value[at] = acc[p];
                    out.bound[at] = detail::compactKernelErrorBound(t.rank, t.columns) * sc[p];
                }
    }
    return out;
}

// f(kernel, player) for each kernel this CPU runs, with a player of the
// cache forced to it; returns how many ran.
template <class F>
int withEachKernel(const std::string& cacheDir, F&& f) {
    int played = 0;
    for (CompactKernel kernel : kKernels) {
        if (!detail::compactKernelSupported(kernel)) continue;
        PlayerOptions po;
        po.compactKernel = kernel;
        CachePlayer player(cacheDir, po);
        f(kernel, player);
        ++played;
    }
    return played;
}

// The player's compact frames with each kernel forced: each within the
// bound of a double evaluation of the cache's own factors (hence within
// twice the bound of each other). The box cache at 72×40 (edge tiles both
// ways) with a compact part at 2 % tolerance.
TEST(CompactKernelFrames, EachForcedKernelIsWithinTheBoundOfDouble) {
    test::TempDir dir;
    const std::string cacheDir = compactBoxCache(dir, 72, 40);
    CachePlayer best(cacheDir, PlayerOptions{});
    ASSERT_TRUE(best.playsCompact());
    EXPECT_NE(best.compactKernel(), CompactKernel::Best);
    const std::vector<float> weights =
        best.weights({parseLightSpec("pos=0.8,1.6,0.9 color=1,0.7,0.4 intensity=2")});
    const int width = best.width(), height = best.height();
    const DoubleCombine exact = doubleCombine(best, cacheDir, weights);
    const int played = withEachKernel(cacheDir, [&](CompactKernel kernel, CachePlayer& player) {
        EXPECT_EQ(player.compactKernel(), kernel);
        const ImageRGB image = player.combineCompact(weights);
        double worst = 0;
        for (int yy = 0; yy < height; ++yy)
            for (int x = 0; x < width; ++x)
                for (int c = 0; c < 3; ++c) {
                    const size_t at = 3 * (size_t(yy) * size_t(width) + size_t(x)) + size_t(c);
                    const double err = std::abs(double{image.at(x, yy)[c]} - exact.value[at]);
                    if (err > 0) worst = std::max(worst, err / exact.bound[at]);
                }
        EXPECT_LE(worst, 1.0) << detail::compactKernelName(kernel);
    });
    EXPECT_GE(played, 1);
}

// A reduced preview's indirect layer (renderPreview with a factor) against
// the block means, in double, of the double evaluation of the factors: with
// each kernel forced and factors 2, 4, 8 (U's block means) and 3 (blocks
// that straddle tiles: the whole combine, then its block means), within
// twice the block's mean of the kernel's bound (the block means of U are
// rounded once to float and their products over the rank add γ_r, below
// the kernel's γ_k). The 70×37 image cuts tiles and blocks at both edges.
TEST(CompactKernelFrames, AReducedPreviewIsTheBlockMeanOfTheCompactCombine) {
    test::TempDir dir;
    const std::string cacheDir = compactBoxCache(dir, 70, 37);
    const std::vector<PunctualLight> lights{
        parseLightSpec("pos=0.8,1.6,0.9 color=1,0.7,0.4 intensity=2")};
    CachePlayer best(cacheDir, PlayerOptions{});
    ASSERT_TRUE(best.playsCompact());
    const int width = best.width(), height = best.height();
    const DoubleCombine exact = doubleCombine(best, cacheDir, best.weights(lights));
    const int played = withEachKernel(cacheDir, [&](CompactKernel kernel, CachePlayer& player) {
        for (const int factor : {2, 3, 4, 8}) {
            SCOPED_TRACE(std::string(detail::compactKernelName(kernel)) + ", factor " +
                         std::to_string(factor));
            EXPECT_EQ(player.prepareReducedPreview(factor), 32 % factor == 0);
            const Frame f = player.renderPreview(lights, 7, factor);
            const int w = (width + factor - 1) / factor, h = (height + factor - 1) / factor;
            ASSERT_EQ(f.indirect.width, w);
            ASSERT_EQ(f.indirect.height, h);
            double worst = 0, largest = 0;
            for (int by = 0; by < h; ++by)
                for (int bx = 0; bx < w; ++bx)
                    for (int c = 0; c < 3; ++c) {
                        double mean = 0, meanBound = 0;
                        int n = 0;
                        for (int yy = factor * by; yy < std::min(height, factor * (by + 1)); ++yy)
                            for (int x = factor * bx; x < std::min(width, factor * (bx + 1));
                                 ++x, ++n) {
                                const size_t at =
                                    3 * (size_t(yy) * size_t(width) + size_t(x)) + size_t(c);
                                mean += exact.value[at], meanBound += exact.bound[at];
                            }
                        mean /= n, meanBound /= n;
                        largest = std::max(largest, std::abs(mean));
                        const double err = std::abs(double{f.indirect.at(bx, by)[c]} - mean);
                        if (err > 0) worst = std::max(worst, err / (2 * meanBound));
                    }
            EXPECT_LE(worst, 1.0);
            EXPECT_GT(largest, 0.0);  // the light reaches the image
        }
    });
    EXPECT_GE(played, 1);
}

// A kernel the CPU lacks is refused by name; one it has is taken.
TEST(CompactKernelFrames, AnUnsupportedForcedKernelIsRefused) {
    for (CompactKernel kernel : kKernels)
        if (!detail::compactKernelSupported(kernel)) {
            test::TempDir dir;
            const std::string cacheDir = test::buildBoxCache(dir, 40, 40, 3);
            PlayerOptions po;
            po.useCompact = false;
            CompactBuildOptions o;
            o.syncToDisk = false;
            {
                CachePlayer exact(cacheDir, po);
                buildCompact(exact, cacheDir, o);
            }
            PlayerOptions forced;
            forced.compactKernel = kernel;
            EXPECT_THROW({ CachePlayer player(cacheDir, forced); }, std::invalid_argument);
            return;
        }
    GTEST_SKIP() << "this CPU runs every compact kernel";
}

}  // namespace
