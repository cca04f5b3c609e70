// Texture wrap modes, bilinear filtering and the sRGB curve.
#include <gtest/gtest.h>

#include "relume/scene/texture.h"

using namespace relume;

TEST(Wrap, RepeatClampAndMirror) {
    EXPECT_EQ(wrapTexelIndex(-1, 4, Wrap::Repeat), 3);
    EXPECT_EQ(wrapTexelIndex(5, 4, Wrap::Repeat), 1);
    EXPECT_EQ(wrapTexelIndex(-3, 4, Wrap::ClampToEdge), 0);
    EXPECT_EQ(wrapTexelIndex(9, 4, Wrap::ClampToEdge), 3);
    // Mirrored: 0 1 2 3 | 3 2 1 0 | 0 1 ...
    EXPECT_EQ(wrapTexelIndex(4, 4, Wrap::MirroredRepeat), 3);
    EXPECT_EQ(wrapTexelIndex(7, 4, Wrap::MirroredRepeat), 0);
    EXPECT_EQ(wrapTexelIndex(8, 4, Wrap::MirroredRepeat), 0);
    EXPECT_EQ(wrapTexelIndex(-1, 4, Wrap::MirroredRepeat), 0);
    EXPECT_EQ(wrapTexelIndex(-5, 4, Wrap::MirroredRepeat), 3);
}

TEST(Sample, BilinearBetweenTexelCentresAndAcrossTheSeam) {
    Texture t;
    t.width = 2;
    t.height = 1;
    t.texelsLinear = {glm::vec3(0.0f), glm::vec3(1.0f)};
    EXPECT_FLOAT_EQ(t.sample({0.25f, 0.5f}).x, 0.0f);  // centre of texel 0
    EXPECT_FLOAT_EQ(t.sample({0.5f, 0.5f}).x, 0.5f);
    // u = 1.0 lies between texel 1 and (wrapped) texel 0.
    EXPECT_FLOAT_EQ(t.sample({1.0f, 0.5f}).x, 0.5f);
    t.wrapS = Wrap::ClampToEdge;
    EXPECT_FLOAT_EQ(t.sample({1.0f, 0.5f}).x, 1.0f);
    t.nearest = true;
    EXPECT_FLOAT_EQ(t.sample({0.49f, 0.5f}).x, 0.0f);
    EXPECT_FLOAT_EQ(t.sample({0.51f, 0.5f}).x, 1.0f);
}
