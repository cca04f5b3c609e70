// relume-compact's tile factorisation (compact/src/compact_factor.h), white
// box: a tile where one bright spot dominates (a VPL next to a surface) is
// where float's loss of orthogonality made the range finder's indicator count
// energy twice and stop early. Every build (portable, AVX2 + FMA, AVX-512)
// must meet the tolerance there, measured here in double, and give the
// products of the extra columns it carries.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "compact_factor.h"
#include "compact_products.h"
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

// f(kernels, n, maxRank, a, ‖a‖²) for every build this CPU runs, the spiky
// tile of each column count in `columns` and each rank cap in `caps`.
template <class F>
void forEachBuildAndTile(std::initializer_list<uint32_t> columns,
                         std::initializer_list<uint32_t> caps, F&& f) {
    for (const int lanes : {4, 8, 16}) {
        if (lanes == 8 && !avx2FactoringUsable()) continue;
        if (lanes == 16 && !avx512FactoringUsable()) continue;
        for (const uint32_t n : columns) {
            const std::vector<float> a = spikyTile(n);
            double norm2 = 0;
            for (float v : a) norm2 += double(v) * double(v);
            for (const uint32_t maxRank : caps) {
                SCOPED_TRACE(std::to_string(lanes) + " lanes, n " + std::to_string(n) +
                             ", max rank " + std::to_string(maxRank));
                f(builtKernels(lanes), n, maxRank, a, norm2);
            }
        }
    }
}

// The first sketch summed by the caller (FactorOptions::firstSketchValues,
// as relume-compact sums it while decoding) gives the factoring's own
// result bit for bit, on every build, with and without a rank cap.
TEST(CompactFactor, AGivenFirstSketchIsTheFactoringsOwn) {
    forEachBuildAndTile(
        {96, 600}, {0, 20},
        [](const ProductKernels& kernels, uint32_t n, uint32_t maxRank, const std::vector<float>& a,
           double norm2) {
            FactorOptions o;
            o.seed = 5;
            o.maxRank = maxRank;
            const FactorResult own = factorImageMatrixWith(kernels, a.data(), n, norm2, o);
            const SketchTargets first = firstSketch(n, o);
            ASSERT_GT(first.columns, 0u);
            ASSERT_EQ(first.targets.size(), size_t{n} * first.perColumn);
            std::vector<float> y(first.columns * kRows, 0.0f);
            for (uint32_t i = 0; i < n; ++i)
                kernels.sketchColumn(a.data() + size_t{i} * kRows, kRows,
                                     first.targets.data() + size_t{i} * first.perColumn,
                                     first.perColumn, y.data());
            o.firstSketchValues = y.data();
            const FactorResult given = factorImageMatrixWith(kernels, a.data(), n, norm2, o);
            EXPECT_EQ(given.sigma, own.sigma);
            EXPECT_EQ(given.u, own.u);
            EXPECT_EQ(given.vt, own.vt);
            EXPECT_EQ(given.residualSquared, own.residualSquared);
            // A wrong sketch is not silently ignored: other values, another basis.
            for (float& v : y) v = -v * 0.5f + 1e-3f;
            const FactorResult wrong = factorImageMatrixWith(kernels, a.data(), n, norm2, o);
            EXPECT_NE(wrong.u, own.u);
        });
}

// The blocks of B made together (FactorOptions::aggregateBytes, for tiles
// beyond the caches) give the block-by-block result bit for bit, on every
// build, with and without a rank cap and a first sketch of its own.
TEST(CompactFactor, BlocksMadeTogetherGiveTheSameFactors) {
    forEachBuildAndTile(
        {96, 300}, {0, 40},
        [](const ProductKernels& kernels, uint32_t n, uint32_t maxRank, const std::vector<float>& a,
           double norm2) {
            FactorOptions o;
            o.seed = 9;
            o.maxRank = maxRank;
            o.tolerance = 4e-4;  // below the noise: several blocks
            o.aggregateBytes = SIZE_MAX;
            const FactorResult alone = factorImageMatrixWith(kernels, a.data(), n, norm2, o);
            o.aggregateBytes = 0;
            const FactorResult together = factorImageMatrixWith(kernels, a.data(), n, norm2, o);
            EXPECT_GE(alone.sigma.size(), 17u) << alone.sigma.size();  // two blocks or more
            EXPECT_EQ(together.sigma, alone.sigma);
            EXPECT_EQ(together.u, alone.u);
            EXPECT_EQ(together.vt, alone.vt);
            EXPECT_EQ(together.residualSquared, alone.residualSquared);
        });
}

// Every build's products against double on odd shapes (row counts with a
// tail below each build's lanes, column counts off the register blocks),
// uniform values in [-1, 1) (seed 11): float sums of m terms within
// m · 2^-24 · Σ|x||y| (a bound on any order of summation), double ones
// within 1e-12 of it.
TEST(CompactProducts, EveryBuildMatchesDoubleOnOddShapes) {
    std::vector<std::pair<const char*, const ProductKernels*>> builds = {
        {"portable", &productKernels()}};
    if (avx2FactoringUsable()) builds.push_back({"avx2", &builtKernels(8)});
    if (avx512FactoringUsable()) builds.push_back({"avx512", &builtKernels(16)});
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    // Σ a_t b_t and Σ |a_t b_t| over count terms `strideA` and `strideB` apart.
    auto products = [](const float* a, size_t strideA, const float* b, size_t strideB,
                       size_t count) {
        double exact = 0, size = 0;
        for (size_t t = 0; t < count; ++t) {
            const double term = double(a[t * strideA]) * double(b[t * strideB]);
            exact += term;
            size += std::abs(term);
        }
        return std::pair{exact, size};
    };
    auto random = [&](size_t count) {
        std::vector<float> v(count);
        for (float& x : v) x = u(rng);
        return v;
    };
    for (const size_t m : {size_t{3}, size_t{77}, size_t{3072}})
        for (const auto& [p, q] : {std::pair<size_t, size_t>{1, 1}, {5, 7}, {13, 29}}) {
            const std::vector<float> x = random(m * p), y = random(m * q), c = random(p * q);
            for (const auto& [name, k] : builds) {
                const std::string at = std::string(name) + " m " + std::to_string(m) + " p " +
                                       std::to_string(p) + " q " + std::to_string(q);
                std::vector<float> z(p * q);
                std::vector<double> zd(p * q);
                k->dot(x.data(), p, y.data(), q, m, z.data());
                k->dotDouble(x.data(), p, y.data(), q, m, zd.data());
                // xᵀx (the Gram matrices: half the blocks, mirrored) as
                // xᵀ of a copy of x, bit for bit.
                const std::vector<float> copy(x);
                for (const bool inDouble : {false, true}) {
                    std::vector<float> gram(p * p, 7.0f), gramOfCopy(p * p, 8.0f);
                    std::vector<double> gramD(p * p, 7.0), gramOfCopyD(p * p, 8.0);
                    if (inDouble) {
                        k->dotDouble(x.data(), p, x.data(), p, m, gramD.data());
                        k->dotDouble(x.data(), p, copy.data(), p, m, gramOfCopyD.data());
                        EXPECT_EQ(gramD, gramOfCopyD) << at;
                    } else {
                        k->dot(x.data(), p, x.data(), p, m, gram.data());
                        k->dot(x.data(), p, copy.data(), p, m, gramOfCopy.data());
                        EXPECT_EQ(gram, gramOfCopy) << at;
                    }
                }
                for (size_t i = 0; i < p; ++i)
                    for (size_t j = 0; j < q; ++j) {
                        const auto [exact, size] =
                            products(x.data() + i * m, 1, y.data() + j * m, 1, m);
                        ASSERT_NEAR(z[i + j * p], exact, double(m) * 0x1p-24 * size) << at;
                        ASSERT_NEAR(zd[i + j * p], exact, 1e-12 * size) << at;
                    }
                // y' = y + x c, and x c alone.
                std::vector<float> sum(y), product(m * q, 7.0f);
                k->multiply(x.data(), p, c.data(), q, m, 1.0f, sum.data());
                k->multiply(x.data(), p, c.data(), q, m, 0.0f, product.data());
                for (size_t r = 0; r < m; ++r)
                    for (size_t j = 0; j < q; ++j) {
                        const auto [exact, size] = products(x.data() + r, m, c.data() + j, q, p);
                        const double bound = double(p + 1) * 0x1p-24 * (size + 1);
                        ASSERT_NEAR(product[j * m + r], exact, bound) << at;
                        ASSERT_NEAR(sum[j * m + r], exact + double(y[j * m + r]), bound) << at;
                    }
                // The sketch: each of x's p columns into 2 of q columns with signs.
                std::vector<uint32_t> targets(2 * p);
                for (size_t i = 0; i < p; ++i) {
                    targets[2 * i] = uint32_t(i % q) | (i % 3 == 0 ? 0x80000000u : 0u);
                    targets[2 * i + 1] = uint32_t((i * 5 + 1) % q) | (i % 2 ? 0x80000000u : 0u);
                }
                std::vector<float> sketched(m * q, 7.0f);
                k->sketch(x.data(), p, m, targets.data(), 2, q, sketched.data());
                std::vector<double> expected(m * q, 0.0);
                for (size_t i = 0; i < p; ++i)
                    for (size_t t = 0; t < 2; ++t) {
                        const uint32_t target = targets[2 * i + t];
                        const double sign = target >> 31 ? -1.0 : 1.0;
                        for (size_t r = 0; r < m; ++r)
                            expected[(target & 0x7FFFFFFFu) * m + r] += sign * double(x[i * m + r]);
                    }
                for (size_t e = 0; e < m * q; ++e)
                    ASSERT_NEAR(sketched[e], expected[e], double(2 * p) * 0x1p-24 * double(2 * p))
                        << at;
                // The same sketch column by column: the same sums in the same
                // order (column i's terms after column i − 1's), bit for bit.
                std::vector<float> byColumn(m * q, 0.0f);
                for (size_t i = 0; i < p; ++i)
                    k->sketchColumn(x.data() + i * m, m, targets.data() + 2 * i, 2,
                                    byColumn.data());
                EXPECT_EQ(byColumn, sketched) << at;
                // The largest magnitude, and the scaling by powers of two (exact).
                std::vector<float> scaled(x);
                scaled[m * p / 2] = -3.5f;
                EXPECT_EQ(k->largestMagnitude(scaled.data(), scaled.size()), 3.5f) << at;
                double squares = 0;
                for (float& v : scaled) v = std::ldexp(v, -3);
                for (float v : scaled) squares += double(v) * double(v);
                std::vector<float> mine(x);
                mine[m * p / 2] = -3.5f;
                const double got = k->scaleSquares(mine.data(), mine.size(), 0.25f, 0.5f);
                EXPECT_EQ(mine, scaled) << at;
                EXPECT_NEAR(got, squares, 1e-12 * squares) << at;
            }
        }
}

}  // namespace
}  // namespace relume::detail
