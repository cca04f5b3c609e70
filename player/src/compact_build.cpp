#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>

#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <Eigen/Dense>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/player/compact.h"
#include "relume/player/player.h"

namespace relume {

namespace {

using Clock = std::chrono::steady_clock;
using Eigen::Index;
using Eigen::MatrixXf;
constexpr Index kRows = cache::kCompactRows;

// Frames played both ways while building: per light, the squared error and
// the sums over the tile's pixel-channels inside the image.
struct CheckSums {
    double squaredError = 0, sumExact = 0, sumApprox = 0;
    uint64_t values = 0;
};

struct TileResult {
    cache::CompactTileFactors factors;
    double normSquared = 0, residualSquared = 0;
    bool capped = false;
    uint64_t rgbeBytes = 0;
    std::vector<CheckSums> checks;
};

// Rounds a matrix's entries to binary16, as the writer will store them.
void roundToHalf(MatrixXf& m) {
    for (Index i = 0; i < m.size(); ++i)
        m.data()[i] = cache::floatFromHalf(cache::halfFromFloat(m.data()[i]));
}

double squaredNorm(const MatrixXf& m) {
    double s = 0;
    for (Index i = 0; i < m.size(); ++i)
        s += static_cast<double>(m.data()[i]) * static_cast<double>(m.data()[i]);
    return s;
}

// ‖A − U diag(σ) Vᵀ‖_F² = ‖A‖² − 2 Σ_j σ_j u_jᵀ A v_j + Σ_ij σ_i σ_j (UᵀU)_ij (VᵀV)_ij,
// for the stored (rounded) U and V, which need not be exactly orthonormal.
double residualSquared(const MatrixXf& a, double normSquared, const MatrixXf& u,
                       const Eigen::VectorXf& sigma, const MatrixXf& v) {
    const MatrixXf av = a * v;  // 3072 × r
    double cross = 0;
    for (Index j = 0; j < sigma.size(); ++j)
        cross += static_cast<double>(sigma[j]) * static_cast<double>(u.col(j).dot(av.col(j)));
    const MatrixXf gu = u.transpose() * u, gv = v.transpose() * v;
    double approx = 0;
    for (Index i = 0; i < sigma.size(); ++i)
        for (Index j = 0; j < sigma.size(); ++j)
            approx += static_cast<double>(sigma[i]) * static_cast<double>(sigma[j]) *
                      static_cast<double>(gu(i, j)) * static_cast<double>(gv(i, j));
    return std::max(0.0, normSquared - 2.0 * cross + approx);
}

TileResult factorTile(const cache::CacheReader& reader, uint32_t tile,
                      const CompactBuildOptions& options,
                      const std::vector<std::vector<float>>& checkWeights) {
    TileResult result;
    std::vector<uint32_t>& trees = result.factors.trees;
    for (const cache::TileRun& run : reader.tile(tile)) {
        trees.insert(trees.end(), run.treeIndices, run.treeIndices + run.chunkCount);
        result.rgbeBytes += uint64_t{run.chunkCount} * cache::kChunkBytes;
    }
    const Index n = static_cast<Index>(trees.size());
    MatrixXf a(kRows, n);
    {
        Index column = 0;
        for (const cache::TileRun& run : reader.tile(tile))
            for (uint32_t i = 0; i < run.chunkCount; ++i, ++column)
                cache::decodeRgbeChunk(run.chunk(i), a.col(column).data());
    }
    result.normSquared = squaredNorm(a);
    result.checks.resize(checkWeights.size());
    if (!(result.normSquared > 0)) {  // black for every tree: rank 0, no columns
        trees.clear();
        const cache::TileRect rect = reader.tileRect(tile);
        for (CheckSums& c : result.checks) c.values = 3 * uint64_t{rect.width} * rect.height;
        return result;
    }
    const double tolerance2 = options.tolerance * options.tolerance * result.normSquared;
    const Index full = std::min<Index>(n, kRows);
    const Index cap = options.maxRank > 0 ? std::min<Index>(full, options.maxRank) : full;
    const Index sketchLimit = std::min<Index>(full, cap + options.blockSize);

    // Range finder: Q grows by blocks of A·Ω, orthogonalised against the
    // basis so far (twice: one pass loses orthogonality in float), until the
    // projection keeps all but (tolerance / 2)² of ‖A‖².
    std::mt19937_64 rng(options.seed * 0x9E3779B97F4A7C15ull + tile);
    std::normal_distribution<float> gauss;
    MatrixXf q(kRows, 0), b(0, n);
    double captured = 0;
    while (q.cols() < sketchLimit) {
        const Index k = q.cols();
        const Index block = std::min<Index>(options.blockSize, sketchLimit - k);
        MatrixXf omega(n, block);
        for (Index i = 0; i < omega.size(); ++i) omega.data()[i] = gauss(rng);
        MatrixXf y = a * omega;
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
        if (result.normSquared - captured <= 0.25 * tolerance2) break;
    }
    const double outside = std::max(0.0, result.normSquared - captured);

    // A ≈ Q B = (Q U_B) Σ V_Bᵀ; keep the smallest rank within 0.9 of the
    // tolerance (the rest is room for rounding to binary16).
    Eigen::BDCSVD<MatrixXf> svd(b, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::VectorXf s = svd.singularValues();
    std::vector<double> tail(static_cast<size_t>(s.size()) + 1, 0.0);  // Σ_{j ≥ r} s_j²
    for (Index j = s.size() - 1; j >= 0; --j)
        tail[static_cast<size_t>(j)] = tail[static_cast<size_t>(j) + 1] +
                                       static_cast<double>(s[j]) * static_cast<double>(s[j]);
    Index rank = std::min<Index>(s.size(), cap);
    for (Index r = 0; r <= std::min<Index>(s.size(), cap); ++r)
        if (outside + tail[static_cast<size_t>(r)] <= 0.81 * tolerance2) {
            rank = r;
            break;
        }
    const MatrixXf uFull = q * svd.matrixU();
    MatrixXf u, v;
    Eigen::VectorXf sigma;
    while (true) {
        u = uFull.leftCols(rank);
        v = svd.matrixV().leftCols(rank);
        sigma = s.head(rank);
        roundToHalf(u);
        roundToHalf(v);
        result.residualSquared = residualSquared(a, result.normSquared, u, sigma, v);
        if (result.residualSquared <= tolerance2 || rank >= std::min<Index>(s.size(), cap)) break;
        rank = std::min<Index>(std::min<Index>(s.size(), cap), rank + std::max<Index>(1, rank / 8));
    }
    result.capped = result.residualSquared > tolerance2;

    cache::CompactTileFactors& f = result.factors;
    f.sigma.assign(sigma.data(), sigma.data() + rank);
    f.u.assign(u.data(), u.data() + u.size());  // column-major: column j contiguous
    f.vt.resize(static_cast<size_t>(rank * n));
    for (Index j = 0; j < rank; ++j)
        for (Index i = 0; i < n; ++i) f.vt[static_cast<size_t>(j * n + i)] = v(i, j);

    // The check frames over this tile: exact A·W against U diag(σ) Vᵀ W.
    const cache::TileRect rect = reader.tileRect(tile);
    MatrixXf w(n, 3);
    for (size_t l = 0; l < checkWeights.size(); ++l) {
        for (Index i = 0; i < n; ++i)
            for (int c = 0; c < 3; ++c)
                w(i, c) = checkWeights[l][3 * size_t{trees[static_cast<size_t>(i)]} +
                                          static_cast<size_t>(c)];
        const MatrixXf exact = a * w;
        const MatrixXf approx = u * (sigma.asDiagonal() * (v.transpose() * w));
        CheckSums& sums = result.checks[l];
        for (int c = 0; c < 3; ++c)
            for (uint32_t y = 0; y < rect.height; ++y)
                for (uint32_t x = 0; x < rect.width; ++x) {
                    const Index row = c * Index{cache::kPixelsPerTile} + y * cache::kTileSize + x;
                    const double e = exact(row, c), p = approx(row, c);
                    sums.squaredError += (p - e) * (p - e);
                    sums.sumExact += e;
                    sums.sumApprox += p;
                    ++sums.values;
                }
    }
    return result;
}

}  // namespace

CompactBuildReport buildCompact(const CachePlayer& player, const std::string& cacheDir,
                                const CompactBuildOptions& options) {
    if (!(options.tolerance > 0 && options.tolerance < 1))
        throw std::invalid_argument("tolerance must lie in (0, 1)");
    if (options.blockSize == 0) throw std::invalid_argument("block size must be positive");
    const auto start = Clock::now();
    const cache::CacheReader& reader = player.reader();
    if (!reader.isComplete())
        throw std::invalid_argument(cacheDir +
                                    ": the cache is incomplete; finish it (relume-precompute "
                                    "--resume) before relume-compact");
    CompactBuildReport report;
    report.tiles = reader.tileCount();

    // Check frames: the keys' own lights, evenly spaced over the keys.
    std::vector<std::vector<float>> checkWeights;
    const std::vector<PunctualLight> keys = player.keyLights();
    const uint32_t checks =
        static_cast<uint32_t>(std::min<size_t>(options.checkFrames, keys.size()));
    for (uint32_t i = 0; i < checks; ++i) {
        const size_t key = checks == 1 ? keys.size() / 2 : i * (keys.size() - 1) / (checks - 1);
        checkWeights.push_back(player.weights({keys[key]}));
    }
    std::vector<CheckSums> checkTotals(checks);

    cache::CompactWriter writer(cacheDir, reader.manifest(), options.syncToDisk);
    double normTotal = 0, residualTotal = 0, rankSum = 0;
    uint32_t nonBlack = 0;
    std::atomic<uint32_t> done{0};
    // Tiles in batches: factored in parallel, written in order, so memory
    // holds one batch of factors and the bytes do not depend on the threads.
    const uint32_t batch = 32;
    for (uint32_t first = 0; first < report.tiles; first += batch) {
        const uint32_t last = std::min(report.tiles, first + batch);
        std::vector<TileResult> results(last - first);
        player.runInPool([&] {
            tbb::parallel_for(first, last, [&](uint32_t t) {
                results[t - first] = factorTile(reader, t, options, checkWeights);
                const uint32_t d = ++done;
                if (options.progress) options.progress(d, report.tiles);
            });
        });
        for (uint32_t t = first; t < last; ++t) {
            TileResult& r = results[t - first];
            writer.writeTile(t, r.factors);
            report.rgbeBytes += r.rgbeBytes;
            normTotal += r.normSquared;
            residualTotal += r.residualSquared;
            if (r.normSquared > 0) {
                report.worstTileResidual = std::max(report.worstTileResidual,
                                                    std::sqrt(r.residualSquared / r.normSquared));
                rankSum += r.factors.rank();
                ++nonBlack;
            }
            report.maxRankUsed = std::max(report.maxRankUsed, r.factors.rank());
            report.tilesCapped += r.capped;
            for (uint32_t l = 0; l < checks; ++l) {
                checkTotals[l].squaredError += r.checks[l].squaredError;
                checkTotals[l].sumExact += r.checks[l].sumExact;
                checkTotals[l].sumApprox += r.checks[l].sumApprox;
                checkTotals[l].values += r.checks[l].values;
            }
        }
    }
    report.meanRank = nonBlack ? rankSum / nonBlack : 0;
    report.overallResidual = normTotal > 0 ? std::sqrt(residualTotal / normTotal) : 0;
    report.checkFrames = checks;
    for (const CheckSums& c : checkTotals) {
        if (!(c.sumExact > 0) || c.values == 0) continue;
        const double mean = c.sumExact / static_cast<double>(c.values);
        report.checkWorstRelativeRmse =
            std::max(report.checkWorstRelativeRmse,
                     std::sqrt(c.squaredError / static_cast<double>(c.values)) / mean);
        report.checkWorstMeanError =
            std::max(report.checkWorstMeanError, std::abs(c.sumApprox - c.sumExact) / c.sumExact);
    }
    cache::CompactSummary summary;
    summary.maxRank = report.maxRankUsed;
    summary.tolerance = static_cast<float>(options.tolerance);
    summary.worstTileResidual = static_cast<float>(report.worstTileResidual);
    summary.overallResidual = static_cast<float>(report.overallResidual);
    summary.checkFrames = report.checkFrames;
    summary.checkWorstRelativeRmse = static_cast<float>(report.checkWorstRelativeRmse);
    summary.checkWorstMeanError = static_cast<float>(report.checkWorstMeanError);
    report.compactBytes = writer.finish(summary);
    report.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    return report;
}

}  // namespace relume
