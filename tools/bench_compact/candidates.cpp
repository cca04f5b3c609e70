// The candidates for a compact playback representation, measured
// (candidates.h).
#include "candidates.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>

#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <Eigen/Dense>

#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/parse.h"
#include "relume/core/stopwatch.h"
#include "relume/player/player.h"

namespace relume::bench_compact {
namespace {

constexpr int kRows = 3 * static_cast<int>(cache::kPixelsPerTile);

// One tile's trees and its image matrix (pixel-channels × trees, planar
// channels as the RGBE decoder writes them).
struct TileMatrix {
    std::vector<uint32_t> trees;
    Eigen::MatrixXf a;
};

TileMatrix tileMatrix(const cache::CacheReader& reader, uint32_t tile) {
    TileMatrix m;
    for (const cache::TileRun& run : reader.tile(tile))
        m.trees.insert(m.trees.end(), run.treeIndices, run.treeIndices + run.chunkCount);
    m.a.resize(kRows, static_cast<Eigen::Index>(m.trees.size()));
    Eigen::Index column = 0;
    for (const cache::TileRun& run : reader.tile(tile))
        for (uint32_t i = 0; i < run.chunkCount; ++i, ++column)
            cache::decodeRgbeChunk(run.chunk(i), m.a.col(column).data());
    return m;
}

// A_t ≈ U · SVt, rank up to maxRank, singular values descending.
struct Factors {
    Eigen::MatrixXf u;    // kRows × k
    Eigen::MatrixXf svt;  // k × n (Σ V^T)
    Eigen::VectorXf sigma;
    double frobenius2 = 0;  // ‖A‖_F²
};

Factors randomisedSvd(const Eigen::MatrixXf& a, int maxRank, uint64_t seed) {
    Factors f;
    f.frobenius2 = static_cast<double>(a.squaredNorm());
    const Eigen::Index n = a.cols();
    const Eigen::Index k = std::min<Eigen::Index>({maxRank + 8, n, a.rows()});
    if (k == 0) return f;
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> gauss;
    Eigen::MatrixXf omega(n, k);
    for (Eigen::Index i = 0; i < omega.size(); ++i) omega.data()[i] = gauss(rng);
    Eigen::MatrixXf y = a * omega;
    // One power iteration, re-orthonormalised: the spectrum of these images
    // decays slowly enough for it to matter.
    Eigen::MatrixXf q = Eigen::HouseholderQR<Eigen::MatrixXf>(y).householderQ() *
                        Eigen::MatrixXf::Identity(a.rows(), k);
    Eigen::MatrixXf z = a.transpose() * q;
    z = Eigen::HouseholderQR<Eigen::MatrixXf>(z).householderQ() * Eigen::MatrixXf::Identity(n, k);
    y = a * z;
    q = Eigen::HouseholderQR<Eigen::MatrixXf>(y).householderQ() *
        Eigen::MatrixXf::Identity(a.rows(), k);
    Eigen::MatrixXf b = q.transpose() * a;  // k × n
    Eigen::BDCSVD<Eigen::MatrixXf> svd(b, Eigen::ComputeThinU | Eigen::ComputeThinV);
    f.u = q * svd.matrixU();
    f.sigma = svd.singularValues();
    f.svt = f.sigma.asDiagonal() * svd.matrixV().transpose();
    return f;
}

// Smallest rank whose residual ‖A − A_r‖_F ≤ tolerance · ‖A‖_F (the residual
// from the captured singular values and the total energy).
int rankFor(const Factors& f, double tolerance) {
    double captured = 0;
    const double allowed = tolerance * tolerance * f.frobenius2;
    for (int r = 0; r < f.sigma.size(); ++r) {
        if (f.frobenius2 - captured <= allowed) return r;
        captured += static_cast<double>(f.sigma[r]) * static_cast<double>(f.sigma[r]);
    }
    return static_cast<int>(f.sigma.size());
}

struct ErrorStats {
    double relativeRmse = 0, worstRelativeRmse = 0, meanError = 0;
    int lights = 0;
    void add(const std::vector<float>& approx, const std::vector<float>& exact) {
        double se = 0, sumA = 0, sumE = 0;
        for (size_t i = 0; i < exact.size(); ++i) {
            const double d = static_cast<double>(approx[i]) - static_cast<double>(exact[i]);
            se += d * d, sumA += static_cast<double>(approx[i]),
                sumE += static_cast<double>(exact[i]);
        }
        const double mean = sumE / static_cast<double>(exact.size());
        const double rel = mean > 0 ? std::sqrt(se / static_cast<double>(exact.size())) / mean : 0;
        relativeRmse += rel, worstRelativeRmse = std::max(worstRelativeRmse, rel);
        meanError += sumE > 0 ? std::abs(sumA - sumE) / sumE : 0;
        ++lights;
    }
};

uint64_t morton(const glm::vec3& p, const glm::vec3& lo, const glm::vec3& extent) {
    uint64_t code = 0;
    uint32_t q[3];
    for (int a = 0; a < 3; ++a)
        q[a] = static_cast<uint32_t>(
            std::clamp((p[a] - lo[a]) / std::max(extent[a], 1e-12f), 0.0f, 1.0f) * 1023.0f);
    for (int bit = 9; bit >= 0; --bit)
        for (int a = 0; a < 3; ++a) code = (code << 1) | ((q[a] >> bit) & 1u);
    return code;
}

// The test lights and the exact combine of each, planar per tile like the factors.
struct TestLights {
    std::vector<std::vector<float>> weights;
    std::vector<std::vector<float>> exact;
    double exactSeconds = 0;  // all the exact combines
};

// Random point lights in the keys' bounding box, random colours.
TestLights testLights(CachePlayer& player, int lightCount) {
    const cache::CacheReader& reader = player.reader();
    const uint32_t tiles = reader.tileCount();
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (const PunctualLight& k : player.keyLights())
        lo = glm::min(lo, k.positionWorld), hi = glm::max(hi, k.positionWorld);
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<float> u01;
    TestLights lights;
    for (int l = 0; l < lightCount; ++l) {
        PunctualLight light = player.keyLights().front();
        light.type = PunctualLight::Type::Point;
        for (int a = 0; a < 3; ++a) light.positionWorld[a] = lo[a] + u01(rng) * (hi[a] - lo[a]);
        light.intensityWattsPerSr *= glm::vec3(0.5f + u01(rng), 0.5f + u01(rng), 0.5f + u01(rng));
        lights.weights.push_back(player.weights({light}));
        Stopwatch t;
        ImageRGB image = player.combine(lights.weights.back());
        lights.exactSeconds += t.seconds();
        std::vector<float> planar(size_t{tiles} * kRows, 0.0f);
        for (uint32_t tile = 0; tile < tiles; ++tile) {
            cache::TileRect r = reader.tileRect(tile);
            float* p = planar.data() + size_t{tile} * kRows;
            for (uint32_t y = 0; y < r.height; ++y)
                for (uint32_t x = 0; x < r.width; ++x)
                    for (int c = 0; c < 3; ++c)
                        p[c * cache::kPixelsPerTile + y * cache::kTileSize + x] =
                            image.at(static_cast<int>(r.x0 + x), static_cast<int>(r.y0 + y))[c];
        }
        lights.exact.push_back(std::move(planar));
    }
    return lights;
}

// What the rows compare against: the cache, its lights, its RGBE bytes.
struct Bench {
    const std::string& cachePath;
    const cache::CacheReader& reader;
    tbb::task_arena& arena;
    const TestLights& lights;
    int lightCount;
    uint64_t rgbeBytes;

    // The cache's line, the SVD's, the table's header, and the low-rank rows.
    void lowRankRows(const CandidateOptions& o) const;
    // The cluster rows.
    void clusterRows(const CandidateOptions& o) const;
};

void Bench::lowRankRows(const CandidateOptions& o) const {
    const uint32_t tiles = reader.tileCount();
    const size_t treeCount = reader.trees().size();
    const int maxRank = static_cast<int>(*std::max_element(o.ranks.begin(), o.ranks.end()));
    // --- low rank -----------------------------------------------------
    std::vector<Factors> factors(tiles);
    std::vector<std::vector<uint32_t>> tileTrees(tiles);
    Stopwatch t;
    arena.execute([&] {
        tbb::parallel_for(uint32_t{0}, tiles, [&](uint32_t tile) {
            TileMatrix m = tileMatrix(reader, tile);
            factors[tile] = randomisedSvd(m.a, maxRank, tile + 1);
            tileTrees[tile] = std::move(m.trees);
        });
    });
    const double factorSeconds = t.seconds();
    std::printf("cache %s: %u tiles, %zu trees, RGBE %.1f MiB; exact combine %.2f ms per frame\n",
                cachePath.c_str(), tiles, treeCount, static_cast<double>(rgbeBytes) / (1 << 20),
                1e3 * lights.exactSeconds / lightCount);
    std::printf("randomised SVD of every tile (rank %d + 8, one power iteration): %.2f s\n\n",
                maxRank, factorSeconds);
    std::printf(
        "| representation | size MiB | of RGBE | frame ms | rel. RMSE mean | worst | "
        "mean error |\n| --- | --- | --- | --- | --- | --- | --- |\n");
    // Plays every light with per-tile ranks `rankOf`, measuring time and error.
    auto playLowRank = [&](const std::vector<int>& rankOf, const std::string& name) {
        uint64_t values = 0;
        for (uint32_t tile = 0; tile < tiles; ++tile)
            values += static_cast<uint64_t>(rankOf[tile]) *
                      (kRows + static_cast<uint64_t>(tileTrees[tile].size()));
        ErrorStats e;
        double seconds = 0;
        for (int l = 0; l < lightCount; ++l) {
            std::vector<float> approx(size_t{tiles} * kRows, 0.0f);
            const std::vector<float>& w = lights.weights[static_cast<size_t>(l)];
            Stopwatch start;
            arena.execute([&] {
                tbb::parallel_for(uint32_t{0}, tiles, [&](uint32_t tile) {
                    const int r = rankOf[tile];
                    if (r == 0) return;
                    const Factors& f = factors[tile];
                    const auto& trees = tileTrees[tile];
                    Eigen::MatrixXf wt(static_cast<Eigen::Index>(trees.size()), 3);
                    for (size_t i = 0; i < trees.size(); ++i)
                        for (int c = 0; c < 3; ++c)
                            wt(static_cast<Eigen::Index>(i), c) = w[3 * size_t{trees[i]} + c];
                    const Eigen::MatrixXf y = f.svt.topRows(r) * wt;  // r × 3
                    Eigen::Map<Eigen::VectorXf> out(approx.data() + size_t{tile} * kRows, kRows);
                    for (int c = 0; c < 3; ++c) {
                        const auto rows = static_cast<Eigen::Index>(c) * cache::kPixelsPerTile;
                        out.segment(rows, cache::kPixelsPerTile).noalias() =
                            f.u.block(rows, 0, cache::kPixelsPerTile, r) * y.col(c);
                    }
                });
            });
            seconds += start.seconds();
            e.add(approx, lights.exact[static_cast<size_t>(l)]);
        }
        const double mib = static_cast<double>(values) * 2 / (1 << 20);
        std::printf("| %s | %.1f | 1/%.1f | %.2f | %.4f | %.4f | %.4f |\n", name.c_str(), mib,
                    static_cast<double>(rgbeBytes) / std::max(1.0, static_cast<double>(values) * 2),
                    1e3 * seconds / lightCount, e.relativeRmse / e.lights, e.worstRelativeRmse,
                    e.meanError / e.lights);
    };
    for (double r : o.ranks) {
        std::vector<int> rankOf(tiles);
        for (uint32_t tile = 0; tile < tiles; ++tile)
            rankOf[tile] =
                std::min(static_cast<int>(r), static_cast<int>(factors[tile].sigma.size()));
        playLowRank(rankOf, fmt::format("low rank, r = {:g}", r));
    }
    for (double tol : o.tolerances) {
        std::vector<int> rankOf(tiles);
        double mean = 0;
        for (uint32_t tile = 0; tile < tiles; ++tile)
            mean += rankOf[tile] = rankFor(factors[tile], tol);
        playLowRank(rankOf, fmt::format("low rank, ‖A−A_r‖_F ≤ {:g}‖A‖_F (mean r {:.1f})", tol,
                                        mean / tiles));
    }
}

void Bench::clusterRows(const CandidateOptions& o) const {
    const uint32_t tiles = reader.tileCount();
    const size_t treeCount = reader.trees().size();
    // --- clusters -----------------------------------------------------
    const auto treeRecords = reader.trees();
    glm::vec3 blo(1e30f), bhi(-1e30f);
    for (const auto& tr : treeRecords) {
        glm::vec3 x(tr.x1World[0], tr.x1World[1], tr.x1World[2]);
        blo = glm::min(blo, x), bhi = glm::max(bhi, x);
    }
    std::vector<uint32_t> order(treeCount);
    std::iota(order.begin(), order.end(), 0u);
    std::vector<uint64_t> code(treeCount);
    for (size_t i = 0; i < treeCount; ++i) {
        const auto& tr = treeRecords[i];
        glm::vec3 x(tr.x1World[0], tr.x1World[1], tr.x1World[2]);
        const uint64_t octant =
            (tr.n1World[0] > 0) | (tr.n1World[1] > 0) << 1 | (tr.n1World[2] > 0) << 2;
        code[i] = octant << 30 | morton(x, blo, bhi - blo);
    }
    std::stable_sort(order.begin(), order.end(),
                     [&](uint32_t a, uint32_t b) { return code[a] < code[b]; });
    for (double m : o.groups) {
        const size_t per = static_cast<size_t>(m);
        std::vector<uint32_t> groupOf(treeCount);
        for (size_t i = 0; i < treeCount; ++i) groupOf[order[i]] = static_cast<uint32_t>(i / per);
        const size_t groupCount = (treeCount + per - 1) / per;
        // Group images per tile (sum), and group chunk count for the size.
        uint64_t groupChunks = 0;
        std::vector<std::vector<std::pair<uint32_t, std::vector<float>>>> tileGroups(tiles);
        arena.execute([&] {
            tbb::parallel_for(uint32_t{0}, tiles, [&](uint32_t tile) {
                TileMatrix tm = tileMatrix(reader, tile);
                std::vector<std::pair<uint32_t, std::vector<float>>> g;
                std::vector<int> slot(groupCount, -1);
                for (size_t i = 0; i < tm.trees.size(); ++i) {
                    const uint32_t gi = groupOf[tm.trees[i]];
                    if (slot[gi] < 0) {
                        slot[gi] = static_cast<int>(g.size());
                        g.emplace_back(gi, std::vector<float>(kRows, 0.0f));
                    }
                    auto& img = g[static_cast<size_t>(slot[gi])].second;
                    for (int r = 0; r < kRows; ++r)
                        img[static_cast<size_t>(r)] += tm.a(r, static_cast<Eigen::Index>(i));
                }
                tileGroups[tile] = std::move(g);
            });
        });
        for (const auto& g : tileGroups) groupChunks += g.size();
        ErrorStats e;
        double seconds = 0;
        for (int l = 0; l < lightCount; ++l) {
            const std::vector<float>& w = lights.weights[static_cast<size_t>(l)];
            Stopwatch start;
            std::vector<double> gw(3 * groupCount, 0.0);
            std::vector<uint32_t> members(groupCount, 0);
            for (size_t s = 0; s < treeCount; ++s) {
                for (int c = 0; c < 3; ++c)
                    gw[3 * groupOf[s] + c] += static_cast<double>(w[3 * s + c]);
                ++members[groupOf[s]];
            }
            std::vector<float> approx(size_t{tiles} * kRows, 0.0f);
            arena.execute([&] {
                tbb::parallel_for(uint32_t{0}, tiles, [&](uint32_t tile) {
                    float* out = approx.data() + size_t{tile} * kRows;
                    for (const auto& [gi, img] : tileGroups[tile])
                        for (int c = 0; c < 3; ++c) {
                            const float wc = static_cast<float>(gw[3 * gi + c] / members[gi]);
                            for (uint32_t p = 0; p < cache::kPixelsPerTile; ++p)
                                out[c * cache::kPixelsPerTile + p] +=
                                    wc * img[c * cache::kPixelsPerTile + p];
                        }
                });
            });
            seconds += start.seconds();
            e.add(approx, lights.exact[static_cast<size_t>(l)]);
        }
        const double bytes = static_cast<double>(groupChunks) * cache::kChunkBytes;
        std::printf(
            "| clusters of %zu trees by first hit (%zu groups) | %.1f | 1/%.1f | %.2f | "
            "%.4f | %.4f | %.4f |\n",
            per, groupCount, bytes / (1 << 20),
            static_cast<double>(rgbeBytes) / std::max(1.0, bytes), 1e3 * seconds / lightCount,
            e.relativeRmse / e.lights, e.worstRelativeRmse, e.meanError / e.lights);
    }
}

}  // namespace

// "4,8,16": any number of comma-separated positive numbers.
std::vector<double> positiveList(const std::string& text, const std::string& option) {
    std::vector<double> values;
    size_t start = 0;
    while (true) {
        const size_t comma = text.find(',', start);
        values.push_back(parse::number(text.substr(start, comma - start), option));
        if (!(values.back() > 0)) throw UsageError(option, "values must be positive");
        if (comma == std::string::npos) return values;
        start = comma + 1;
    }
}

void measureCandidates(const std::string& cachePath, const CandidateOptions& o) {
    PlayerOptions po;
    po.threads = o.threads;
    po.coverageProbes = 16;
    CachePlayer player(cachePath, po);
    const cache::CacheReader& reader = player.reader();
    const TestLights lights = testLights(player, o.lights);
    uint64_t rgbeBytes = 0;
    for (uint32_t tile = 0; tile < reader.tileCount(); ++tile)
        rgbeBytes += reader.tile(tile).chunkCount() * cache::kChunkBytes;
    tbb::task_arena arena(po.threads > 0 ? po.threads : tbb::task_arena::automatic);
    const Bench bench{cachePath, reader, arena, lights, o.lights, rgbeBytes};
    bench.lowRankRows(o);
    bench.clusterRows(o);
}

}  // namespace relume::bench_compact
