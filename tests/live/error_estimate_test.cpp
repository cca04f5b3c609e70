// The split-half error estimate (relume/live/error_estimate.h) on synthetic
// trees whose noise is known: the estimate matches the true relative RMS
// error of their combine and falls as 1/√n with the trees.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "relume/live/error_estimate.h"

using namespace relume;

namespace {

// n trees of w × h pixels, each pixel and channel 1 + σ·N(0, 1), independent.
struct SyntheticTrees {
    SyntheticTrees(size_t n, int w, int h, float sigma, uint32_t seed) : width(w), height(h) {
        std::mt19937 rng(seed);
        std::normal_distribution<float> normal(0.0f, 1.0f);
        for (size_t s = 0; s < n; ++s) {
            ImageRGB image(w, h);
            for (glm::vec3& p : image.pixels)
                p = glm::vec3(1.0f) + sigma * glm::vec3(normal(rng), normal(rng), normal(rng));
            images.push_back(std::move(image));
        }
    }
    // Σ_s W(s) I_s, the player's combine for these trees.
    ImageRGB combine(const std::vector<float>& w) const {
        ImageRGB out(width, height);
        for (size_t s = 0; s < images.size(); ++s)
            for (size_t i = 0; i < out.pixels.size(); ++i)
                out.pixels[i] +=
                    glm::vec3(w[3 * s], w[3 * s + 1], w[3 * s + 2]) * images[s].pixels[i];
        return out;
    }
    int width, height;
    std::vector<ImageRGB> images;
};

// The relative RMS error of the combine with equal weights 1/n (its
// expectation is 1 everywhere), and the split-half estimate of it.
void errors(const SyntheticTrees& t, double* actual, double* estimate) {
    const std::vector<float> w(3 * t.images.size(), 1.0f / static_cast<float>(t.images.size()));
    const ImageRGB f = t.combine(w);
    double e2 = 0.0, f2 = 0.0;
    for (const glm::vec3& p : f.pixels)
        for (int c = 0; c < 3; ++c) {
            const double v = p[c];
            e2 += (v - 1.0) * (v - 1.0);
            f2 += v * v;
        }
    *actual = std::sqrt(e2 / f2);
    *estimate =
        estimateRelativeError(w, f, [&](const std::vector<float>& x) { return t.combine(x); });
}

}  // namespace

TEST(ErrorEstimate, HalvesAlternateOverTheWeightedTreesWithDoubledSignedWeights) {
    // Trees 0, 2, 3 and 5 weighted (tree 3 in one channel only), 1 and 4 not.
    const std::vector<float> w = {1, 2, 3, 0, 0, 0, 4, 5, 6, 0, 7, 0, 0, 0, 0, 8, 9, 10};
    size_t weighted = 0;
    const std::vector<float> d = halfDifferenceWeights(w, &weighted);
    EXPECT_EQ(weighted, 4u);
    const std::vector<float> expected = {2, 4,  6, 0, 0, 0, -8,  -10, -12,
                                         0, 14, 0, 0, 0, 0, -16, -18, -20};
    EXPECT_EQ(d, expected);
}

TEST(ErrorEstimate, IsUnknownWithoutTwoTreesOrForABlackFrame) {
    const SyntheticTrees one(1, 8, 8, 0.1f, 1);
    double actual = 0, estimate = 0;
    errors(one, &actual, &estimate);
    EXPECT_TRUE(std::isnan(estimate));
    EXPECT_TRUE(std::isnan(relativeErrorFromHalves(ImageRGB(4, 4), ImageRGB(4, 4))));
    EXPECT_TRUE(std::isnan(relativeErrorFromHalves(ImageRGB(4, 4), ImageRGB(4, 5))));
}

// 64 × 64 pixels × 3 channels = 12288 independent values: the estimated
// variance has a relative standard deviation of about √(2/12288) = 1.3 %, the
// actual error's likewise, so ±10 % on their ratio is beyond 5 standard
// deviations of both (a failure by chance below 1e-6). Seeds 7 and 8, fixed.
TEST(ErrorEstimate, MatchesTheActualErrorAndFallsAsOneOverRootN) {
    double actual16 = 0, estimate16 = 0, actual256 = 0, estimate256 = 0;
    errors(SyntheticTrees(16, 64, 64, 0.5f, 7), &actual16, &estimate16);
    errors(SyntheticTrees(256, 64, 64, 0.5f, 8), &actual256, &estimate256);
    // σ / √n over a mean of 1.
    EXPECT_NEAR(actual16, 0.5 / 4.0, 0.1 * 0.5 / 4.0);
    EXPECT_NEAR(estimate16 / actual16, 1.0, 0.1);
    EXPECT_NEAR(estimate256 / actual256, 1.0, 0.1);
    EXPECT_NEAR(estimate16 / estimate256, 4.0, 0.4);
}
