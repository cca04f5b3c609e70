// The progressive combine (CachePlayer::renderProgressive): its last pass is
// the full combine, its first passes are unbiased, the weight fraction it
// reports is the one computed here from the weights, and it stops when told.
#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "box_cache.h"
#include "relume/cache_format/reader.h"
#include "relume/live/player_main.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;

namespace {

// 6 keys × 24 trees of the bundled box at 40×36: 144 trees, enough for the
// first pass (automatic: 3 trees, or the 12 asked for below) to be a sample.
class ProgressiveTest : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        dir_ = new test::TempDir();
        cacheDir_ = test::buildBoxCache(*dir_, 40, 36, 7);
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }
    // Off the keys, two lights of different colours: weights differ per channel.
    static std::vector<PunctualLight> lights() {
        return {parseLightSpec("pos=0.8,1.6,0.9 color=1,0.7,0.4 intensity=2"),
                parseLightSpec("pos=1.3,1.5,1.2 intensity=1 spot=0,-1,0,25,60")};
    }
    static test::TempDir* dir_;
    static std::string cacheDir_;
};
test::TempDir* ProgressiveTest::dir_ = nullptr;
std::string ProgressiveTest::cacheDir_;

std::vector<Frame> allPasses(CachePlayer& player, const std::vector<PunctualLight>& lights,
                             const ProgressiveOptions& o, std::vector<ProgressivePass>* passes) {
    std::vector<Frame> frames;
    player.renderProgressive(lights, o, [&](const Frame& f, const ProgressivePass& p) {
        frames.push_back(f);
        if (passes) passes->push_back(p);
        return true;
    });
    return frames;
}

double l1(const std::vector<float>& w, size_t s) {
    return std::abs(static_cast<double>(w[3 * s])) + std::abs(static_cast<double>(w[3 * s + 1])) +
           std::abs(static_cast<double>(w[3 * s + 2]));
}

}  // namespace

// The last pass equals render()'s frame. The products W(s)·I_s(x) are the
// same floats (one kernel); only the order of their float sum differs. For n
// non-negative terms each sum is within (n − 1)·2^−24 of the exact one
// (relative), so the two within 2n·2^−24 of each other (n = trees weighted).
TEST_F(ProgressiveTest, TheFinalPassEqualsTheFullCombine) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    const Frame full = player.render(lights());
    ProgressiveOptions o;
    o.firstPassTrees = 4;
    std::vector<ProgressivePass> passes;
    std::vector<Frame> frames = allPasses(player, lights(), o, &passes);
    ASSERT_GE(passes.size(), 3u);
    const Frame& last = frames.back();
    EXPECT_TRUE(last.progress.final);
    const double n = static_cast<double>(full.timing.treesWeighted);
    ASSERT_GT(n, 50);
    const double tolerance = 2.0 * n * 0x1p-24;
    double worst = 0;
    for (size_t i = 0; i < full.indirect.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            const double a = last.indirect.pixels[i][c], b = full.indirect.pixels[i][c];
            EXPECT_LE(std::abs(a - b), tolerance * std::abs(b) + 1e-37) << "pixel " << i;
            if (b > 0) worst = std::max(worst, std::abs(a - b) / b);
        }
    RecordProperty("worst_relative_difference", std::to_string(worst));
    EXPECT_EQ(last.direct.pixels, full.direct.pixels);
    EXPECT_EQ(last.coverage, full.coverage);
    // Every weighted tree read once, by one pass; only the last one is final.
    std::set<uint32_t> read;
    uint64_t cumulative = 0;
    for (size_t k = 0; k < passes.size(); ++k) {
        EXPECT_EQ(passes[k].index, k);
        EXPECT_EQ(passes[k].final, k + 1 == passes.size());
        for (uint32_t s : passes[k].trees) EXPECT_TRUE(read.insert(s).second) << "tree " << s;
        cumulative += passes[k].trees.size();
        EXPECT_EQ(passes[k].treesRead, cumulative);
        EXPECT_EQ(passes[k].treesWeighted, full.timing.treesWeighted);
    }
    EXPECT_EQ(read.size(), full.timing.treesWeighted);
    // Pass sizes: 4, 8, 16, ... (growth 2), the last one the rest.
    EXPECT_EQ(passes[0].trees.size(), 4u);
    EXPECT_EQ(passes[1].trees.size(), 8u);
    EXPECT_EQ(last.timing.treesWeighted, full.timing.treesWeighted);
    EXPECT_EQ(last.timing.chunksRead, full.timing.chunksRead);  // every page read once
}

// Where the summation order is kept, bit for bit: a first pass that reads every
// tree sums them in render()'s order.
TEST_F(ProgressiveTest, ASinglePassIsBitIdenticalToTheFullCombine) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    const Frame full = player.render(lights());
    ProgressiveOptions o;
    o.firstPassTrees = 1u << 20;
    int calls = 0;
    Frame f = player.renderProgressive(lights(), o, [&](const Frame&, const ProgressivePass& p) {
        ++calls;
        EXPECT_TRUE(p.final);
        return true;
    });
    EXPECT_EQ(calls, 1);
    EXPECT_EQ(f.indirect.pixels, full.indirect.pixels);
    EXPECT_EQ(f.progress.weightFraction, 1.0);
    EXPECT_EQ(f.progress.treesSampled, 0u);
}

// Unbiasedness of the first two passes. For 64 seeds (1..64, fixed), pass 0
// (12 of ~140 trees) and pass 1 (24 more) are compared with the exact frame:
// the indirect energy of each of 16 blocks (10×9 pixels) and of the whole
// image. Each mean must lie within 4 standard errors (seed-to-seed spread /
// √64) of the exact value, plus float rounding (1e-5 of it): a false alarm
// probability of ~6e-5 per comparison for a normal mean, ~70 comparisons in
// all, deterministic since the seeds are fixed. Both importance sources: the
// default ρ1 estimate and measured tree energies. The test's power (recorded
// as properties): one seed's whole-image spread is ~6 % for pass 0 with ρ1,
// so a bias above ~4 × 6 % / √64 ≈ 3 % of the image's energy would fail it
// (forgetting 1/π, for instance, is a bias of ~80 %).
TEST_F(ProgressiveTest, TheFirstPassesAreUnbiased) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    const int blocks = 16, seeds = 64;
    auto energy = [&](const ImageRGB& img) {
        std::vector<double> e(blocks + 1, 0.0);  // the blocks, then the whole image
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x) {
                const glm::vec3& v = img.at(x, y);
                const double sum =
                    static_cast<double>(v.x) + static_cast<double>(v.y) + static_cast<double>(v.z);
                e[static_cast<size_t>((y * 4 / img.height) * 4 + x * 4 / img.width)] += sum;
                e[blocks] += sum;
            }
        return e;
    };
    const std::vector<double> exact = energy(player.render(lights()).indirect);
    for (bool measured : {false, true}) {
        if (measured) player.setTreeEnergies(player.measureTreeEnergies());
        for (uint32_t pass : {0u, 1u}) {
            std::vector<double> sum(blocks + 1, 0.0), sum2(blocks + 1, 0.0);
            double fraction = 0;
            for (int s = 1; s <= seeds; ++s) {
                ProgressiveOptions o;
                o.seed = static_cast<uint64_t>(s);
                o.firstPassTrees = 12;
                Frame f = player.renderProgressive(
                    lights(), o,
                    [&](const Frame&, const ProgressivePass& p) { return p.index < pass; });
                ASSERT_EQ(f.progress.index, pass);
                ASSERT_FALSE(f.progress.final);
                fraction += f.progress.weightFraction;
                std::vector<double> e = energy(f.indirect);
                for (int k = 0; k <= blocks; ++k) sum[k] += e[k], sum2[k] += e[k] * e[k];
            }
            double worstSigmas = 0, relativeSigma = 0, blockSigma = 0;
            for (int k = 0; k <= blocks; ++k) {
                const double m = sum[k] / seeds;
                const double sigma =
                    std::sqrt(std::max(0.0, sum2[k] / seeds - m * m) / (seeds - 1));
                EXPECT_LE(std::abs(m - exact[k]), 4.0 * sigma + 1e-5 * exact[k])
                    << (measured ? "measured" : "rho1") << " energies, pass " << pass << ", "
                    << (k == blocks ? std::string("whole image") : "block " + std::to_string(k))
                    << ": mean " << m << ", exact " << exact[k] << ", sigma " << sigma;
                if (sigma > 0) worstSigmas = std::max(worstSigmas, std::abs(m - exact[k]) / sigma);
                const double spread = sigma * std::sqrt(seeds) / exact[k];  // one seed's
                if (k == blocks)
                    relativeSigma = spread;
                else
                    blockSigma = std::max(blockSigma, spread);
            }
            // Not vacuous: the pass is a sample (its blocks spread) of part of the mass.
            EXPECT_GT(blockSigma, 1e-2);
            EXPECT_LT(fraction / seeds, 0.9);
            // With measured energies, q(s) = Σ_c W_c e_c is each tree's share of the
            // whole image's energy: every sampled tree adds q/π = Σ_U q / m to it, so
            // the whole image's energy is exact but for the floor and rounding.
            if (measured) {
                EXPECT_LT(relativeSigma, 1e-3);
            }
            const std::string tag =
                std::string(measured ? "measured" : "rho1") + "_pass" + std::to_string(pass);
            RecordProperty(tag + "_worst_sigmas", std::to_string(worstSigmas));
            RecordProperty(tag + "_image_relative_sigma_one_seed", std::to_string(relativeSigma));
            RecordProperty(tag + "_worst_block_relative_sigma_one_seed",
                           std::to_string(blockSigma));
            RecordProperty(tag + "_mean_weight_fraction", std::to_string(fraction / seeds));
        }
    }
}

// The weight fraction of each pass is Σ ‖W‖₁ over the trees read so far over
// Σ ‖W‖₁ of all, computed here from the player's own weights (and the same for
// the importance).
TEST_F(ProgressiveTest, TheReportedWeightFractionIsRight) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    const std::vector<float> w = player.weights(lights());
    const std::vector<double> q = player.importance(w);
    double total = 0, totalQ = 0;
    uint64_t weighted = 0;
    for (size_t s = 0; s < q.size(); ++s) {
        total += l1(w, s), totalQ += q[s];
        weighted += l1(w, s) > 0;
        EXPECT_EQ(q[s] > 0, l1(w, s) > 0) << "tree " << s;
    }
    ProgressiveOptions o;
    o.seed = 5;
    o.firstPassTrees = 6;
    o.growth = 1.5;
    std::vector<ProgressivePass> passes;
    allPasses(player, lights(), o, &passes);
    double read = 0, readQ = 0;
    for (const ProgressivePass& p : passes) {
        for (uint32_t s : p.trees) read += l1(w, s), readQ += q[s];
        EXPECT_NEAR(p.weightFraction, read / total, 1e-12) << "pass " << p.index;
        EXPECT_NEAR(p.importanceFraction, readQ / totalQ, 1e-12) << "pass " << p.index;
        EXPECT_EQ(p.treesWeighted, weighted);
    }
    EXPECT_EQ(passes.back().weightFraction, 1.0);
    // Pass sizes 6, 9, 14, 21, ...: ceil(1.5 × the one before).
    EXPECT_EQ(passes[1].trees.size(), 9u);
    EXPECT_EQ(passes[2].trees.size(), 14u);
}

TEST_F(ProgressiveTest, TheCallbackCancelsAndEqualSeedsGiveEqualPasses) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    ProgressiveOptions o;
    o.seed = 3;
    int calls = 0;
    Frame a = player.renderProgressive(lights(), o, [&](const Frame&, const ProgressivePass&) {
        ++calls;
        return false;
    });
    EXPECT_EQ(calls, 1);
    EXPECT_EQ(a.progress.index, 0u);
    EXPECT_FALSE(a.progress.final);
    EXPECT_LT(a.progress.weightFraction, 1.0);
    EXPECT_GT(a.progress.weightFraction, 0.0);
    // Automatic first pass: ceil(weighted / 64) trees.
    EXPECT_EQ(a.progress.trees.size(), (a.progress.treesWeighted + 63) / 64);
    Frame b = player.renderProgressive(lights(), o,
                                       [](const Frame&, const ProgressivePass&) { return false; });
    EXPECT_EQ(a.indirect.pixels, b.indirect.pixels);
    EXPECT_EQ(a.progress.trees, b.progress.trees);
    o.seed = 4;
    Frame c = player.renderProgressive(lights(), o,
                                       [](const Frame&, const ProgressivePass&) { return false; });
    EXPECT_NE(a.indirect.pixels, c.indirect.pixels);
    // No callback: every pass, the last one final.
    Frame d = player.renderProgressive(lights(), o);
    EXPECT_TRUE(d.progress.final);
}

// A budget spent before the first pass ends still gives that pass, and only it.
TEST_F(ProgressiveTest, AZeroBudgetStillYieldsTheFirstPass) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    ProgressiveOptions o;
    o.seed = 9;
    o.budgetSeconds = 1e-12;
    int calls = 0;
    Frame f = player.renderProgressive(lights(), o, [&](const Frame&, const ProgressivePass&) {
        ++calls;
        return true;
    });
    EXPECT_EQ(calls, 1);
    EXPECT_EQ(f.progress.index, 0u);
    EXPECT_FALSE(f.progress.final);
    o.budgetSeconds = 0;  // none: the same first pass, then more
    Frame first = player.renderProgressive(
        lights(), o, [](const Frame&, const ProgressivePass&) { return false; });
    EXPECT_EQ(first.indirect.pixels, f.indirect.pixels);
    EXPECT_THROW(player.renderProgressive(lights(), ProgressiveOptions{1, 0, 0.5, 0}),
                 std::invalid_argument);
    EXPECT_THROW(player.renderProgressive(lights(), ProgressiveOptions{1, 0, 2, std::nan("")}),
                 std::invalid_argument);
}

// measureTreeEnergies against a sum in double of the decoded chunks.
TEST_F(ProgressiveTest, MeasuredTreeEnergiesAreTheImagesSums) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    const std::vector<float> got = player.measureTreeEnergies();
    const cache::CacheReader& reader = player.reader();
    std::vector<double> expected(got.size(), 0.0);
    for (uint32_t t = 0; t < reader.tileCount(); ++t)
        for (const cache::TileRun& run : reader.tile(t))
            for (uint32_t c = 0; c < run.chunkCount; ++c)
                for (uint32_t p = 0; p < cache::kPixelsPerTile; ++p) {
                    const uint8_t* px = run.chunk(c) + 4 * p;
                    const double scale = px[3] ? std::ldexp(1.0, px[3] - 136) : 0.0;
                    for (int ch = 0; ch < 3; ++ch)
                        expected[3 * run.treeIndices[c] + static_cast<size_t>(ch)] +=
                            (px[ch] + 0.5) * scale;
                }
    int lit = 0;
    for (size_t i = 0; i < got.size(); ++i) {
        EXPECT_NEAR(got[i], expected[i], 1e-6 * expected[i] + 1e-30) << "value " << i;
        lit += expected[i] > 0;
    }
    EXPECT_GT(lit, 100);
    EXPECT_THROW(player.setTreeEnergies({1.0f}), std::invalid_argument);
    std::vector<float> bad(got.size(), 1.0f);
    bad[5] = -1.0f;
    EXPECT_THROW(player.setTreeEnergies(bad), std::invalid_argument);
}

// relume-player --budget-ms end to end: the frame and its weight fraction in
// the EXR header.
TEST_F(ProgressiveTest, CommandLineBudgetWritesTheWeightFraction) {
    std::string out = dir_->file("cli/budget.exr");
    const char* argv[] = {"relume-player", cacheDir_.c_str(), "-o",          out.c_str(), "--light",
                          "pos=0.8,1.5,1", "--quiet",         "--budget-ms", "0.001"};
    ASSERT_EQ(playerMain(9, argv), 0);
    std::map<std::string, std::string> attributes;
    auto layers = readExr(out, &attributes);
    EXPECT_EQ(layers.count(""), 1u);
    ASSERT_EQ(attributes.count("relume:weight-fraction"), 1u);
    const double fraction = std::stod(attributes["relume:weight-fraction"]);
    EXPECT_GT(fraction, 0.0);
    EXPECT_LT(fraction, 1.0);
}
