// Sampling routines: determinism and the moments of each density
// (statistical checks with fixed seeds; tolerances are > 6 standard errors).
#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "relume/scene/sampling.h"

using namespace relume;

TEST(Rng, SameSeedAndStreamGiveTheSameSequence) {
    Rng a(42, 7), b(42, 7), c(42, 8), d(43, 7);
    int diffC = 0, diffD = 0;
    for (int i = 0; i < 100; ++i) {
        uint32_t x = a.next();
        EXPECT_EQ(x, b.next());
        diffC += x != c.next();
        diffD += x != d.next();
    }
    EXPECT_GT(diffC, 95);
    EXPECT_GT(diffD, 95);
}

TEST(Rng, UniformIsInTheHalfOpenUnitInterval) {
    Rng r(1, 1);
    double sum = 0;
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
        float u = r.uniform();
        ASSERT_GE(u, 0.0f);
        ASSERT_LT(u, 1.0f);
        sum += static_cast<double>(u);
    }
    // mean 1/2, σ = 1/√12 → standard error 6.5e-4
    EXPECT_NEAR(sum / n, 0.5, 0.004);
}

TEST(Sampling, CosineHemisphereHasMeanCosineTwoThirds) {
    Rng r(3, 0);
    glm::vec3 n = glm::normalize(glm::vec3(0.3f, -0.5f, 0.8f));
    double sumCos = 0, sumCos2 = 0;
    const int count = 200000;
    for (int i = 0; i < count; ++i) {
        glm::vec3 d = sampleCosineHemisphere(n, r.uniform(), r.uniform());
        ASSERT_NEAR(glm::length(d), 1.0f, 1e-5f);
        double c = static_cast<double>(glm::dot(d, n));
        ASSERT_GE(c, -1e-6);
        sumCos += c;
        sumCos2 += c * c;
    }
    // E[cos] = 2/3, E[cos²] = 1/2 under p = cos/π; σ(cos) = 0.236 → s.e. 5e-4.
    EXPECT_NEAR(sumCos / count, 2.0 / 3.0, 0.003);
    EXPECT_NEAR(sumCos2 / count, 0.5, 0.003);
}

TEST(Sampling, UniformSphereIsCentred) {
    Rng r(4, 0);
    glm::dvec3 sum(0.0);
    const int count = 200000;
    for (int i = 0; i < count; ++i)
        sum += glm::dvec3(sampleUniformSphere(r.uniform(), r.uniform()));
    // Each coordinate has variance 1/3 → s.e. 1.3e-3.
    EXPECT_NEAR(sum.x / count, 0.0, 0.008);
    EXPECT_NEAR(sum.y / count, 0.0, 0.008);
    EXPECT_NEAR(sum.z / count, 0.0, 0.008);
}

TEST(Sampling, StratifiedSamplesCoverEveryStratum) {
    // Perfect square: one sample per grid cell.
    std::set<std::pair<int, int>> cells;
    for (uint32_t i = 0; i < 16; ++i) {
        glm::vec2 s = stratifiedSample2D(i, 0, 16, 0.999f, 0.001f);
        cells.insert({static_cast<int>(s.x * 4), static_cast<int>(s.y * 4)});
    }
    EXPECT_EQ(cells.size(), 16u);
    // N-rooks: one sample per row and per column.
    std::set<int> rows, cols;
    uint32_t perm[5] = {3, 0, 4, 1, 2};
    for (uint32_t i = 0; i < 5; ++i) {
        glm::vec2 s = stratifiedSample2D(i, perm[i], 5, 0.5f, 0.5f);
        cols.insert(static_cast<int>(s.x * 5));
        rows.insert(static_cast<int>(s.y * 5));
    }
    EXPECT_EQ(rows.size(), 5u);
    EXPECT_EQ(cols.size(), 5u);
}
