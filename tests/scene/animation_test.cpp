// Keyframe interpolation: LINEAR, STEP, CUBICSPLINE, rotations.
#include <gtest/gtest.h>

#include "relume/scene/animation.h"

using namespace relume;

namespace {
KeyframeTrack track(Interpolation i, std::vector<float> times, std::vector<glm::vec4> values) {
    KeyframeTrack t;
    t.interpolation = i;
    t.timesSeconds = std::move(times);
    t.values = std::move(values);
    return t;
}
}  // namespace

TEST(Keyframes, LinearInterpolatesAndClampsOutsideTheKeys) {
    auto t = track(Interpolation::Linear, {1, 3}, {{0, 0, 0, 0}, {4, 2, -2, 0}});
    EXPECT_EQ(t.evaluate(2.0), glm::vec4(2, 1, -1, 0));
    EXPECT_EQ(t.evaluate(0.0), glm::vec4(0, 0, 0, 0));
    EXPECT_EQ(t.evaluate(9.0), glm::vec4(4, 2, -2, 0));
}

TEST(Keyframes, StepHoldsTheEarlierKey) {
    auto t = track(Interpolation::Step, {0, 1, 2}, {{1, 0, 0, 0}, {2, 0, 0, 0}, {3, 0, 0, 0}});
    EXPECT_EQ(t.evaluate(0.99).x, 1.0f);
    EXPECT_EQ(t.evaluate(1.0).x, 2.0f);
    EXPECT_EQ(t.evaluate(1.5).x, 2.0f);
}

TEST(Keyframes, CubicSplineIsTheGltfHermite) {
    // Keys at t = 0 and 2, values 0 and 1, out-tangent of key 0 = 1, in-tangent of key 1 = 0.
    // p(u) = (2u³−3u²+1)·0 + (u³−2u²+u)·dt·1 + (−2u³+3u²)·1 + (u³−u²)·dt·0 with dt = 2.
    auto t =
        track(Interpolation::CubicSpline, {0, 2},
              {{9, 9, 9, 9}, {0, 0, 0, 0}, {1, 0, 0, 0}, {0, 0, 0, 0}, {1, 0, 0, 0}, {9, 9, 9, 9}});
    for (double time : {0.5, 1.0, 1.5}) {
        double u = time / 2.0;
        double expected = (u * u * u - 2 * u * u + u) * 2.0 + (-2 * u * u * u + 3 * u * u);
        EXPECT_NEAR(t.evaluate(time).x, expected, 1e-6) << time;
    }
    EXPECT_EQ(t.evaluate(2.0).x, 1.0f);  // the value, not a tangent
}

TEST(Keyframes, RotationsSlerpTheShortWay) {
    auto t = track(Interpolation::Linear, {0, 1},
                   {{0, 0, 0, 1}, {0, -1, 0, 0}});  // 0° and 180° about Y (−q)
    t.isRotation = true;
    glm::vec4 q = t.evaluate(0.5);
    EXPECT_NEAR(glm::length(q), 1.0f, 1e-6f);
    EXPECT_NEAR(std::abs(q.y), std::sqrt(0.5f), 1e-5f);
    EXPECT_NEAR(std::abs(q.w), std::sqrt(0.5f), 1e-5f);
}

TEST(NodeChain, KeyTimesAreTheUnionOfAllTracks) {
    NodeChainAnimation chain;
    chain.tracks.push_back(track(Interpolation::Linear, {0, 1, 2}, {{}, {}, {}}));
    chain.tracks.push_back(track(Interpolation::Linear, {1, 5}, {{}, {}}));
    AnimatedNode a, b;
    a.translationTrack = 0;
    b.scaleTrack = 1;
    chain.chainRootFirst = {a, b};
    EXPECT_EQ(chain.keyTimesSeconds(), (std::vector<double>{0, 1, 2, 5}));
}
