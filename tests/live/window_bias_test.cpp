// The sliding window stays unbiased: at a light position that is no key, the
// window's balance-heuristic estimate (keys near the light, none at it) has
// the expectation of the no-reuse estimate of keys at the light itself.
//
// Both are sums of independent replicas: 16 windows of 4 keys × 8 trees on
// small circles around the light (each replica its own keys, so its own
// random streams), and 16 keys × 32 trees at the light, each played alone
// (no reuse: W = I / (n pl)). The statistic is the indirect layer's total
// over the image; with the replicas' sample variances,
//   z = (mean_window − mean_noReuse) / sqrt(s²_window/16 + s²_noReuse/16),
// and the test asks |z| < 4: a two-sided level of 6e-5 for a normal z (the
// replicas are sums of 32 independent trees; their totals are close to
// normal). The seeds are fixed (the cache's seed 5 and the keys' global
// indices), so the outcome is the same on every run. The same statistic for
// a window whose D is halved (an estimator biased by ×2) must exceed the
// bound: the test can fail.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "box_cache.h"
#include "relume/estimator/estimator.h"
#include "relume/live/live_engine.h"
#include "relume/player/player.h"
#include "test_support.h"

namespace relume {
namespace {

constexpr int kReplicas = 16;

double indirectTotal(const Frame& f) {
    double total = 0.0;
    for (const glm::vec3& p : f.indirect.pixels)
        total += static_cast<double>(p.x) + static_cast<double>(p.y) + static_cast<double>(p.z);
    return total;
}

struct Sample {
    double mean = 0, variance = 0;  // of one replica
};

Sample sampleOf(const std::vector<double>& v) {
    Sample s;
    for (double x : v) s.mean += x;
    s.mean /= static_cast<double>(v.size());
    for (double x : v) s.variance += (x - s.mean) * (x - s.mean);
    s.variance /= static_cast<double>(v.size() - 1);
    return s;
}

double zScore(const Sample& a, const Sample& b) {
    return (a.mean - b.mean) / std::sqrt(a.variance / kReplicas + b.variance / kReplicas);
}

TEST(WindowBias, AWindowAwayFromTheLightHasTheNoReuseExpectation) {
    test::TempDir dir;
    const std::string cacheDir = test::buildBoxCache(dir, 24, 20, 5);
    CachePlayer player(cacheDir, PlayerOptions{});
    LiveOptions options;
    options.threads = 2;
    options.writeBehind = false;  // memory only: nothing here is for the cache
    LiveEngine engine(player, cacheDir, options);

    PunctualLight light;
    light.positionWorld = player.keyLights()[0].positionWorld + glm::vec3(0.15f, -0.25f, 0.1f);
    std::vector<double> noReuse, window, biased;
    for (int r = 0; r < kReplicas; ++r) {
        PunctualLight key;
        key.positionWorld = light.positionWorld;
        const uint32_t k = engine.addKey(key, 32);
        noReuse.push_back(indirectTotal(engine.renderWindow({light}, {k})));
    }
    for (int r = 0; r < kReplicas; ++r) {
        std::vector<uint32_t> keys;
        for (int j = 0; j < 4; ++j) {
            // On a circle of radius 0.08 about the light, turned per replica.
            const float a = 6.2831853f * (static_cast<float>(j) / 4.0f +
                                          static_cast<float>(r) / (4.0f * kReplicas));
            PunctualLight key;
            key.positionWorld =
                light.positionWorld + 0.08f * glm::vec3(std::cos(a), 0.0f, std::sin(a));
            keys.push_back(engine.addKey(key, 8));
        }
        window.push_back(indirectTotal(engine.renderWindow({light}, keys)));
        // The same trees with D halved: every weight doubled.
        std::vector<uint32_t> trees;
        std::vector<double> halved;
        const std::vector<Key>& all = player.keys();
        std::vector<Key> windowKeys;
        for (uint32_t k : keys) windowKeys.push_back(all[k]);
        for (uint32_t t = 0; t < player.treeCount(); ++t) {
            const TreeFirstHit& tree = player.trees()[t];
            if (std::find(keys.begin(), keys.end(), tree.key) == keys.end()) continue;
            std::vector<double> terms;
            estimator::visibleKeyTerms(tree, windowKeys, player.tracer(), terms);
            double d = 0.0;
            for (double x : terms) d += x;
            trees.push_back(t);
            halved.push_back(0.5 * d);
        }
        biased.push_back(indirectTotal(player.renderSubset({light}, trees, halved)));
    }
    const Sample reference = sampleOf(noReuse), live = sampleOf(window), wrong = sampleOf(biased);
    ASSERT_GT(reference.mean, 0.0);
    const double z = zScore(live, reference);
    std::printf("window %.6g (s %.3g), no reuse %.6g (s %.3g): z = %.2f; D halved: z = %.2f\n",
                live.mean, std::sqrt(live.variance), reference.mean, std::sqrt(reference.variance),
                z, zScore(wrong, reference));
    EXPECT_LT(std::abs(z), 4.0) << "window mean " << live.mean << " (s " << std::sqrt(live.variance)
                                << "), no reuse " << reference.mean << " (s "
                                << std::sqrt(reference.variance) << ")";
    EXPECT_GT(std::abs(zScore(wrong, reference)), 4.0) << "the test cannot see a bias of 2";
    // Reuse pays: the window of 32 trees near the light is no noisier than
    // 32 trees at it (the balance heuristic over 4 keys).
    EXPECT_LT(live.variance, 4.0 * reference.variance);
}

}  // namespace
}  // namespace relume
