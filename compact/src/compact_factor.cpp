// One tile's factorisation (docs/player.md, "Compact combine"). Compiled once:
// the products over the tile's 3072 rows go through the kernels of
// compact_products.h (three builds, the widest the CPU runs), and Eigen does
// only the small dense work here (the k × k eigenproblems), in portable code.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "compact_factor.h"
#include "compact_products.h"
#include "relume/cache_format/compact.h"
#include "relume/core/simd.h"

namespace relume::detail {

namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::MatrixXf;
using Eigen::VectorXd;
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr Index kRows = cache::kCompactRows;

// Rounds values to binary16, as the writer will store them
// (cache::halfFromFloat: to nearest, ties to even): in binary16's normal
// range by dropping 13 of binary32's fraction bits, to nearest, ties to even;
// elsewhere (subnormal, beyond 65504) through the writer's own conversion.
void roundToHalf(MatrixXf& m) {
    for (Index i = 0; i < m.size(); ++i) {
        float& x = m.data()[i];
        uint32_t bits;
        std::memcpy(&bits, &x, sizeof bits);
        const uint32_t magnitude = bits & 0x7FFFFFFFu;
        if (magnitude >= 0x38800000u && magnitude < 0x477FE000u) {  // [2^-14, 65504)
            bits = (bits + 0xFFFu + (bits >> 13 & 1u)) & ~0x1FFFu;
            std::memcpy(&x, &bits, sizeof bits);
        } else {
            x = cache::floatFromHalf(cache::halfFromFloat(x));
        }
    }
}

double squaredNorm(const float* x, Index count) {
    double s = 0;
    for (Index i = 0; i < count; ++i) s += static_cast<double>(x[i]) * static_cast<double>(x[i]);
    return s;
}

// The targets of the sparse sign sketches of `blocks` (their column counts)
// for n columns, from `rng`: per column two of each block's columns, each
// with a random sign.
SketchTargets sketchTargets(Index n, const std::vector<Index>& blocks, std::mt19937_64& rng) {
    SketchTargets out;
    out.perColumn = 2 * blocks.size();
    out.targets.resize(static_cast<size_t>(n) * out.perColumn);
    for (Index b : blocks) out.columns += static_cast<size_t>(b);
    for (Index j = 0; j < n; ++j) {
        Index offset = 0;
        for (size_t p = 0; p < blocks.size(); ++p) {
            const uint64_t bits = rng();
            const auto size = static_cast<uint64_t>(blocks[p]);
            const Index first = static_cast<Index>(bits % size);
            const Index second =
                (first + 1 + static_cast<Index>((bits >> 16) % (size - 1))) % blocks[p];
            uint32_t* t = out.targets.data() + static_cast<size_t>(j) * out.perColumn + 2 * p;
            t[0] = static_cast<uint32_t>(offset + first) | (bits >> 62 & 1 ? 0u : 0x80000000u);
            t[1] = static_cast<uint32_t>(offset + second) | (bits >> 63 ? 0u : 0x80000000u);
            offset += blocks[p];
        }
    }
    return out;
}

// The basis size the range finder stops at for n columns, and the blocks of
// the sketch it takes from basis size `from` on: up to four blocks, none
// past the limit or half the columns (a Gaussian block then).
Index sketchLimitOf(Index n, const FactorOptions& options) {
    const Index full = std::min<Index>(n, kRows);
    const Index cap = options.maxRank > 0 ? std::min<Index>(full, Index{options.maxRank}) : full;
    return std::min<Index>(full, cap + Index{options.blockSize});
}
std::vector<Index> sketchBlocks(Index from, Index n, const FactorOptions& options) {
    const Index sketchLimit = sketchLimitOf(n, options);
    std::vector<Index> blocks;
    for (Index k = from; blocks.size() < 4 && k < sketchLimit;) {
        const Index block = std::min<Index>(Index{options.blockSize}, sketchLimit - k);
        if (!(block >= 2 && k + block <= n / 2)) break;
        blocks.push_back(block);
        k += block;
    }
    return blocks;
}

class Factoring {
  public:
    Factoring(const ProductKernels& kernels, const float* a, Index n)
        : kernels_(kernels), a_(a), n_(n) {}

    // xᵀ y (p × q) for x (m × p) and y (m × q), column-major.
    MatrixXf dot(const float* x, Index p, const float* y, Index q, Index m) const {
        MatrixXf z(p, q);
        if (p > 0 && q > 0) kernels_.dot(x, size_(p), y, size_(q), size_(m), z.data());
        return z;
    }
    MatrixXd dotDouble(const float* x, Index p, const float* y, Index q, Index m) const {
        MatrixXd z(p, q);
        if (p > 0 && q > 0) kernels_.dotDouble(x, size_(p), y, size_(q), size_(m), z.data());
        return z;
    }
    // x (m × p) · c (p × q), and y + x · c.
    MatrixXf multiply(const float* x, Index p, const RowMatrixXf& c, Index m) const {
        MatrixXf y(m, c.cols());
        if (c.cols() > 0) {
            if (p == 0) return MatrixXf::Zero(m, c.cols());
            kernels_.multiply(x, size_(p), c.data(), size_(c.cols()), size_(m), 0.0f, y.data());
        }
        return y;
    }
    void multiplyAdd(const float* x, Index p, const RowMatrixXf& c, Index m, MatrixXf& y) const {
        if (p > 0 && c.cols() > 0)
            kernels_.multiply(x, size_(p), c.data(), size_(c.cols()), size_(m), 1.0f, y.data());
    }
    // The sparse sign sketches of `blocks` (their column counts): each tree's
    // column added to two of a block's columns with random signs, the blocks
    // side by side in one pass over A; `given`: that product already summed
    // (FactorOptions::firstSketchValues), the random numbers drawn all the same.
    std::deque<MatrixXf> sketch(const std::vector<Index>& blocks, std::mt19937_64& rng,
                                const float* given = nullptr) const {
        const SketchTargets targets = sketchTargets(n_, blocks, rng);
        const auto total = static_cast<Index>(targets.columns);
        MatrixXf y(kRows, total);
        if (given)
            std::memcpy(y.data(), given, sizeof(float) * size_(kRows) * targets.columns);
        else
            kernels_.sketch(a_, size_(n_), size_(kRows), targets.targets.data(), targets.perColumn,
                            targets.columns, y.data());
        std::deque<MatrixXf> out;
        Index offset = 0;
        for (Index b : blocks) {
            out.push_back(y.middleCols(offset, b));
            offset += b;
        }
        return out;
    }

    // y's columns made orthonormal and orthogonal to q's (whose columns are
    // orthonormal to float's rounding), dropping the directions whose energy
    // is below `floor` (or 1e-6 of the block's largest: those a later block
    // finds): projected out twice (one projection in float leaves a part of
    // the size of the rounding), then whitened through the eigenvectors of
    // yᵀy, and again, as CholeskyQR2 does.
    // `projected`: where given, ‖y‖² once projected out of q's span.
    MatrixXf orthonormalise(MatrixXf y, const MatrixXf& q, double floor,
                            double* projected = nullptr) const {
        for (int round = 0; round < 2; ++round) {
            for (int projection = 0; projection < (round == 0 ? 2 : 1) && q.cols() > 0;
                 ++projection) {
                const MatrixXf c = dot(q.data(), q.cols(), y.data(), y.cols(), kRows);
                const RowMatrixXf minusC = -c;
                multiplyAdd(q.data(), q.cols(), minusC, kRows, y);
            }
            if (y.cols() == 0) return y;
            // yᵀy in float: its eigenvalues to 1e-6 of the largest, and the
            // second round orthonormalises what the first left.
            const MatrixXd g = dot(y.data(), y.cols(), y.data(), y.cols(), kRows).cast<double>();
            if (round == 0 && projected) *projected = g.trace();
            const Eigen::SelfAdjointEigenSolver<MatrixXd> es(g);
            const double largest = es.eigenvalues().size() ? es.eigenvalues().maxCoeff() : 0.0;
            const double threshold = round == 0 ? std::max(floor, 1e-6 * largest) : 1e-2;
            std::vector<Index> kept;
            for (Index j = es.eigenvalues().size() - 1; j >= 0; --j)
                if (es.eigenvalues()[j] > threshold) kept.push_back(j);
            RowMatrixXf t(y.cols(), static_cast<Index>(kept.size()));
            for (size_t c = 0; c < kept.size(); ++c)
                t.col(static_cast<Index>(c)) =
                    (es.eigenvectors().col(kept[c]) / std::sqrt(es.eigenvalues()[kept[c]]))
                        .cast<float>();
            y = multiply(y.data(), y.cols(), t, kRows);
        }
        return y;
    }

  private:
    static size_t size_(Index i) { return static_cast<size_t>(i); }

    const ProductKernels& kernels_;
    const float* a_;  // 3072 × n_, column-major; borrowed
    Index n_;
};

}  // namespace

FactorResult factorImageMatrixWith(const ProductKernels& kernels, const float* columns,
                                   uint32_t columnCount, double normSquared,
                                   const FactorOptions& options) {
    FactorResult result;
    const Index n = columnCount;
    const Factoring f(kernels, columns, n);
    const double tolerance2 = options.tolerance * options.tolerance * normSquared;
    // The residual is bounded from float products, to about 1e-6 of ‖A‖²
    // (about 1 % of tolerance² at 1 %): accepting 2 % below keeps the bound.
    const double accept2 = 0.98 * tolerance2;
    const Index full = std::min<Index>(n, kRows);
    const Index cap = options.maxRank > 0 ? std::min<Index>(full, Index{options.maxRank}) : full;
    const Index sketchLimit = sketchLimitOf(n, options);
    // Directions of a sketch with less energy than this are float's noise
    // (its projections leave about 1e-14 of ‖A‖²), and no tolerance from
    // 0.002 needs them.
    const double floor = 1e-10 * normSquared;

    // The caller's extra columns: one pass over A, rows in chunks.
    if (options.extraCount > 0) {
        const Index extra = Index{options.extraCount};
        const RowMatrixXf w = Eigen::Map<const MatrixXf>(options.extraColumns, n, extra);
        const MatrixXf product = f.multiply(columns, n, w, kRows);
        result.extraProducts.assign(product.data(), product.data() + product.size());
    }

    // Range finder: Q grows by blocks of A·Ω, orthonormalised against the
    // basis so far, and B = QᵀA (kept as Bᵀ = AᵀQ, n × k) by the block's
    // rows, until the projection keeps all but (tolerance / 2)² of ‖A‖²
    // (‖A − QB‖² = ‖A‖² − ‖B‖² for orthonormal Q: the indicator of randQB_EI,
    // Martinsson & Voronin 2016). Sparse sign sketches while the basis is
    // well below the tree count, the next four blocks' in one pass over A;
    // where the basis nears n, a Gaussian Ω, whose product has full rank
    // almost surely, lets Q reach all of A's range.
    std::mt19937_64 rng(options.seed);
    std::normal_distribution<float> gauss;
    MatrixXf q(kRows, 0), bt(n, 0);
    MatrixXd gq(0, 0);  // QᵀQ
    std::deque<MatrixXf> sketches;
    bool firstSketch = true;
    auto sketchAhead = [&](Index from) {
        const std::vector<Index> blocks = sketchBlocks(from, n, options);
        if (!blocks.empty())
            sketches = f.sketch(blocks, rng,
                                from == 0 && firstSketch ? options.firstSketchValues : nullptr);
        firstSketch = false;
    };
    // Blocks of the basis made ahead (aggregate): each block's sketch as it
    // came, its orthonormal columns, and where its rows of B lie in pendingB.
    struct Pending {
        MatrixXf raw, qi;
        Index column = 0;
    };
    std::deque<Pending> pending;
    MatrixXf pendingB;
    const bool aggregate =
        static_cast<size_t>(n) * size_t{kRows} * sizeof(float) > options.aggregateBytes;
    double captured = 0;
    bool oneMoreBlock = true;  // a round adds at least one block
    bool exhausted = false;    // a sketch found nothing above float's noise
    Index rank = 0;
    MatrixXf u, v;
    Eigen::VectorXf sigma;
    while (true) {
        while (q.cols() < sketchLimit && !exhausted) {
            const Index k = q.cols();
            if (!oneMoreBlock && normSquared - captured <= 0.25 * tolerance2) break;
            oneMoreBlock = false;
            MatrixXf qi, bi;
            if (!pending.empty()) {
                Pending next = std::move(pending.front());
                pending.pop_front();
                qi = std::move(next.qi);
                bi = pendingB.middleCols(next.column, qi.cols());
            } else {
                const Index block = std::min<Index>(Index{options.blockSize}, sketchLimit - k);
                if (!sketches.empty() && sketches.front().cols() != block) sketches.clear();
                if (sketches.empty()) sketchAhead(k);
                MatrixXf y;
                if (!sketches.empty() && sketches.front().cols() == block) {
                    y = std::move(sketches.front());
                    sketches.pop_front();
                } else {
                    RowMatrixXf omega(n, block);
                    for (Index i = 0; i < omega.size(); ++i) omega.data()[i] = gauss(rng);
                    y = f.multiply(columns, n, omega, kRows);
                }
                qi = f.orthonormalise(std::move(y), q, floor);
                qi.conservativeResize(Eigen::NoChange, std::min<Index>(qi.cols(), sketchLimit - k));
                if (qi.cols() == 0) {
                    exhausted = true;
                    break;
                }
                // A tile beyond the caches: the sketched blocks after this one
                // orthonormalised now, as this loop would one by one, and B's
                // rows of all of them in one pass over A (each entry the same
                // sum as alone); those the indicator then does not take go
                // back, unused (pending, below).
                Index more = 0;
                MatrixXf basis;
                if (aggregate && !sketches.empty()) {
                    basis.resize(kRows, k + qi.cols());
                    basis.leftCols(k) = q;
                    basis.rightCols(qi.cols()) = qi;
                    Index column = qi.cols();
                    while (!sketches.empty() && basis.cols() < sketchLimit) {
                        const Index kj = basis.cols();
                        const Index bj =
                            std::min<Index>(Index{options.blockSize}, sketchLimit - kj);
                        if (sketches.front().cols() != bj) break;
                        // E‖(I − QQᵀ)AΩ_j‖² = 2‖(I − QQᵀ)A‖² for this sketch (two
                        // signs per tree in the block's columns): the energy
                        // the basis so far leaves, estimated; a block where
                        // that is within the indicator's stop is left to the
                        // loop (B's rows for it likely never taken).
                        double projected = 0;
                        MatrixXf qj = f.orthonormalise(MatrixXf(sketches.front()), basis, floor,
                                                       &projected);
                        qj.conservativeResize(Eigen::NoChange,
                                              std::min<Index>(qj.cols(), sketchLimit - kj));
                        if (qj.cols() == 0) break;  // the loop finds it exhausted itself
                        if (0.5 * projected <= 0.25 * tolerance2) break;
                        basis.conservativeResize(Eigen::NoChange, kj + qj.cols());
                        basis.rightCols(qj.cols()) = qj;
                        pending.push_back({std::move(sketches.front()), std::move(qj), column});
                        sketches.pop_front();
                        column = basis.cols() - k;
                        more = column - qi.cols();
                    }
                }
                if (more > 0) {
                    const MatrixXf all =
                        f.dot(columns, n, basis.data() + k * kRows, qi.cols() + more, kRows);
                    bi = all.leftCols(qi.cols());
                    pendingB = all;
                } else {
                    bi = f.dot(columns, n, qi.data(), qi.cols(), kRows);  // n × block
                }
            }
            // QᵀQ by the block's rows and columns, in float: Q is orthonormal
            // to float's rounding, and the terms it enters are known to that
            // (as B = QᵀA is).
            const MatrixXd cross = f.dot(q.data(), k, qi.data(), qi.cols(), kRows).cast<double>();
            const MatrixXd self =
                f.dot(qi.data(), qi.cols(), qi.data(), qi.cols(), kRows).cast<double>();
            gq.conservativeResize(k + qi.cols(), k + qi.cols());
            gq.topRightCorner(k, qi.cols()) = cross;
            gq.bottomLeftCorner(qi.cols(), k) = cross.transpose();
            gq.bottomRightCorner(qi.cols(), qi.cols()) = self;
            q.conservativeResize(Eigen::NoChange, k + qi.cols());
            q.rightCols(qi.cols()) = qi;
            bt.conservativeResize(Eigen::NoChange, k + qi.cols());
            bt.rightCols(qi.cols()) = bi;
            captured += squaredNorm(bi.data(), bi.size());
        }
        // Blocks prepared ahead and not taken: their sketches back, unused.
        while (!pending.empty()) {
            sketches.push_front(std::move(pending.back().raw));
            pending.pop_back();
        }
        const Index k = q.cols();
        const double outside = std::max(0.0, normSquared - captured);

        // A ≈ Q B = (Q W) Σ (Bᵀ W Σ⁻¹)ᵀ from the eigenvectors W of B Bᵀ
        // (k × k, in double): B's singular values to double's rounding of
        // σ₁², far below the tolerance's σ². Keep the smallest rank within
        // 0.9 of the tolerance (the rest is room for rounding to binary16).
        const MatrixXd bbt = f.dotDouble(bt.data(), k, bt.data(), k, n);
        const Eigen::SelfAdjointEigenSolver<MatrixXd> es(bbt);
        Index positive = 0;  // eigenvalues in decreasing order, the positive ones
        std::vector<double> lambda;
        for (Index j = k - 1; j >= 0 && es.eigenvalues()[j] > 0; --j) {
            lambda.push_back(es.eigenvalues()[j]);
            ++positive;
        }
        std::vector<double> tail(size_t(positive) + 1, 0.0);  // Σ_{j ≥ r} λ_j
        for (Index j = positive - 1; j >= 0; --j)
            tail[size_t(j)] = tail[size_t(j) + 1] + lambda[size_t(j)];
        const Index most = std::min<Index>(positive, cap);
        rank = most;
        for (Index r = 0; r <= most; ++r)
            if (outside + tail[size_t(r)] <= 0.81 * tolerance2) {
                rank = r;
                break;
            }
        const double trace = bbt.trace();
        const double qbSquared = (gq.array() * bbt.array()).sum();  // ‖QB‖²
        // ‖A − QB‖² = ‖A‖² − 2⟨QᵀA, B⟩ + ‖QB‖², QᵀA = B to float's rounding.
        const double r2 = std::max(0.0, normSquared - 2 * trace + qbSquared);
        const MatrixXd iMinusGq = MatrixXd::Identity(k, k) - gq;
        const double projectedTrace = (iMinusGq.array() * bbt.array()).sum();
        while (true) {
            // The factors of rank r: W_r, σ, Û = round(Q W_r), V̂ = round(Bᵀ W_r Σ⁻¹).
            RowMatrixXf wr(k, rank), wrOverSigma(k, rank);
            sigma.resize(rank);
            for (Index j = 0; j < rank; ++j) {
                const Index e = k - 1 - j;
                sigma[j] = static_cast<float>(std::sqrt(lambda[size_t(j)]));
                wr.col(j) = es.eigenvectors().col(e).cast<float>();
                wrOverSigma.col(j) = (es.eigenvectors().col(e) / double(sigma[j])).cast<float>();
            }
            const MatrixXf qw = f.multiply(q.data(), k, wr, kRows);
            u = qw;
            v = f.multiply(bt.data(), k, wrOverSigma, n);
            roundToHalf(u);
            roundToHalf(v);
            // Â = Û Σ V̂ᵀ = Q C + D with C = W_r Σ V̂ᵀ and D = δU Σ V̂ᵀ,
            // δU = Û − Q W_r, the rounding's part. With R = A − QB and
            // E = QB − Â = Q (B − C) − D:
            //   ‖A − Â‖² = ‖R‖² + ‖E‖² + 2⟨QᵀR, B − C⟩ − 2⟨R, D⟩,
            //   ‖E‖² = ⟨QᵀQ, (B − C)(B − C)ᵀ⟩ − 2⟨B − C, QᵀδU Σ V̂ᵀ⟩ + ‖D‖²,
            // QᵀR = (I − QᵀQ) B, and |⟨R, D⟩| ≤ ‖R‖ ‖D‖: every term from k × k
            // and r × r products, in double, with no further pass over A. δU
            // from Q W_r in float is within 1e-3 of itself (binary16's
            // rounding is 2^-12, float's 2^-24), enough for the terms of
            // ‖D‖ (1e-4 of ‖A‖) it enters.
            const MatrixXf du = u - qw;
            const MatrixXd wd = wr.cast<double>();
            const VectorXd s = sigma.cast<double>();
            const MatrixXd qdu = f.dot(q.data(), k, du.data(), rank, kRows).cast<double>();
            const MatrixXd dudu = f.dot(du.data(), rank, du.data(), rank, kRows).cast<double>();
            const MatrixXd gv = f.dotDouble(v.data(), rank, v.data(), rank, n);
            const MatrixXd bv = f.dotDouble(bt.data(), k, v.data(), rank, n);  // B V̂
            const MatrixXd ws = wd * s.asDiagonal(), bvs = bv * s.asDiagonal();
            const MatrixXd bc = bbt - bvs * wd.transpose() - wd * bvs.transpose() +
                                ws * gv * ws.transpose();  // (B − C)(B − C)ᵀ
            const double crossD =
                (bvs.array() * qdu.array()).sum() -
                ((ws.transpose() * qdu * s.asDiagonal()).array() * gv.array()).sum();
            const double d2 =
                std::max(0.0, ((s * s.transpose()).array() * dudu.array() * gv.array()).sum());
            const double e2 = (gq.array() * bc.array()).sum() - 2 * crossD + d2;
            const double x1 =
                projectedTrace -
                ((wd.transpose() * iMinusGq * bv).diagonal().array() * s.array()).sum();
            result.residualSquared =
                rank == 0 ? normSquared : std::max(0.0, r2 + e2 + 2 * x1 + 2 * std::sqrt(r2 * d2));
            if (result.residualSquared <= accept2 || rank >= most) break;
            rank = std::min<Index>(most, rank + std::max<Index>(1, rank / 8));
        }
        if (result.residualSquared <= accept2 || k >= sketchLimit || exhausted) break;
        // Q drifted from orthonormality (a bright spot that dominates a tile
        // makes the indicator count energy twice): orthonormal again, B anew,
        // and Q grows further.
        q = f.orthonormalise(std::move(q), MatrixXf(kRows, 0), floor);
        gq = f.dot(q.data(), q.cols(), q.data(), q.cols(), kRows).cast<double>();
        bt = f.dot(columns, n, q.data(), q.cols(), kRows);
        captured = squaredNorm(bt.data(), bt.size());
        oneMoreBlock = true;
    }
    result.capped = result.residualSquared > tolerance2;

    result.sigma.assign(sigma.data(), sigma.data() + rank);
    result.u.assign(u.data(), u.data() + u.size());  // column-major: column j contiguous
    // V (n × r, column-major) is Vᵀ row-major: row j contiguous.
    result.vt.assign(v.data(), v.data() + v.size());
    return result;
}

SketchTargets firstSketch(uint32_t n, const FactorOptions& options) {
    std::mt19937_64 rng(options.seed);  // as factorImageMatrixWith's first draws
    return sketchTargets(Index{n}, sketchBlocks(0, Index{n}, options), rng);
}

FactorResult factorImageMatrix(const float* columns, uint32_t n, double normSquared,
                               const FactorOptions& options) {
    return factorImageMatrixWith(productKernels(), columns, n, normSquared, options);
}

const ProductKernels& builtKernels([[maybe_unused]] int lanes) {
#if defined(RELUME_HAVE_COMPACT_AVX512)
    if (lanes >= 16) return productKernelsAvx512();
#endif
#if defined(RELUME_HAVE_COMPACT_AVX2)
    if (lanes >= 8) return productKernelsAvx2();
#endif
    return productKernels();
}

const ProductKernels& chosenProductKernels() {
    static const ProductKernels& kernels = []() -> const ProductKernels& {
        const SimdLimit limit = simdLimit();
        if (limit == SimdLimit::Scalar) return productKernels();
        if (limit == SimdLimit::Native && avx512FactoringUsable()) return builtKernels(16);
        if (avx2FactoringUsable()) return builtKernels(8);
        return productKernels();
    }();
    return kernels;
}

FactorResult factorImageMatrixAvx2(const float* columns, uint32_t n, double normSquared,
                                   const FactorOptions& options) {
    return factorImageMatrixWith(builtKernels(8), columns, n, normSquared, options);
}

FactorResult factorImageMatrixAvx512(const float* columns, uint32_t n, double normSquared,
                                     const FactorOptions& options) {
    return factorImageMatrixWith(builtKernels(16), columns, n, normSquared, options);
}

}  // namespace relume::detail
