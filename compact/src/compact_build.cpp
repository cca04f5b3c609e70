#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <Eigen/Dense>

#include "compact_factor.h"
#include "compact_products.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/compact/compact.h"
#include "relume/core/cpu.h"
#include "relume/core/stopwatch.h"
#include "relume/player/player.h"

namespace relume {

namespace detail {
bool avx2FactoringUsable() {
#if defined(RELUME_HAVE_COMPACT_AVX2)
    return cpu::hasAvx2Fma();
#else
    return false;
#endif
}
bool avx512FactoringUsable() {
#if defined(RELUME_HAVE_COMPACT_AVX512)
    return cpu::hasAvx2Fma() && cpu::hasAvx512Skx();
#else
    return false;
#endif
}
}  // namespace detail

namespace {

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
    cache::CompactTileFactors factors;  // U and V dropped once encoded
    cache::EncodedCompactTile encoded;
    double normSquared = 0, residualSquared = 0;
    bool capped = false;
    uint64_t rgbeBytes = 0;
    std::vector<CheckSums> checks;
};

// x ← x · 2^-exponent for exponent in [-136, 128] (a decoded RGBE value's
// range), rounded once, as the double product cast to float would be: going
// down, one product with 2^-exponent (a float down to 2^-149, subnormal or
// not) is rounded once; going up, the products are exact, two of them where
// 2^-exponent is beyond float. Returns Σ x², of the scaled x, in double.
double scaleByPowerOfTwo(const detail::ProductKernels& kernels, float* x, size_t count,
                         int exponent) {
    const bool once = exponent >= -126;
    const float f1 = once ? std::ldexp(1.0f, -exponent) : std::ldexp(1.0f, 100);
    const float f2 = once ? 1.0f : std::ldexp(1.0f, -exponent - 100);
    return kernels.scaleSquares(x, count, f1, f2);
}

// `storage`: the calling thread's buffer for the tile's matrix, reused from
// tile to tile (a tile of thousands of trees is tens of MB, whose fresh pages
// the kernel would otherwise fault in and zero for every tile).
// `bytes`: the same for the tile's RGBE chunks (CacheReader::readTile).
TileResult factorTile(const cache::CacheReader& reader, uint32_t tile,
                      const CompactBuildOptions& options,
                      const std::vector<std::vector<float>>& checkWeights,
                      std::vector<float>& storage, std::vector<uint8_t>& bytes) {
    TileResult result;
    std::vector<uint32_t>& trees = result.factors.trees;
    const std::vector<cache::TileRun> runs = reader.readTile(tile, bytes);
    for (const cache::TileRun& run : runs) {
        trees.insert(trees.end(), run.treeIndices, run.treeIndices + run.chunkCount);
        result.rgbeBytes += uint64_t{run.chunkCount} * cache::kChunkBytes;
    }
    const Index n = static_cast<Index>(trees.size());
    storage.resize(static_cast<size_t>(kRows * n));
    Eigen::Map<MatrixXf> a(storage.data(), kRows, n);
    const detail::ProductKernels& kernels = detail::chosenProductKernels();
    detail::FactorOptions fo;
    fo.tolerance = options.tolerance;
    fo.maxRank = options.maxRank;
    fo.blockSize = options.blockSize;
    fo.seed = options.seed * 0x9E3779B97F4A7C15ull + tile;
    // The factoring's first sketch A·Ω summed here, each column added while
    // it is in cache after its decoding (the factoring would read the whole
    // tile once more for it, out of cache on a large tile).
    const detail::SketchTargets sketch = detail::firstSketch(static_cast<uint32_t>(n), fo);
    std::vector<float> sketched(sketch.columns * size_t{kRows}, 0.0f);
    float largest = 0;  // scanned while its column is in cache
    {
        Index column = 0;
        for (const cache::TileRun& run : runs)
            for (uint32_t i = 0; i < run.chunkCount; ++i, ++column) {
                float* decoded = a.col(column).data();
                cache::decodeRgbeChunk(run.chunk(i), decoded);
                largest = std::max(largest, kernels.largestMagnitude(decoded, kRows));
                if (sketch.columns > 0)
                    kernels.sketchColumn(
                        decoded, kRows,
                        sketch.targets.data() + static_cast<size_t>(column) * sketch.perColumn,
                        sketch.perColumn, sketched.data());
            }
    }
    result.checks.resize(checkWeights.size());
    if (!(largest > 0)) {  // black for every tree: rank 0, no columns
        trees.clear();
        const cache::TileRect rect = reader.tileRect(tile);
        for (CheckSums& c : result.checks) c.values = 3 * uint64_t{rect.width} * rect.height;
        return result;
    }
    // The factorisation runs in float, whose squares overflow from 2^64 and
    // underflow below 2^-75, while a valid RGBE value reaches 1.7e38 (exponent
    // byte 255) and goes down to 2^-136: the tile is scaled by a power of two
    // to a largest magnitude in [0.5, 1) first, exactly (only values below
    // 2^-126 of the largest, which no tolerance sees, lose bits), and the
    // scale goes back into σ (and into the check sums, in double) below.
    // ‖A‖² is the scaled tile's times the square of the scale: the values
    // that lost bits are below 2^-252 of the largest square, far under a
    // double's rounding of the sum.
    int scaleExponent = 0;  // a = 2^scaleExponent · (the scaled a)
    std::frexp(largest, &scaleExponent);
    const double scaledNormSquared =
        scaleByPowerOfTwo(kernels, a.data(), static_cast<size_t>(a.size()), scaleExponent);
    result.normSquared = std::ldexp(scaledNormSquared, 2 * scaleExponent);
    // The sketch of the scaled tile is the same scale of the sketch (a power
    // of two: exact where no sum left float's normal range). Where one
    // overflowed (values near float's largest), the factoring sketches the
    // scaled tile itself.
    if (sketch.columns > 0) {
        scaleByPowerOfTwo(kernels, sketched.data(), sketched.size(), scaleExponent);
        if (std::isfinite(kernels.largestMagnitude(sketched.data(), sketched.size())))
            fo.firstSketchValues = sketched.data();
    }
    // The check frames' weights of this tile's trees (n × 3 per frame): their
    // exact products A·W come from the factoring's first pass over A.
    const Index checkColumns = 3 * static_cast<Index>(checkWeights.size());
    MatrixXf w(n, checkColumns);
    for (size_t l = 0; l < checkWeights.size(); ++l)
        for (Index i = 0; i < n; ++i)
            for (int c = 0; c < 3; ++c)
                w(i, 3 * static_cast<Index>(l) + c) =
                    checkWeights[l][3 * size_t{trees[static_cast<size_t>(i)]} +
                                    static_cast<size_t>(c)];
    fo.extraColumns = w.data();
    fo.extraCount = static_cast<uint32_t>(checkColumns);
    detail::FactorResult fr = detail::factorImageMatrixWith(
        kernels, a.data(), static_cast<uint32_t>(n), scaledNormSquared, fo);
    result.residualSquared = std::ldexp(fr.residualSquared, 2 * scaleExponent);
    result.capped = fr.capped;
    const Index rank = static_cast<Index>(fr.sigma.size());
    cache::CompactTileFactors& f = result.factors;
    f.u = std::move(fr.u);
    f.vt = std::move(fr.vt);
    // Each rank's U column and V row scaled by powers of two to a largest
    // magnitude in [1, 2), σ by their inverse: exact (binary16 values only
    // grow, within its range), the same frames, and σ_j then within 4× of
    // the largest value its rank adds to A (σ_j max|u_j| max|v_j|), not up
    // to √(3072 n) times it, so that σ stays within binary32 wherever the
    // tile's values are, and the player's σ_j · (V_jᵀ w) is no larger than
    // the pixels it makes. Then the tile's scale back into σ, in double: a σ
    // beyond binary32 becomes +∞ here, and the writer refuses it
    // (CompactWriter::writeTile checks what the reader checks).
    std::vector<float> scaledSigma(fr.sigma);  // σ of the scaled tile, for the check frames
    f.sigma.resize(static_cast<size_t>(rank));
    for (Index j = 0; j < rank; ++j) {
        int shift = 0;  // σ_j = 2^shift · (σ_j of the balanced factors)
        for (auto [values, count] :
             {std::pair{f.u.data() + j * kRows, kRows}, std::pair{f.vt.data() + j * n, n}}) {
            float most = 0;
            for (Index i = 0; i < count; ++i) most = std::max(most, std::abs(values[i]));
            if (!(most > 0)) continue;
            int e = 0;
            std::frexp(most, &e);
            const int up = std::max(0, 1 - e);
            const float factor = std::ldexp(1.0f, up);
            for (Index i = 0; i < count; ++i) values[i] *= factor;
            shift += up;
        }
        scaledSigma[static_cast<size_t>(j)] =
            std::ldexp(scaledSigma[static_cast<size_t>(j)], -shift);
        f.sigma[static_cast<size_t>(j)] = static_cast<float>(
            std::ldexp(static_cast<double>(scaledSigma[static_cast<size_t>(j)]), scaleExponent));
    }
    const Eigen::Map<const MatrixXf> u(f.u.data(), kRows, rank);
    const Eigen::Map<const Eigen::VectorXf> sigma(scaledSigma.data(), rank);
    // Vᵀ is stored row-major (r × n): as a column-major n × r matrix V.
    const Eigen::Map<const MatrixXf> v(f.vt.data(), n, rank);

    // The check frames over this tile: exact A·W against U diag(σ) Vᵀ W.
    const cache::TileRect rect = reader.tileRect(tile);
    const Eigen::Map<const MatrixXf> exactAll(fr.extraProducts.data(), kRows, checkColumns);
    const MatrixXf approxAll = u * (sigma.asDiagonal() * (v.transpose() * w));
    for (size_t l = 0; l < checkWeights.size(); ++l) {
        // Both of the scaled tile, scaled back in double.
        const auto exact = exactAll.middleCols(3 * static_cast<Index>(l), 3);
        const auto approx = approxAll.middleCols(3 * static_cast<Index>(l), 3);
        CheckSums& sums = result.checks[l];
        double squaredError = 0, sumExact = 0, sumApprox = 0;
        for (int c = 0; c < 3; ++c)
            for (uint32_t y = 0; y < rect.height; ++y)
                for (uint32_t x = 0; x < rect.width; ++x) {
                    const Index row = c * Index{cache::kPixelsPerTile} + y * cache::kTileSize + x;
                    const double e = exact(row, c), p = approx(row, c);
                    squaredError += (p - e) * (p - e);
                    sumExact += e;
                    sumApprox += p;
                    ++sums.values;
                }
        sums.squaredError = std::ldexp(squaredError, 2 * scaleExponent);
        sums.sumExact = std::ldexp(sumExact, scaleExponent);
        sums.sumApprox = std::ldexp(sumApprox, scaleExponent);
    }
    return result;
}

}  // namespace

CompactBuildReport buildCompact(const CachePlayer& player, const std::string& cacheDir,
                                const CompactBuildOptions& options) {
    if (!(options.tolerance > 0 && options.tolerance < 1))
        throw std::invalid_argument("tolerance must lie in (0, 1)");
    if (options.blockSize == 0) throw std::invalid_argument("block size must be positive");
    const Stopwatch build;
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
    tbb::enumerable_thread_specific<std::vector<float>> storage;
    tbb::enumerable_thread_specific<std::vector<uint8_t>> bytes;
    // Tiles in batches: factored in parallel, written in order, so memory
    // holds one batch of factors and the bytes do not depend on the threads.
    const uint32_t batch = 32;
    for (uint32_t first = 0; first < report.tiles; first += batch) {
        const uint32_t last = std::min(report.tiles, first + batch);
        std::vector<TileResult> results(last - first);
        player.runInPool([&] {
            tbb::parallel_for(first, last, [&](uint32_t t) {
                TileResult& r = results[t - first];
                r = factorTile(reader, t, options, checkWeights, storage.local(), bytes.local());
                // Encoded here, in parallel (binary16, the checks, the
                // checksum): the writer then only appends the bytes in order.
                r.encoded = writer.encodeTile(t, r.factors);
                r.factors.u = {};
                r.factors.vt = {};
                const uint32_t d = ++done;
                if (options.progress) options.progress(d, report.tiles);
            });
        });
        for (uint32_t t = first; t < last; ++t) {
            TileResult& r = results[t - first];
            writer.writeEncodedTile(t, r.encoded);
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
    report.seconds = build.seconds();
    return report;
}

}  // namespace relume
