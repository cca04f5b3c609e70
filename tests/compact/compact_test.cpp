// The compact combine (relume-compact, CachePlayer::combineCompact): the
// stored factors meet the tolerance (measured here in double), the header
// reports what was measured, frames stay close to the exact combine, the
// player uses the part by default and ignores a stale one, and refuses a
// damaged one naming its tile.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "box_cache.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/reseal.h"
#include "relume/cache_format/rgbe.h"
#include "relume/compact/compact.h"
#include "relume/core/cpu.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;

namespace {

constexpr double kTolerance = 0.02;

// The box cache (box_cache.h) at 72×40 (3 × 2 tiles, edge tiles in
// both directions): 144 trees, more than the ranks the tolerance needs.
class CompactTest : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        dir_ = new test::TempDir();
        cacheDir_ = test::buildBoxCache(*dir_, 72, 40, 11);
        PlayerOptions po;
        po.useCompact = false;
        CachePlayer player(cacheDir_, po);
        CompactBuildOptions o;
        o.tolerance = kTolerance;
        o.checkFrames = 3;
        o.syncToDisk = false;
        report_ = new CompactBuildReport(buildCompact(player, cacheDir_, o));
    }
    static void TearDownTestSuite() {
        delete report_;
        delete dir_;
        dir_ = nullptr;
    }
    static std::string compactPath() { return cacheDir_ + "/" + cache::kCompactFileName; }
    static test::TempDir* dir_;
    static std::string cacheDir_;
    static CompactBuildReport* report_;
};
test::TempDir* CompactTest::dir_ = nullptr;
std::string CompactTest::cacheDir_;
CompactBuildReport* CompactTest::report_ = nullptr;

std::vector<uint8_t> readFileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}
void writeFileBytes(const std::string& path, const std::vector<uint8_t>& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
}
template <class T>
T loadPod(const std::vector<uint8_t>& bytes, size_t at) {
    T v;
    std::memcpy(&v, bytes.data() + at, sizeof v);
    return v;
}

double relativeRmse(const ImageRGB& approx, const ImageRGB& exact, double* meanError) {
    double se = 0, sumA = 0, sumE = 0;
    for (size_t i = 0; i < exact.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            const double a = double(approx.pixels[i][c]), e = double(exact.pixels[i][c]);
            se += (a - e) * (a - e), sumA += a, sumE += e;
        }
    const double n = 3.0 * static_cast<double>(exact.pixels.size());
    *meanError = std::abs(sumA - sumE) / sumE;
    return std::sqrt(se / n) / (sumE / n);
}

// Per tile, ‖A − U diag(σ) Vᵀ‖_F ≤ tolerance · ‖A‖_F for the stored factors,
// recomputed here in double from the decoded RGBE chunks, and the header's
// worst and overall residuals are these (to float rounding).
TEST_F(CompactTest, StoredFactorsMeetTheToleranceMeasuredInDouble) {
    const cache::CacheReader reader(cacheDir_);
    const cache::CompactFile file(cacheDir_, reader.manifest());
    ASSERT_EQ(file.state(), cache::CompactState::Current);
    double worst = 0, norm2 = 0, residual2 = 0;
    uint32_t ranked = 0;
    for (uint32_t t = 0; t < reader.tileCount(); ++t) {
        const cache::CompactTileFactors f = file.view().decode(t);
        const uint32_t r = f.rank();
        const size_t n = f.trees.size();
        std::vector<float> plane(cache::kCompactRows);
        double tileNorm2 = 0, tileResidual2 = 0;
        size_t column = 0;
        for (const cache::TileRun& run : reader.tile(t))
            for (uint32_t i = 0; i < run.chunkCount; ++i) {
                cache::decodeRgbeChunk(run.chunk(i), plane.data());
                // The part lists exactly the stored trees of a tile that is not black.
                const bool listed = column < n && f.trees[column] == run.treeIndices[i];
                for (uint32_t row = 0; row < cache::kCompactRows; ++row) {
                    double approx = 0;
                    if (listed)
                        for (uint32_t j = 0; j < r; ++j)
                            approx += double(f.u[size_t{j} * cache::kCompactRows + row]) *
                                      double(f.sigma[j]) * double(f.vt[j * n + column]);
                    const double a = double(plane[row]);
                    tileNorm2 += a * a;
                    tileResidual2 += (a - approx) * (a - approx);
                }
                column += listed;
            }
        ASSERT_EQ(column, n) << "tile " << t;
        if (tileNorm2 == 0) continue;
        ranked += r > 0;
        const double residual = std::sqrt(tileResidual2 / tileNorm2);
        EXPECT_LE(residual, kTolerance * (1 + 1e-4)) << "tile " << t << " rank " << r;
        EXPECT_LT(r, n) << "tile " << t << ": no compression";
        worst = std::max(worst, residual);
        norm2 += tileNorm2, residual2 += tileResidual2;
    }
    EXPECT_GT(ranked, 0u);
    const cache::CompactHeader& h = file.view().header;
    // The header's residuals are upper bounds (compact_factor.h), from float
    // products: at or above the measured ones to 1e-3 of them, and at most
    // 1 % of the tolerance above.
    const double overall = std::sqrt(residual2 / norm2);
    EXPECT_GE(double(h.worstTileResidual), worst * (1 - 1e-3) - 1e-7);
    EXPECT_LE(double(h.worstTileResidual), worst + 1e-2 * kTolerance);
    EXPECT_GE(double(h.overallResidual), overall * (1 - 1e-3) - 1e-7);
    EXPECT_LE(double(h.overallResidual), overall + 1e-2 * kTolerance);
    EXPECT_FLOAT_EQ(h.tolerance, static_cast<float>(kTolerance));
    EXPECT_LT(report_->compactBytes, report_->rgbeBytes);
    RecordProperty("worst_tile_residual", std::to_string(worst));
    RecordProperty("compact_bytes", std::to_string(report_->compactBytes));
    RecordProperty("rgbe_bytes", std::to_string(report_->rgbeBytes));
}

// Frames for lights off the keys, against the exact combine. The tolerance
// bounds ‖A_t − Â_t‖_F per tile, not one weighted sum of its columns: a frame
// whose light weights few trees strongly can see more than the tolerance,
// while one that weights many sees the errors of its trees average out. On
// this small cache (144 trees) at 2 %, 8 lights from seed 17 measured
// 0.5–1.2 % and one 2.5 %; the bounds here (every frame within 2 × the
// tolerance, their mean within 0.6 ×, the image mean within 1/20) fail for a
// factorisation that is off by a factor 2 anywhere that matters. And the
// header's check frames are the keys' frames, played both ways here.
TEST_F(CompactTest, FramesStayWithinTheToleranceOfTheExactCombine) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    ASSERT_TRUE(player.playsCompact());
    std::mt19937 rng(17);
    std::uniform_real_distribution<float> u01;
    double worst = 0, sum = 0;
    for (int l = 0; l < 8; ++l) {
        const PunctualLight light = parseLightSpec(
            fmt::format("pos={},{},{} color={},{},1 intensity=2", 0.6 + 0.8 * double(u01(rng)),
                        1.2 + 0.5 * double(u01(rng)), 0.6 + 0.8 * double(u01(rng)),
                        0.5 + double(u01(rng)), 0.5 + double(u01(rng))));
        const std::vector<float> w = player.weights({light});
        double meanError = 0;
        const double rel =
            relativeRmse(player.combineCompact(w), player.combineExact(w), &meanError);
        EXPECT_LE(rel, 2 * kTolerance) << "light " << l;
        EXPECT_LE(meanError, kTolerance / 20) << "light " << l;
        worst = std::max(worst, rel);
        sum += rel;
    }
    EXPECT_LE(sum / 8, 0.6 * kTolerance);
    RecordProperty("worst_relative_rmse", std::to_string(worst));
    // The check frames: the first, middle and last keys (i · (keys − 1) / 2).
    const auto keys = player.keyLights();
    double checkWorst = 0, checkMean = 0;
    for (size_t key : {size_t{0}, (keys.size() - 1) / 2, keys.size() - 1}) {
        const std::vector<float> w = player.weights({keys[key]});
        double meanError = 0;
        checkWorst = std::max(
            checkWorst, relativeRmse(player.combineCompact(w), player.combineExact(w), &meanError));
        checkMean = std::max(checkMean, meanError);
    }
    const cache::CompactHeader& h = player.compactFile()->view().header;
    EXPECT_EQ(h.checkFrames, 3u);
    EXPECT_NEAR(double(h.checkWorstRelativeRmse), checkWorst, 0.02 * checkWorst);
    EXPECT_NEAR(double(h.checkWorstMeanError), checkMean, 0.05 * checkMean + 1e-6);
}

TEST_F(CompactTest, PlayerUsesItByDefaultAndTheExactCombineWhenAsked) {
    const std::vector<PunctualLight> lights = {parseLightSpec("pos=1,1.5,1 intensity=1")};
    CachePlayer compact(cacheDir_, PlayerOptions{});
    const Frame a = compact.render(lights);
    EXPECT_TRUE(a.timing.compact);
    EXPECT_EQ(a.timing.chunksRead, 0u);
    EXPECT_EQ(a.indirect.pixels, compact.combineCompact(compact.weights(lights)).pixels);
    PlayerOptions exactOptions;
    exactOptions.useCompact = false;
    CachePlayer exact(cacheDir_, exactOptions);
    EXPECT_FALSE(exact.playsCompact());
    const Frame b = exact.render(lights);
    EXPECT_FALSE(b.timing.compact);
    EXPECT_GT(b.timing.chunksRead, 0u);
    EXPECT_EQ(b.indirect.pixels, exact.combineExact(exact.weights(lights)).pixels);
    EXPECT_EQ(a.direct.pixels, b.direct.pixels);  // the direct layer is never approximated
    EXPECT_THROW(exact.combineCompact(exact.weights(lights)), std::logic_error);
}

// The scalar and F16C kernels (binary16 read in place with AVX + F16C, or
// decoded float) give the same bits: the same products summed in the same
// order, no FMA. (The FMA kernels' bounds: tests/player/compact_kernel_test.cpp.)
TEST_F(CompactTest, ScalarAndF16cKernelsGiveTheSameBits) {
    const std::vector<PunctualLight> lights = {
        parseLightSpec("pos=0.8,1.6,0.9 color=1,0.7,0.4 intensity=2"),
        parseLightSpec("pos=1.3,1.5,1.2 intensity=1 spot=0,-1,0,25,60")};
    if (!cpu::hasAvxF16c()) GTEST_SKIP() << "no AVX + F16C on this CPU";
    PlayerOptions f16c;
    f16c.compactKernel = CompactKernel::F16c;
    CachePlayer fast(cacheDir_, f16c);
    PlayerOptions scalarOptions;
    scalarOptions.forceScalarCombine = true;
    CachePlayer scalar(cacheDir_, scalarOptions);
    const std::vector<float> w = fast.weights(lights);
    EXPECT_EQ(fast.combineCompact(w).pixels, scalar.combineCompact(w).pixels);
}

// A damaged image chunk stops the build, naming the segment, tile and tree,
// whatever the player's options (relume-compact reads every chunk itself,
// CacheReader::readTile), and leaves no compact part behind.
TEST_F(CompactTest, ACorruptChunkStopsTheBuildAndLeavesNoPart) {
    const std::string copy = dir_->file("corrupt");
    std::filesystem::copy(cacheDir_, copy);
    std::filesystem::remove(copy + "/" + cache::kCompactFileName);
    uint32_t tree = 0;
    std::string segment;
    {
        const cache::CacheReader reader(copy);
        const cache::TileRun& run = *reader.tile(3).begin();
        ASSERT_GT(run.chunkCount, 0u);
        tree = run.treeIndices[0];
        segment = reader.segmentPaths().at(run.segmentPosition);
        std::vector<uint8_t> bytes = readFileBytes(segment);
        bytes.at(run.firstChunkOffset + 17) ^= 0x20;
        writeFileBytes(segment, bytes);
    }
    PlayerOptions po;
    po.useCompact = false;
    po.verifyChecksums = false;
    CachePlayer player(copy, po);
    CompactBuildOptions o;
    o.syncToDisk = false;
    try {
        buildCompact(player, copy, o);
        ADD_FAILURE() << "a corrupt chunk was compacted";
    } catch (const cache::CorruptCacheError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(segment + ": tile 3 tree " + std::to_string(tree)), std::string::npos)
            << what;
        EXPECT_NE(what.find("chunk checksum mismatch"), std::string::npos) << what;
    }
    EXPECT_FALSE(std::filesystem::exists(copy + "/" + cache::kCompactFileName));
}

// A damaged part: the player refuses the cache, naming the file and the tile.
// A stale one (the images changed since) is ignored: exact frames.
TEST_F(CompactTest, DamagedPartIsRefusedAndAStaleOneIgnored) {
    const std::string copy = dir_->file("copy");
    std::filesystem::copy(cacheDir_, copy);
    const std::string path = copy + "/" + cache::kCompactFileName;
    std::vector<uint8_t> bytes = readFileBytes(path);
    const auto entry = loadPod<cache::CompactTileEntry>(
        bytes, sizeof(cache::CompactHeader) + 4 * sizeof(cache::CompactTileEntry));
    ASSERT_GT(entry.size, 100u);
    bytes[entry.offset + entry.size - 1] ^= 0x01;  // one bit of tile 4's V
    writeFileBytes(path, bytes);
    try {
        CachePlayer player(copy, PlayerOptions{});
        ADD_FAILURE() << "a damaged compact part was accepted";
    } catch (const cache::CorruptCacheError& e) {
        EXPECT_NE(std::string(e.what()).find("compact.rlc"), std::string::npos) << e.what();
        EXPECT_EQ(e.element(), "tile 4") << e.what();
    }
    // --exact does not read it at all.
    PlayerOptions exactOptions;
    exactOptions.useCompact = false;
    EXPECT_NO_THROW(CachePlayer(copy, exactOptions));

    bytes[entry.offset + entry.size - 1] ^= 0x01;  // repaired
    bytes[offsetof(cache::CompactHeader, imagesChecksum)] ^= 0x01;
    cache::resealCompact(bytes);
    writeFileBytes(path, bytes);
    CachePlayer player(copy, PlayerOptions{});
    EXPECT_EQ(player.compactState(), cache::CompactState::Stale);
    EXPECT_FALSE(player.playsCompact());
    const std::vector<PunctualLight> lights = {parseLightSpec("pos=1,1.5,1 intensity=1")};
    EXPECT_EQ(player.render(lights).indirect.pixels,
              player.combineExact(player.weights(lights)).pixels);
}

// Extreme but valid pixels: one chunk pixel of a box cache set to RGBE (255,
// 255, 255, E), every checksum resealed, so that the cache still verifies and
// plays. At E = 200 (4.7e21), 230 (5e30) and 255 (1.7e38, the largest value
// RGBE has) the float factorisation's squares would overflow (from 2^64),
// giving a negative σ or a non-finite U; E = 190 is the control below that.
// The tile is scaled by a power of two before it is factored and the scale
// goes back into σ, so relume-compact builds a part for each of them
// (no refusal is expected: the factors of one such pixel stay far inside
// binary32 and binary16), the part verifies, and its frames have no
// non-finite pixel and match the exact combine: each tile's stored factors
// within the tolerance of its images (in double), the frames within the
// bounds FramesStayWithinTheToleranceOfTheExactCombine uses, against the
// exact combine computed here in double and against the player's own where
// that is finite (not at E = 255, below), and every tile without the pixel
// bit for bit what the unedited cache's part plays there. (A tile whose σ
// would leave binary32 is refused by the writer instead, in one line and
// leaving nothing: Compact.TheWriterRefusesWhatTheReaderWouldRefuse.)
// `everyChunk`: the pixel of every chunk of tile 0's first run, not only its first.
void setChunkPixel(const std::string& cacheDir, uint32_t pixel, const uint8_t rgbe[4],
                   bool everyChunk = false) {
    uint64_t chunkOffset = 0, chunk = 0;
    uint32_t segmentPosition = 0, chunks = 1;
    std::string segmentPath;
    {
        const cache::CacheReader reader(cacheDir);
        const cache::TileRun& run = *reader.tile(0).begin();
        chunkOffset = run.firstChunkOffset;
        chunk = (run.firstChunkOffset - cache::kSegmentHeaderBytes) / cache::kChunkBytes;
        segmentPosition = run.segmentPosition;
        segmentPath = reader.segmentPaths()[run.segmentPosition];
        if (everyChunk) chunks = run.chunkCount;
    }
    std::vector<uint8_t> segment = readFileBytes(segmentPath);
    for (uint32_t i = 0; i < chunks; ++i) {
        std::memcpy(&segment[chunkOffset + uint64_t{i} * cache::kChunkBytes + 4 * uint64_t{pixel}],
                    rgbe, 4);
        ASSERT_TRUE(cache::resealChunk(segment, chunk + i));
    }
    const uint64_t indexChecksum = cache::resealSegment(segment);
    writeFileBytes(segmentPath, segment);
    const std::string manifestPath = cacheDir + "/manifest.rlm";
    std::vector<uint8_t> manifest = readFileBytes(manifestPath);
    const cache::ManifestView view =
        cache::parseManifest(manifest.data(), manifest.size(), manifestPath);
    const size_t record = static_cast<size_t>(
        reinterpret_cast<const uint8_t*>(&view.segments[segmentPosition]) - manifest.data());
    std::memcpy(&manifest[record + offsetof(cache::SegmentRecord, indexChecksum)], &indexChecksum,
                8);
    cache::resealManifest(manifest);
    writeFileBytes(manifestPath, manifest);
}

// ‖A_t − U diag(σ) Vᵀ‖_F / ‖A_t‖_F of the stored factors of tile `t`, in double.
double storedTileResidual(const cache::CacheReader& reader, const cache::CompactFile& file,
                          uint32_t t) {
    const cache::CompactTileFactors f = file.view().decode(t);
    const size_t n = f.trees.size();
    std::vector<float> plane(cache::kCompactRows);
    double norm2 = 0, residual2 = 0;
    size_t column = 0;
    for (const cache::TileRun& run : reader.tile(t))
        for (uint32_t i = 0; i < run.chunkCount; ++i, ++column) {
            cache::decodeRgbeChunk(run.chunk(i), plane.data());
            for (uint32_t row = 0; row < cache::kCompactRows; ++row) {
                double approx = 0;
                for (uint32_t j = 0; j < f.rank(); ++j)
                    approx += double(f.u[size_t{j} * cache::kCompactRows + row]) *
                              double(f.sigma[j]) * double(f.vt[j * n + column]);
                const double a = double(plane[row]);
                norm2 += a * a;
                residual2 += (a - approx) * (a - approx);
            }
        }
    return norm2 > 0 ? std::sqrt(residual2 / norm2) : 0.0;
}

// Σ_i w_i · image_i in double, rounded to float once, for a cache whose
// width is a multiple of the tile size.
ImageRGB exactInDouble(const cache::CacheReader& reader, const std::vector<float>& w) {
    const int width = static_cast<int>(reader.info().width);
    ImageRGB out(width, static_cast<int>(reader.info().height));
    std::vector<float> plane(cache::kCompactRows);
    for (uint32_t t = 0; t < reader.tileCount(); ++t) {
        const cache::TileRect rect = reader.tileRect(t);
        std::vector<double> sum(cache::kCompactRows, 0.0);
        for (const cache::TileRun& run : reader.tile(t))
            for (uint32_t i = 0; i < run.chunkCount; ++i) {
                cache::decodeRgbeChunk(run.chunk(i), plane.data());
                for (uint32_t row = 0; row < cache::kCompactRows; ++row)
                    sum[row] +=
                        double(w[3 * size_t{run.treeIndices[i]} + row / cache::kPixelsPerTile]) *
                        double(plane[row]);
            }
        for (uint32_t y = 0; y < rect.height; ++y)
            for (uint32_t x = 0; x < rect.width; ++x)
                for (uint32_t c = 0; c < 3; ++c)
                    out.pixels[size_t{rect.y0 + y} * size_t(width) + rect.x0 + x][int(c)] =
                        static_cast<float>(
                            sum[c * cache::kPixelsPerTile + y * cache::kTileSize + x]);
    }
    return out;
}

// The same pixel at RGBE's largest value (1.7e38) in every tree's image of
// tile 0: the first sketch, summed from the unscaled columns while they are
// decoded, overflows there (each sketch column adds a dozen of them), and
// the factoring then sketches the scaled tile itself: the part is built,
// within the tolerance on every tile, and verifies.
TEST(CompactExtreme, ATileWhoseFirstSketchOverflowsIsSketchedAfterScaling) {
    test::TempDir dir;
    const std::string cacheDir = test::buildBoxCache(dir, 64, 32, 5);  // 2 tiles
    const uint8_t rgbe[4] = {255, 255, 255, 255};
    setChunkPixel(cacheDir, 32 * 9 + 13, rgbe, true);
    ASSERT_NO_THROW(cache::CacheReader(cacheDir).verifyAll());
    ASSERT_GE((*cache::CacheReader(cacheDir).tile(0).begin()).chunkCount, 32u);
    CompactBuildOptions o;
    o.tolerance = kTolerance;
    o.checkFrames = 0;
    o.syncToDisk = false;
    PlayerOptions exactOptions;
    exactOptions.useCompact = false;
    {
        CachePlayer player(cacheDir, exactOptions);
        const CompactBuildReport report = buildCompact(player, cacheDir, o);
        EXPECT_LE(report.worstTileResidual, kTolerance);
    }
    const cache::CacheReader reader(cacheDir);
    const cache::CompactFile file(cacheDir, reader.manifest());
    ASSERT_EQ(file.state(), cache::CompactState::Current);
    for (uint32_t t = 0; t < reader.tileCount(); ++t)
        EXPECT_LE(storedTileResidual(reader, file, t), kTolerance * (1 + 1e-4)) << "tile " << t;
}

TEST(CompactExtreme, AnExtremeButValidPixelGivesAPartThatVerifiesAndPlays) {
    test::TempDir dir;
    const std::string original = test::buildBoxCache(dir, 64, 32, 5);  // 2 tiles
    CompactBuildOptions o;
    o.tolerance = kTolerance;
    o.checkFrames = 2;
    o.syncToDisk = false;
    PlayerOptions exactOptions;
    exactOptions.useCompact = false;
    exactOptions.threads = 2;
    {
        CachePlayer player(original, exactOptions);
        buildCompact(player, original, o);
    }
    CachePlayer unedited(original, PlayerOptions{});
    const uint32_t pixel = 32 * 9 + 13;  // (13, 9) in tile 0
    for (const uint8_t exponent : {uint8_t{190}, uint8_t{200}, uint8_t{230}, uint8_t{255}}) {
        SCOPED_TRACE(fmt::format("exponent {}", exponent));
        const std::string copy = dir.file(fmt::format("e{}", exponent));
        std::filesystem::copy(original, copy);
        std::filesystem::remove(copy + "/" + cache::kCompactFileName);
        const uint8_t rgbe[4] = {255, 255, 255, exponent};
        setChunkPixel(copy, pixel, rgbe);
        ASSERT_NO_THROW(cache::CacheReader(copy).verifyAll());
        {
            CachePlayer player(copy, exactOptions);
            const CompactBuildReport report = buildCompact(player, copy, o);
            EXPECT_LE(report.worstTileResidual, kTolerance);
        }
        const cache::CacheReader reader(copy);
        const cache::CompactFile file(copy, reader.manifest());  // what verify checks
        ASSERT_EQ(file.state(), cache::CompactState::Current);
        for (uint32_t t = 0; t < reader.tileCount(); ++t)
            EXPECT_LE(storedTileResidual(reader, file, t), kTolerance * (1 + 1e-4)) << "tile " << t;

        CachePlayer player(copy, PlayerOptions{});
        ASSERT_TRUE(player.playsCompact());
        const std::vector<PunctualLight> keys = player.keyLights();
        for (size_t k = 0; k < keys.size(); k += 3) {
            const std::vector<PunctualLight> lights = {keys[k]};
            const Frame frame = player.render(lights);  // refuses a non-finite pixel
            EXPECT_TRUE(frame.timing.compact);
            const std::vector<float> w = player.weights(lights);
            // The exact combine in double from the decoded chunks, and the
            // player's own (float) where it is finite: its kernel forms
            // (m + 0.5) · 2^(E − 128) before the weight, which overflows for
            // E ≥ 248 whatever the weight, so at E = 255 it refuses the cache
            // ("overflow once weighted") and only the double one is compared.
            const ImageRGB reference = exactInDouble(player.reader(), w);
            const ImageRGB exact = player.combineExact(w);
            const bool exactFinite =
                std::all_of(exact.pixels.begin(), exact.pixels.end(), [](const glm::vec3& p) {
                    return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
                });
            EXPECT_EQ(exactFinite, exponent < 248) << "key " << k;
            for (const ImageRGB* against : {&reference, &exact}) {
                if (against == &exact && !exactFinite) continue;
                double meanError = 0;
                EXPECT_LE(relativeRmse(frame.indirect, *against, &meanError), 2 * kTolerance)
                    << "key " << k;
                EXPECT_LE(meanError, kTolerance / 20) << "key " << k;
            }
            const ImageRGB before = unedited.combineCompact(unedited.weights(lights));
            for (size_t i = 0; i < exact.pixels.size(); ++i) {
                const glm::vec3 p = frame.indirect.pixels[i];
                ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) << i;
                if (i % 64 >= 32) {
                    ASSERT_EQ(p, before.pixels[i]) << "pixel " << i << " of tile 1";
                }
            }
        }
    }
}

// Without a compact part the player is what it was: the exact combine.
TEST_F(CompactTest, WithoutAPartThePlayerPlaysExactly) {
    const std::string copy = dir_->file("bare");
    std::filesystem::copy(cacheDir_, copy);
    std::filesystem::remove(copy + "/" + cache::kCompactFileName);
    CachePlayer player(copy, PlayerOptions{});
    EXPECT_EQ(player.compactState(), cache::CompactState::Absent);
    EXPECT_FALSE(player.playsCompact());
    const std::vector<PunctualLight> lights = {parseLightSpec("pos=1,1.5,1 intensity=1")};
    const Frame f = player.render(lights);
    EXPECT_FALSE(f.timing.compact);
    EXPECT_EQ(f.indirect.pixels, player.combineExact(player.weights(lights)).pixels);
}

// The same options give the same bytes (the sketches are seeded per tile,
// and tiles are written in order whatever the threads).
TEST_F(CompactTest, RebuildingGivesTheSameBytes) {
    const std::vector<uint8_t> before = readFileBytes(compactPath());
    PlayerOptions po;
    po.useCompact = false;
    po.threads = 1;
    CachePlayer player(cacheDir_, po);
    CompactBuildOptions o;
    o.tolerance = kTolerance;
    o.checkFrames = 3;
    o.syncToDisk = false;
    buildCompact(player, cacheDir_, o);
    EXPECT_EQ(readFileBytes(compactPath()), before);
}

}  // namespace
