// The compact part (compact.rlc, docs/cache-format.md §10): binary16
// conversions against a double reference, writer → reader round trips, and
// a named refusal for every damaged field.
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "cache_test_support.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/writer.h"

namespace relume::cache {
namespace {

using test::TempDir;

template <class T>
T loadPod(const std::vector<uint8_t>& b, uint64_t at) {
    T v;
    std::memcpy(&v, b.data() + at, sizeof v);
    return v;
}
template <class T>
void put(std::vector<uint8_t>& b, uint64_t at, T v) {
    std::memcpy(b.data() + at, &v, sizeof v);
}

// The binary16 values as doubles, from their definition: (−1)^s · 2^(e−15) · (1 + m/1024),
// subnormals 2^−14 · m/1024.
double halfValue(uint16_t h) {
    const int sign = h >> 15, e = (h >> 10) & 31, m = h & 1023;
    const double v = e == 0 ? std::ldexp(m / 1024.0, -14) : std::ldexp(1.0 + m / 1024.0, e - 15);
    return sign ? -v : v;
}

TEST(CompactHalf, EveryFiniteHalfConvertsExactlyAndBack) {
    for (uint32_t h = 0; h < 65536; ++h) {
        if (((h >> 10) & 31) == 31) continue;  // infinities and NaNs
        const float f = floatFromHalf(static_cast<uint16_t>(h));
        ASSERT_EQ(static_cast<double>(f), halfValue(static_cast<uint16_t>(h))) << h;
        ASSERT_EQ(halfFromFloat(f), h) << h;
    }
    EXPECT_TRUE(std::isinf(floatFromHalf(0x7C00)));
    EXPECT_TRUE(std::isnan(floatFromHalf(0x7E00)));
    EXPECT_EQ(halfFromFloat(std::numeric_limits<float>::infinity()), 0x7C00);
    EXPECT_EQ(halfFromFloat(-std::numeric_limits<float>::infinity()), 0xFC00);
    EXPECT_EQ(halfFromFloat(std::nanf("")) & 0x7C00, 0x7C00);
    EXPECT_NE(halfFromFloat(std::nanf("")) & 0x3FF, 0);
    EXPECT_EQ(halfFromFloat(65520.0f), 0x7C00);  // halfway to 2^16: rounds to even = infinity
    EXPECT_EQ(halfFromFloat(65519.0f), 0x7BFF);  // 65504, the largest half
}

// Random floats over the half range and beyond: the result is the nearest
// half (in double), ties to the even mantissa.
TEST(CompactHalf, RoundsToTheNearestHalfTiesToEven) {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> exponent(-27.0, 16.5);
    for (int i = 0; i < 200000; ++i) {
        const float x = static_cast<float>((rng() & 1 ? -1 : 1) * std::exp2(exponent(rng)));
        const uint16_t h = halfFromFloat(x);
        if (std::abs(x) >= 65520.0f) {
            ASSERT_EQ(h & 0x7FFF, 0x7C00) << x;
            continue;
        }
        const double xd = static_cast<double>(x);
        const double err = std::abs(halfValue(h) - xd);
        // Neighbours: one step down and up in magnitude.
        const uint16_t down = (h & 0x7FFF) ? h - 1 : h, up = h + 1;
        const double errDown = std::abs(halfValue(down) - xd);
        const double errUp = (up & 0x7C00) == 0x7C00 ? 1e30 : std::abs(halfValue(up) - xd);
        ASSERT_LE(err, errDown) << x;
        ASSERT_LE(err, errUp) << x;
        if (err == errDown && down != h) {
            ASSERT_EQ(h & 1, 0) << x;
        }
        if (err == errUp) {
            ASSERT_EQ(h & 1, 0) << x;
        }
    }
}

// A synthetic cache and a compact part of random factors for it.
struct CompactFixture {
    TempDir dir;
    std::string cache = dir / "c";
    std::vector<CompactTileFactors> tiles;

    CompactFixture() {
        test::Synthetic s;
        WriterOptions options;
        options.syncToDisk = false;
        CacheWriter writer =
            CacheWriter::create(cache, s.setup(), s.gbuffer(), s.layer(0, 0, 0), options);
        for (uint32_t tile = 0; tile < writer.tileCount(); ++tile) s.writeTile(writer, tile, 0);
        writer.commit();
        const CacheReader reader(cache);
        std::mt19937 rng(3);
        std::normal_distribution<float> gauss;
        for (uint32_t t = 0; t < reader.tileCount(); ++t) {
            CompactTileFactors f;
            for (const TileRun& run : reader.tile(t))
                f.trees.insert(f.trees.end(), run.treeIndices, run.treeIndices + run.chunkCount);
            const uint32_t rank = std::min<uint32_t>(t % 4, static_cast<uint32_t>(f.trees.size()));
            for (uint32_t j = 0; j < rank; ++j) f.sigma.push_back(10.0f / (j + 1));
            f.u.resize(size_t{rank} * kCompactRows);
            f.vt.resize(size_t{rank} * f.trees.size());
            for (float& v : f.u) v = 0.02f * gauss(rng);
            for (float& v : f.vt) v = 0.3f * gauss(rng);
            roundToHalf(f.u);
            roundToHalf(f.vt);
            tiles.push_back(std::move(f));
        }
        CompactWriter cw(cache, reader.manifest(), false);
        for (uint32_t t = 0; t < tiles.size(); ++t) cw.writeTile(t, tiles[t]);
        const CompactSummary summary = test::syntheticCompactSummary();
        cw.finish(summary);
    }
    std::string compactPath() const { return cache + "/" + kCompactFileName; }
};

TEST(Compact, RoundTripsTheFactorsExactly) {
    CompactFixture fx;
    const CacheReader reader(fx.cache);
    const CompactFile file(fx.cache, reader.manifest());
    ASSERT_EQ(file.state(), CompactState::Current);
    const CompactHeader& h = file.view().header;
    EXPECT_EQ(h.tolerance, 0.02f);
    EXPECT_EQ(h.checkFrames, 3u);
    EXPECT_EQ(h.checkWorstRelativeRmse, 0.007f);
    EXPECT_EQ(h.maxRank, 3u);
    ASSERT_EQ(file.view().tiles.size(), fx.tiles.size());
    for (uint32_t t = 0; t < fx.tiles.size(); ++t) {
        const CompactTileFactors f = file.view().decode(t);
        EXPECT_EQ(f.trees, fx.tiles[t].trees) << t;
        EXPECT_EQ(f.sigma, fx.tiles[t].sigma) << t;
        EXPECT_EQ(f.u, fx.tiles[t].u) << t;
        EXPECT_EQ(f.vt, fx.tiles[t].vt) << t;
    }
    EXPECT_EQ(file.fileBytes(), test::readBytes(fx.compactPath()).size());
}

TEST(Compact, AbsentWithoutTheFile) {
    TempDir dir;
    test::writeGoldenCache(dir / "g");
    std::remove((dir / "g/compact.rlc").c_str());
    const CacheReader reader(dir / "g");
    EXPECT_EQ(CompactFile(dir / "g", reader.manifest()).state(), CompactState::Absent);
}

// The images changed (here: the SEGS record's index checksum, as a resumed
// or grown cache has another): the part is stale, not corrupt.
TEST(Compact, StaleWhenTheImagesChanged) {
    CompactFixture fx;
    auto bytes = test::readBytes(fx.compactPath());
    const uint64_t other = loadPod<uint64_t>(bytes, offsetof(CompactHeader, imagesChecksum)) ^ 1;
    put(bytes, offsetof(CompactHeader, imagesChecksum), other);
    resealCompact(bytes);
    test::writeBytes(fx.compactPath(), bytes);
    const CacheReader reader(fx.cache);
    EXPECT_EQ(CompactFile(fx.cache, reader.manifest()).state(), CompactState::Stale);
}

// One edit, resealed unless `reseal` is false, and the message it must give.
struct BadCompact {
    const char* name;
    std::function<void(std::vector<uint8_t>&)> edit;
    const char* element;
    const char* message;
    bool reseal = true;
};

uint64_t entryAt(uint32_t tile) {
    return sizeof(CompactHeader) + uint64_t{tile} * sizeof(CompactTileEntry);
}

CompactTileEntry entry(const std::vector<uint8_t>& b, uint32_t tile) {
    return loadPod<CompactTileEntry>(b, entryAt(tile));
}

TEST(Compact, EveryDamagedFieldIsNamed) {
    CompactFixture fx;
    const auto original = test::readBytes(fx.compactPath());
    // Tile 3 has rank 3 and some columns.
    const CompactTileEntry t3 = entry(original, 3);
    ASSERT_EQ(t3.rank, 3u);
    ASSERT_GE(t3.columns, 3u);
    const std::vector<BadCompact> cases = {
        {"magic", [](auto& b) { b[3] = 'X'; }, "header", "not a relume compact part", false},
        {"short", [](auto& b) { b.resize(6); }, "header", "not a relume compact part", false},
        {"version 0", [](auto& b) { put<uint32_t>(b, 8, 0); }, "header", "formatVersion is 0",
         false},
        {"newer version", [](auto& b) { put<uint32_t>(b, 8, 2); }, "header", "newer relume", false},
        {"truncated header", [](auto& b) { b.resize(100); }, "header", "shorter than the", false},
        {"header checksum", [](auto& b) { b[60] ^= 1; }, "header", "header checksum", false},
        {"required feature", [](auto& b) { put<uint64_t>(b, 16, 4); }, "header",
         "unknown required features"},
        {"file size", [](auto& b) { b.push_back(0); }, "header", "fileSize is"},
        {"other cache", [](auto& b) { put<uint64_t>(b, offsetof(CompactHeader, cacheId), 7); },
         "header", "belongs to another cache"},
        {"encoding", [](auto& b) { put<uint32_t>(b, offsetof(CompactHeader, encoding), 1); },
         "header", "encoding is 1"},
        {"tolerance", [](auto& b) { put<float>(b, offsetof(CompactHeader, tolerance), -1.0f); },
         "header", "tolerance is -1"},
        {"residual NaN",
         [](auto& b) { put<float>(b, offsetof(CompactHeader, overallResidual), std::nanf("")); },
         "header", "overallResidual is"},
        {"reserved", [](auto& b) { put<uint64_t>(b, offsetof(CompactHeader, reserved), 1); },
         "header", "reserved is"},
        {"tile count", [](auto& b) { put<uint32_t>(b, offsetof(CompactHeader, tileCount), 5); },
         "header", "tileCount is 5"},
        {"table checksum", [](auto& b) { b[entryAt(2) + 30] ^= 1; }, "tile table",
         "tile table checksum", false},
        {"rank above columns", [&](auto& b) { put<uint32_t>(b, entryAt(3), t3.columns + 1); },
         "tile 3", "rank is"},
        {"columns above trees", [](auto& b) { put<uint32_t>(b, entryAt(3) + 4, 1000); }, "tile 3",
         "columns (trees)"},
        {"size", [](auto& b) { put<uint64_t>(b, entryAt(3) + 16, 8); }, "tile 3", "size is 8"},
        {"gap", [&](auto& b) { put<uint64_t>(b, entryAt(3) + 8, t3.offset + 8); }, "tile 3",
         "offset is"},
        {"block checksum", [&](auto& b) { b[t3.offset + 9000] ^= 0x10; }, "tile 3", "checksum is",
         false},
        {"sigma negative", [&](auto& b) { put<float>(b, t3.offset + 4, -2.0f); }, "tile 3",
         "singular value 1 is -2"},
        {"trees unordered",
         [&](auto& b) {
             const uint64_t at = t3.offset + compactTileTreesOffset(3);
             const uint32_t first = loadPod<uint32_t>(b, at);
             put<uint32_t>(b, at + 4, first);
         },
         "tile 3", "column 1 is tree"},
        {"U not finite",
         [&](auto& b) {
             put<uint16_t>(b, t3.offset + compactTileUOffset(3, t3.columns) + 2, 0x7C00);
         },
         "tile 3", "U[1] is not finite"},
        {"V not finite",
         [&](auto& b) { put<uint16_t>(b, t3.offset + compactTileVOffset(3, t3.columns), 0xFE00); },
         "tile 3", "V[0] is not finite"},
        {"trailing bytes",
         [](auto& b) {
             b.resize(b.size() + 8, 0);
             put<uint64_t>(b, offsetof(CompactHeader, fileSize), b.size());
         },
         "tile", "the last block ends at"},
    };
    for (const BadCompact& c : cases) {
        auto bytes = original;
        c.edit(bytes);
        if (c.reseal) resealCompact(bytes);
        test::writeBytes(fx.compactPath(), bytes);
        const CacheReader reader(fx.cache);
        try {
            CompactFile file(fx.cache, reader.manifest());
            ADD_FAILURE() << c.name << ": accepted";
        } catch (const CorruptCacheError& e) {
            EXPECT_NE(e.file().find(kCompactFileName), std::string::npos) << c.name;
            EXPECT_NE(e.element().find(c.element), std::string::npos) << c.name << ": " << e.what();
            EXPECT_NE(e.message().find(c.message), std::string::npos) << c.name << ": " << e.what();
        }
    }
}

TEST(Compact, AnUnfinishedWriteLeavesNothing) {
    CompactFixture fx;
    const auto before = test::readBytes(fx.compactPath());
    {
        const CacheReader reader(fx.cache);
        CompactWriter writer(fx.cache, reader.manifest(), false);
        writer.writeTile(0, fx.tiles[0]);
        EXPECT_THROW(writer.writeTile(2, fx.tiles[2]), std::invalid_argument);
        EXPECT_THROW(writer.finish({}), std::logic_error);
    }  // abandoned: the temporary goes, the old part stays
    EXPECT_FALSE(std::filesystem::exists(fx.compactPath() + ".tmp"));
    EXPECT_EQ(test::readBytes(fx.compactPath()), before);
    // A temporary left by a killed writer is one of relume's own files, and
    // the next cache writer removes it.
    test::writeBytes(fx.compactPath() + ".tmp", {1, 2, 3});
    EXPECT_EQ(classifyCacheFile("compact.rlc.tmp").kind, CacheFileKind::CompactTemporary);
    EXPECT_EQ(classifyCacheFile("compact.rlc").kind, CacheFileKind::Compact);
    { CacheWriter::open(fx.cache, WriterOptions{}); }
    EXPECT_FALSE(std::filesystem::exists(fx.compactPath() + ".tmp"));
    EXPECT_TRUE(std::filesystem::exists(fx.compactPath()));
}

// The writer checks what it writes with the reader's rules (§10.1, §10.3):
// a σ that is not finite, a U or V value beyond binary16 (which would be
// stored as infinity) or a measured field that is not finite is refused, in
// one line naming the file, the tile (or the header) and the value, and
// nothing is committed: neither the part nor its temporary.
TEST(Compact, TheWriterRefusesWhatTheReaderWouldRefuse) {
    CompactFixture fx;
    const CacheReader reader(fx.cache);
    std::filesystem::remove(fx.compactPath());
    ASSERT_GE(fx.tiles[1].rank(), 1u);
    struct Bad {
        std::function<void(CompactTileFactors&)> edit;
        const char* message;
    };
    const Bad bads[] = {
        {[](CompactTileFactors& f) { f.sigma[0] = std::numeric_limits<float>::infinity(); },
         "compact.rlc: tile 1: singular value 0 is inf, expected finite and ≥ 0; not written"},
        {[](CompactTileFactors& f) { f.sigma[0] = -1.0f; },
         "compact.rlc: tile 1: singular value 0 is -1, expected finite and ≥ 0; not written"},
        {[](CompactTileFactors& f) { f.u[5] = 70000.0f; },
         "compact.rlc: tile 1: U[5] is not finite (binary16 0x7c00); not written"},
        {[](CompactTileFactors& f) { f.vt[0] = std::nanf(""); },
         "compact.rlc: tile 1: V[0] is not finite (binary16 0x7e00); not written"}};
    for (const Bad& bad : bads) {
        CompactTileFactors f = fx.tiles[1];
        bad.edit(f);
        {
            CompactWriter writer(fx.cache, reader.manifest(), false);
            writer.writeTile(0, fx.tiles[0]);
            try {
                writer.writeTile(1, f);
                ADD_FAILURE() << bad.message << ": accepted";
            } catch (const std::range_error& e) {
                const std::string what = e.what();
                EXPECT_NE(what.find(fx.cache), std::string::npos) << what;
                EXPECT_NE(what.find(bad.message), std::string::npos) << what;
                EXPECT_EQ(what.find('\n'), std::string::npos) << what;
            }
        }
        EXPECT_FALSE(std::filesystem::exists(fx.compactPath())) << bad.message;
        EXPECT_FALSE(std::filesystem::exists(fx.compactPath() + ".tmp")) << bad.message;
    }
    {
        CompactWriter writer(fx.cache, reader.manifest(), false);
        for (uint32_t t = 0; t < fx.tiles.size(); ++t) writer.writeTile(t, fx.tiles[t]);
        CompactSummary summary;
        summary.tolerance = 0.02f;
        summary.checkWorstRelativeRmse = std::numeric_limits<float>::infinity();
        try {
            writer.finish(summary);
            ADD_FAILURE() << "an infinite checkWorstRelativeRmse was written";
        } catch (const std::range_error& e) {
            EXPECT_NE(std::string(e.what()).find("compact.rlc: header: checkWorstRelativeRmse is "
                                                 "inf, expected a finite value ≥ 0; not written"),
                      std::string::npos)
                << e.what();
        }
    }
    EXPECT_FALSE(std::filesystem::exists(fx.compactPath()));
    EXPECT_FALSE(std::filesystem::exists(fx.compactPath() + ".tmp"));
}

// Tiles encoded out of order, from several threads at once, and written in
// order make the writeTile file byte for byte; the writer refuses an encoded
// tile out of order or one encodeTile did not make, and encodeTile refuses
// what writeTile refuses.
TEST(Compact, TilesEncodedInParallelAndWrittenInOrderAreTheSameFile) {
    CompactFixture fx;
    const std::vector<uint8_t> serial = test::readBytes(fx.compactPath());
    const CacheReader reader(fx.cache);
    std::filesystem::remove(fx.compactPath());
    const CompactSummary summary = test::syntheticCompactSummary();
    {
        CompactWriter writer(fx.cache, reader.manifest(), false);
        const size_t count = fx.tiles.size();
        std::vector<EncodedCompactTile> encoded(count);
        std::vector<std::thread> threads;
        for (size_t k = 0; k < 3; ++k)
            threads.emplace_back([&, k] {
                for (size_t t = count; t-- > 0;)  // last tile first
                    if (t % 3 == k) encoded[t] = writer.encodeTile(uint32_t(t), fx.tiles[t]);
            });
        for (std::thread& t : threads) t.join();
        EXPECT_THROW(writer.writeEncodedTile(1, encoded[1]), std::invalid_argument);
        EncodedCompactTile cut = encoded[0];
        cut.bytes.resize(cut.bytes.size() + 8);
        EXPECT_THROW(writer.writeEncodedTile(0, cut), std::invalid_argument);
        for (size_t t = 0; t < count; ++t) writer.writeEncodedTile(uint32_t(t), encoded[t]);
        writer.finish(summary);
    }
    EXPECT_EQ(test::readBytes(fx.compactPath()), serial);
    CompactWriter writer(fx.cache, reader.manifest(), false);
    CompactTileFactors f = fx.tiles[1];
    ASSERT_GE(f.rank(), 1u);
    f.sigma[0] = -1.0f;
    EXPECT_THROW(writer.encodeTile(1, f), std::range_error);
    EXPECT_THROW(writer.encodeTile(uint32_t(fx.tiles.size()), fx.tiles[0]), std::invalid_argument);
}

}  // namespace
}  // namespace relume::cache
