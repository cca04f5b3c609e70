// relume-compact's tile factorisation (compact/src/compact_factor.h), white
// box: a tile where one bright spot dominates (a VPL next to a surface) is
// where float's loss of orthogonality made the range finder's indicator count
// energy twice and stop early. Every build (portable, AVX2 + FMA, AVX-512)
// must meet the tolerance there, measured here in double, and give the
// products of the extra columns it carries.
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "compact_factor.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/format.h"

namespace relume::detail {
namespace {

constexpr uint32_t kRows = cache::kCompactRows;

// 3072 × n: a smooth rank-12 image for every tree, 8 trees with a spike at
// one pixel 1e4 times brighter, and noise at 1e-3 of the smooth part; seed 3.
std::vector<float> spikyTile(uint32_t n) {
    std::mt19937 rng(3);
    std::normal_distribution<float> gauss;
    std::uniform_real_distribution<float> u01;
    std::vector<float> basis(12 * kRows);
    for (uint32_t j = 0; j < 12; ++j)
        for (uint32_t row = 0; row < kRows; ++row)
            basis[j * kRows + row] =
                1.0f + 0.5f * std::sin(0.01f * static_cast<float>(row * (j + 1)));
    std::vector<float> a(size_t{kRows} * n);
    for (uint32_t i = 0; i < n; ++i) {
        float* column = a.data() + size_t{i} * kRows;
        for (uint32_t j = 0; j < 12; ++j) {
            const float c = u01(rng) / static_cast<float>(j + 1);
            for (uint32_t row = 0; row < kRows; ++row) column[row] += c * basis[j * kRows + row];
        }
        for (uint32_t row = 0; row < kRows; ++row)
            column[row] = std::max(0.0f, column[row] + 1e-3f * gauss(rng));
        if (i % (n / 8) == 0) column[(i * 37) % kRows] += 1e4f;
    }
    return a;
}

double measuredResidual(const std::vector<float>& a, uint32_t n, const FactorResult& f) {
    const size_t r = f.sigma.size();
    double norm2 = 0, residual2 = 0;
    for (uint32_t i = 0; i < n; ++i)
        for (uint32_t row = 0; row < kRows; ++row) {
            double approx = 0;
            for (size_t j = 0; j < r; ++j)
                approx +=
                    double(f.u[j * kRows + row]) * double(f.sigma[j]) * double(f.vt[j * n + i]);
            const double v = double(a[size_t{i} * kRows + row]);
            norm2 += v * v;
            residual2 += (v - approx) * (v - approx);
        }
    return std::sqrt(residual2 / norm2);
}

TEST(CompactFactor, ASpikyTileMeetsTheToleranceOnEveryBuild) {
    const uint32_t n = 256;
    const std::vector<float> a = spikyTile(n);
    double norm2 = 0;
    for (float v : a) norm2 += double(v) * double(v);
    // Two extra columns: uniform weights in [0, 1) (seed 5), as a frame's.
    constexpr uint32_t kExtra = 2;
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u01;
    std::vector<float> extra(size_t{n} * kExtra);
    for (float& w : extra) w = u01(rng);
    FactorOptions o;
    o.tolerance = 0.01;
    o.extraColumns = extra.data();
    o.extraCount = kExtra;
    std::vector<FactorResult (*)(const float*, uint32_t, double, const FactorOptions&)> builds = {
        factorImageMatrix};
    if (avx2FactoringUsable()) builds.push_back(factorImageMatrixAvx2);
    if (avx512FactoringUsable()) builds.push_back(factorImageMatrixAvx512);
    for (size_t b = 0; b < builds.size(); ++b) {
        const FactorResult f = builds[b](a.data(), n, norm2, o);
        EXPECT_FALSE(f.capped) << "build " << b;
        EXPECT_LT(f.sigma.size(), n / 2) << "build " << b;
        const double residual = measuredResidual(a, n, f);
        EXPECT_LE(residual, o.tolerance * (1 + 1e-4))
            << "build " << b << " rank " << f.sigma.size();
        // What it reports bounds what it stored (to float's rounding: 1e-3 of
        // the tolerance's square), and by little: the bound's one inequality,
        // |⟨A − QB, D⟩| ≤ ‖A − QB‖ ‖D‖ for the rounding's part D, costs at
        // most 2 (T / 2) 2^-12 ‖A‖², 2.4 % of T² at T = 0.01 (3 % here).
        EXPECT_LE(f.residualSquared / norm2, residual * residual + 3e-2 * o.tolerance * o.tolerance)
            << "build " << b;
        EXPECT_GE(f.residualSquared / norm2, residual * residual - 1e-3 * o.tolerance * o.tolerance)
            << "build " << b;
        // U and V as stored: every value a binary16 one.
        for (const std::vector<float>* values : {&f.u, &f.vt})
            for (float x : *values)
                ASSERT_EQ(cache::floatFromHalf(cache::halfFromFloat(x)), x) << "build " << b;
        // A · extra in float products, to 1e-5 of each column's largest value.
        ASSERT_EQ(f.extraProducts.size(), size_t{kRows} * kExtra) << "build " << b;
        for (uint32_t c = 0; c < kExtra; ++c) {
            std::vector<double> exact(kRows, 0.0);
            for (uint32_t i = 0; i < n; ++i)
                for (uint32_t row = 0; row < kRows; ++row)
                    exact[row] += double(a[size_t{i} * kRows + row]) * double(extra[c * n + i]);
            double most = 0, worst = 0;
            for (uint32_t row = 0; row < kRows; ++row) {
                most = std::max(most, std::abs(exact[row]));
                worst = std::max(worst,
                                 std::abs(double(f.extraProducts[c * kRows + row]) - exact[row]));
            }
            EXPECT_LE(worst, 1e-5 * most) << "build " << b << " column " << c;
        }
    }
}

}  // namespace
}  // namespace relume::detail
