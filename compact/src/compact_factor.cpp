// One tile's factorisation (docs/player.md, "Compact combine"). This file is
// compiled three times: into relume_compact for any x86-64 (SSE2), and into
// relume_compact_avx2 and relume_compact_avx512, shared libraries of their
// own built with AVX2 and FMA, and with AVX-512 (Eigen picks its kernels at
// compile time), whose symbols are hidden and bound locally so that nothing
// else ever runs their code on a CPU without them.
#include <algorithm>
#include <cmath>
#include <deque>
#include <random>
#include <vector>

#include <Eigen/Dense>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "compact_factor.h"
#include "relume/cache_format/compact.h"

#ifndef RELUME_FACTOR_FUNCTION
#define RELUME_FACTOR_FUNCTION factorImageMatrix
#define RELUME_FACTOR_EXPORT
#else
#define RELUME_FACTOR_EXPORT __attribute__((visibility("default")))
#endif

namespace relume::detail {

namespace {

using Eigen::Index;
using Eigen::MatrixXf;
constexpr Index kRows = cache::kCompactRows;

// Rounds a matrix's entries to binary16, as the writer will store them
// (cache::halfFromFloat: to nearest, ties to even, as F16C's conversion with
// _MM_FROUND_TO_NEAREST_INT, which the AVX-512 build uses 8 at a time).
void roundToHalf(MatrixXf& m) {
    Index i = 0;
#if defined(__AVX512F__)
    for (; i + 8 <= m.size(); i += 8) {
        const __m128i h = _mm256_cvtps_ph(_mm256_loadu_ps(m.data() + i),
                                          _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
        _mm256_storeu_ps(m.data() + i, _mm256_cvtph_ps(h));
    }
#endif
    for (; i < m.size(); ++i) m.data()[i] = cache::floatFromHalf(cache::halfFromFloat(m.data()[i]));
}

double squaredNorm(const MatrixXf& m) {
    double s = 0;
    for (Index i = 0; i < m.size(); ++i)
        s += static_cast<double>(m.data()[i]) * static_cast<double>(m.data()[i]);
    return s;
}

// ‖A − U diag(σ) Vᵀ‖_F² = ‖A‖² − 2 Σ_j σ_j u_jᵀ A v_j + Σ_ij σ_i σ_j (UᵀU)_ij (VᵀV)_ij,
// for the stored (rounded) U and V, which need not be exactly orthonormal;
// `av` = A·V (float), `gu` = UᵀU and `gv` = VᵀV (double).
template <class U, class AV, class G>
double residualSquared(double normSquared, const U& u, const AV& av, const Eigen::VectorXf& sigma,
                       const G& gu, const G& gv) {
    double cross = 0;
    for (Index j = 0; j < sigma.size(); ++j)
        cross += static_cast<double>(sigma[j]) *
                 u.col(j).template cast<double>().dot(av.col(j).template cast<double>());
    double approx = 0;
    for (Index i = 0; i < sigma.size(); ++i)
        for (Index j = 0; j < sigma.size(); ++j)
            approx +=
                static_cast<double>(sigma[i]) * static_cast<double>(sigma[j]) * gu(i, j) * gv(i, j);
    return std::max(0.0, normSquared - 2.0 * cross + approx);
}

}  // namespace

RELUME_FACTOR_EXPORT FactorResult RELUME_FACTOR_FUNCTION(const float* columns, uint32_t columnCount,
                                                         double normSquared,
                                                         const FactorOptions& options) {
    FactorResult result;
    const Index n = columnCount;
    const Eigen::Map<const MatrixXf> a(columns, kRows, n);
    const double tolerance2 = options.tolerance * options.tolerance * normSquared;
    // The residual is measured in float products, to about 1e-6 of ‖A‖²
    // (about 1 % of tolerance² at 1 %): accepting 2 % below keeps the bound.
    const double accept2 = 0.98 * tolerance2;
    const Index full = std::min<Index>(n, kRows);
    const Index cap = options.maxRank > 0 ? std::min<Index>(full, Index{options.maxRank}) : full;
    const Index sketchLimit = std::min<Index>(full, cap + Index{options.blockSize});

    // Range finder: Q grows by blocks of A·Ω, orthogonalised against the
    // basis so far (twice: one pass loses orthogonality in float), until the
    // projection keeps all but (tolerance / 2)² of ‖A‖².
    std::mt19937_64 rng(options.seed);
    std::normal_distribution<float> gauss;
    MatrixXf q(kRows, 0), b(0, n);  // b = QᵀA, built block by block
    MatrixXf u, v;
    Eigen::VectorXf sigma;
    Index rank = 0;
    // Rounds: grow Q until the indicator says it holds enough; truncate,
    // round, measure the residual exactly. In float, Q drifts from
    // orthogonality where one direction dominates a tile (a bright spot), and
    // the indicator then counts energy twice: a round whose measured residual
    // is above the tolerance makes Q orthonormal again, recomputes B = QᵀA and
    // grows Q further.
    // Sparse sign sketches while the basis is well below the tree count:
    // each tree's column added to two of a block's columns with random signs,
    // 2·3072 adds a tree instead of a dense Ω's 3072·block multiply-adds, and
    // the next four blocks' sketches in one pass over A (a tile of thousands
    // of trees is read from memory once for them, not once a block). Where
    // the basis nears n, a Gaussian Ω, whose product has full rank almost
    // surely, lets Q reach all of A's range.
    std::deque<MatrixXf> sketches;  // A·Ω of the blocks to come
    auto sketchAhead = [&](Index from) {
        std::vector<Index> blocks;
        for (Index k = from; blocks.size() < 4 && k < sketchLimit;) {
            const Index block = std::min<Index>(Index{options.blockSize}, sketchLimit - k);
            if (!(block >= 2 && k + block <= n / 2)) break;
            blocks.push_back(block);
            k += block;
        }
        for (Index block : blocks) sketches.push_back(MatrixXf::Zero(kRows, block));
        for (Index j = 0; j < n; ++j)
            for (size_t p = 0; p < blocks.size(); ++p) {
                const uint64_t bits = rng();
                const auto size = static_cast<uint64_t>(blocks[p]);
                const Index first = static_cast<Index>(bits % size);
                const Index second =
                    (first + 1 + static_cast<Index>((bits >> 16) % (size - 1))) % blocks[p];
                MatrixXf& y = sketches[p];
                if (bits >> 62 & 1)
                    y.col(first) += a.col(j);
                else
                    y.col(first) -= a.col(j);
                if (bits >> 63)
                    y.col(second) += a.col(j);
                else
                    y.col(second) -= a.col(j);
            }
    };
    double captured = 0;
    bool oneMoreBlock = true;  // a round adds at least one block
    while (true) {
        while (q.cols() < sketchLimit) {
            const Index k = q.cols();
            if (!oneMoreBlock && normSquared - captured <= 0.25 * tolerance2) break;
            oneMoreBlock = false;
            const Index block = std::min<Index>(Index{options.blockSize}, sketchLimit - k);
            if (!sketches.empty() && sketches.front().cols() != block) sketches.clear();
            if (sketches.empty()) sketchAhead(k);
            MatrixXf y;
            if (!sketches.empty() && sketches.front().cols() == block) {
                y = std::move(sketches.front());
                sketches.pop_front();
            } else {
                MatrixXf omega(n, block);
                for (Index i = 0; i < omega.size(); ++i) omega.data()[i] = gauss(rng);
                y.noalias() = a * omega;
            }
            if (k > 0) {
                y -= q * (q.transpose() * y);
                y -= q * (q.transpose() * y);
            }
            const MatrixXf qi =
                Eigen::HouseholderQR<MatrixXf>(y).householderQ() * MatrixXf::Identity(kRows, block);
            MatrixXf bi = qi.transpose() * a;
            q.conservativeResize(Eigen::NoChange, k + block);
            q.rightCols(block) = qi;
            b.conservativeResize(k + block, Eigen::NoChange);
            b.bottomRows(block) = bi;
            captured += squaredNorm(bi);
        }
        const double outside = std::max(0.0, normSquared - captured);

        // A ≈ Q B = (Q U_B) Σ V_Bᵀ; keep the smallest rank within 0.9 of the
        // tolerance (the rest is room for rounding to binary16).
        Eigen::BDCSVD<MatrixXf> svd(b, Eigen::ComputeThinU | Eigen::ComputeThinV);
        const Eigen::VectorXf s = svd.singularValues();
        std::vector<double> tail(static_cast<size_t>(s.size()) + 1, 0.0);  // Σ_{j ≥ r} s_j²
        for (Index j = s.size() - 1; j >= 0; --j)
            tail[static_cast<size_t>(j)] = tail[static_cast<size_t>(j) + 1] +
                                           static_cast<double>(s[j]) * static_cast<double>(s[j]);
        const Index most = std::min<Index>(s.size(), cap);
        rank = most;
        for (Index r = 0; r <= most; ++r)
            if (outside + tail[static_cast<size_t>(r)] <= 0.81 * tolerance2) {
                rank = r;
                break;
            }
        // Rounding is entrywise, so the rounded U and V of any rank are the
        // leading columns of these; A·V̂ grows with the rank, column by column.
        MatrixXf uRounded = q * svd.matrixU();
        MatrixXf vRounded = svd.matrixV();
        roundToHalf(uRounded);
        roundToHalf(vRounded);
        // The Gram matrices in double: their diagonals are 1 to float's
        // rounding of 3072-term sums, and ‖A − Â‖² is the small difference
        // of terms of the size of ‖A‖².
        const Eigen::MatrixXd ud = uRounded.cast<double>(), vd = vRounded.cast<double>();
        const Eigen::MatrixXd gu = ud.transpose() * ud;
        const Eigen::MatrixXd gv = vd.transpose() * vd;
        MatrixXf av(kRows, vRounded.cols());
        Index measured = 0;  // columns of av computed
        while (true) {
            if (result.extraProducts.empty() && options.extraCount > 0) {
                // The caller's extra columns ride on the first residual's
                // product: one pass over A for both.
                const Index extra = Index{options.extraCount};
                MatrixXf right(n, rank + extra);
                right.leftCols(rank) = vRounded.leftCols(rank);
                right.rightCols(extra) = Eigen::Map<const MatrixXf>(options.extraColumns, n, extra);
                const MatrixXf product = a * right;
                av.leftCols(rank) = product.leftCols(rank);
                result.extraProducts.assign(product.data() + kRows * rank,
                                            product.data() + product.size());
                measured = rank;
            }
            if (rank > measured) {
                av.middleCols(measured, rank - measured).noalias() =
                    a * vRounded.middleCols(measured, rank - measured);
                measured = rank;
            }
            sigma = s.head(rank);
            result.residualSquared =
                residualSquared(normSquared, uRounded.leftCols(rank), av.leftCols(rank), sigma,
                                gu.topLeftCorner(rank, rank), gv.topLeftCorner(rank, rank));
            if (result.residualSquared <= accept2 || rank >= most) break;
            rank = std::min<Index>(most, rank + std::max<Index>(1, rank / 8));
        }
        u = uRounded.leftCols(rank);
        v = vRounded.leftCols(rank);
        if (result.residualSquared <= accept2 || q.cols() >= sketchLimit) break;
        const Index k = q.cols();
        q = Eigen::HouseholderQR<MatrixXf>(q).householderQ() * MatrixXf::Identity(kRows, k);
        b = q.transpose() * a;
        captured = squaredNorm(b);
        oneMoreBlock = true;
    }
    result.capped = result.residualSquared > tolerance2;

    result.sigma.assign(sigma.data(), sigma.data() + rank);
    result.u.assign(u.data(), u.data() + u.size());  // column-major: column j contiguous
    result.vt.resize(static_cast<size_t>(rank * n));
    for (Index j = 0; j < rank; ++j)
        for (Index i = 0; i < n; ++i) result.vt[static_cast<size_t>(j * n + i)] = v(i, j);
    return result;
}

}  // namespace relume::detail
