// cache::verify on the golden cache and on corrupt copies of it: every
// problem one line naming the file and the byte offset, every mismatching
// chunk listed, notes that do not make a cache damaged.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "cache_test_support.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/verify.h"

namespace relume::cache {
namespace {

using test::TempDir;

bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

// A private copy of the golden cache whose bytes a test edits.
class Verify : public ::testing::Test {
  protected:
    void SetUp() override {
        path = dir / "c";
        test::copyDirectory(test::goldenDirectory(), path);
    }
    std::string file(const char* name) const { return path + "/" + name; }
    void flipByte(const std::string& name, uint64_t offset) const {
        std::vector<uint8_t> bytes = test::readBytes(name);
        ASSERT_LT(offset, bytes.size());
        bytes[offset] ^= 0x5a;
        test::writeBytes(name, bytes);
    }
    // Every stored chunk: its tile, tree and byte offset in its segment.
    struct Chunk {
        uint32_t tile, tree;
        uint64_t offset;
    };
    std::vector<Chunk> chunks() const {
        const CacheReader reader(path);
        std::vector<Chunk> all;
        for (uint32_t t = 0; t < reader.tileCount(); ++t)
            for (const TileRun& run : reader.tile(t))
                for (uint32_t i = 0; i < run.chunkCount; ++i)
                    all.push_back({t, run.treeIndices[i], run.firstChunkOffset + i * kChunkBytes});
        return all;
    }

    TempDir dir;
    std::string path;
};

TEST_F(Verify, TheGoldenCacheIsIntact) {
    const VerifyReport report = verify(test::goldenDirectory());
    EXPECT_TRUE(report.intact()) << report.problems.front();
    EXPECT_TRUE(report.complete);
    EXPECT_TRUE(report.notes.empty()) << report.notes.front();
    EXPECT_EQ(report.chunksChecked, chunks().size());
    const uint64_t compactBytes = test::readBytes(file("compact.rlc")).size();
    EXPECT_EQ(report.bytesChecked, chunks().size() * kChunkBytes + compactBytes);
}

TEST_F(Verify, ACorruptChunkIsAProblemNamingTheSegmentTileTreeAndOffset) {
    const Chunk c = chunks().at(0);
    flipByte(file("segment-000000.rlb"), c.offset + 100);
    const VerifyReport report = verify(path);
    ASSERT_EQ(report.problems.size(), 1u);
    const std::string& p = report.problems[0];
    EXPECT_EQ(p.rfind(file("segment-000000.rlb") + ": tile " + std::to_string(c.tile) + " tree " +
                          std::to_string(c.tree) + " (byte " + std::to_string(c.offset) +
                          "): chunk checksum mismatch: expected ",
                      0),
              0u)
        << p;
    // Plain hex, as relume-inspect verify prints it (docs/inspect.md).
    EXPECT_FALSE(contains(p, "0x")) << p;
    EXPECT_TRUE(contains(p, ", found ")) << p;
    EXPECT_TRUE(report.complete);
}

TEST_F(Verify, EveryCorruptChunkIsListed) {
    const std::vector<Chunk> all = chunks();
    ASSERT_GE(all.size(), 2u);
    for (const Chunk& c : all) flipByte(file("segment-000000.rlb"), c.offset + 7);
    const VerifyReport report = verify(path);
    ASSERT_EQ(report.problems.size(), all.size());
    for (size_t i = 0; i < all.size(); ++i)
        EXPECT_TRUE(contains(report.problems[i], "(byte " + std::to_string(all[i].offset) + ")"))
            << report.problems[i];
    EXPECT_EQ(report.chunksChecked, all.size());
}

TEST_F(Verify, ACorruptManifestIsTheOnlyProblem) {
    // A byte in a section: its checksum fails, and nothing after it can be trusted.
    flipByte(file("manifest.rlm"),
             test::sectionOf(test::readBytes(file("manifest.rlm")), kSectionTrees).offset + 8);
    const VerifyReport report = verify(path);
    ASSERT_EQ(report.problems.size(), 1u);
    EXPECT_EQ(report.problems[0].rfind(file("manifest.rlm"), 0), 0u) << report.problems[0];
    EXPECT_TRUE(contains(report.problems[0], "TREE")) << report.problems[0];
    EXPECT_TRUE(contains(report.problems[0], "(byte ")) << report.problems[0];
    EXPECT_EQ(report.chunksChecked, 0u);
}

TEST_F(Verify, ACorruptSegmentHeaderIsTheOnlyProblem) {
    flipByte(file("segment-000000.rlb"), 20);
    const VerifyReport report = verify(path);
    ASSERT_EQ(report.problems.size(), 1u);
    EXPECT_EQ(report.problems[0].rfind(file("segment-000000.rlb"), 0), 0u) << report.problems[0];
}

TEST_F(Verify, ACorruptCompactPartIsAProblemNamingIt) {
    const uint64_t size = test::readBytes(file("compact.rlc")).size();
    flipByte(file("compact.rlc"), size - 1);
    const VerifyReport report = verify(path);
    ASSERT_EQ(report.problems.size(), 1u);
    EXPECT_EQ(report.problems[0].rfind(file("compact.rlc"), 0), 0u) << report.problems[0];
}

TEST_F(Verify, LeftoversOfAnInterruptedWriterAreNotesNotDamage) {
    std::ofstream(file("segment-000009.rlb")) << "x";
    std::ofstream(file("manifest.rlm.tmp")) << "x";
    std::ofstream(file(".lock")) << "123\n";  // a writer's stale lock: not noted
    std::ofstream(file("notes.tmp")) << "x";  // not relume's: not noted
    const VerifyReport report = verify(path);
    EXPECT_TRUE(report.intact());
    ASSERT_EQ(report.notes.size(), 2u);
    for (const std::string& n : report.notes)
        EXPECT_TRUE(contains(n, "is not part of the cache")) << n;
}

// CacheReader::readTile: the runs of tile() with the chunks' bytes copied,
// checked whatever the reader's options say, and a segment that is not the
// mapped file any more refused by name.
TEST_F(Verify, ReadTileCopiesTheChunksTheMappingHolds) {
    const CacheReader reader(path);
    std::vector<uint8_t> bytes;
    uint64_t chunksRead = 0;
    for (uint32_t t = 0; t < reader.tileCount(); ++t) {
        const std::vector<TileRun> copied = reader.readTile(t, bytes);
        const TileView mapped = reader.tile(t);
        ASSERT_EQ(copied.size(), mapped.runCount);
        uint64_t at = 0;
        for (size_t r = 0; r < copied.size(); ++r) {
            const TileRun& a = copied[r];
            const TileRun& b = mapped.runs[r];
            EXPECT_EQ(a.treeIndices, b.treeIndices);
            EXPECT_EQ(a.chunkCount, b.chunkCount);
            EXPECT_EQ(a.firstChunkOffset, b.firstChunkOffset);
            EXPECT_EQ(a.chunks, bytes.data() + at);
            EXPECT_EQ(std::memcmp(a.chunks, b.chunks, uint64_t{a.chunkCount} * kChunkBytes), 0);
            at += uint64_t{a.chunkCount} * kChunkBytes;
            chunksRead += a.chunkCount;
        }
        EXPECT_EQ(bytes.size(), at);
    }
    EXPECT_EQ(chunksRead, chunks().size());
    EXPECT_THROW(reader.readTile(reader.tileCount(), bytes), std::out_of_range);
}

TEST_F(Verify, ReadTileRefusesACorruptChunkWithoutVerifyingReaders) {
    const Chunk c = chunks().at(0);
    flipByte(file("segment-000000.rlb"), c.offset + 100);
    ReaderOptions o;
    o.verifyChecksums = false;
    const CacheReader reader(path, o);
    std::vector<uint8_t> bytes;
    try {
        reader.readTile(c.tile, bytes);
        FAIL() << "no error";
    } catch (const CorruptCacheError& e) {
        const std::string what = e.what();
        EXPECT_TRUE(contains(what, file("segment-000000.rlb") + ": tile " + std::to_string(c.tile) +
                                       " tree " + std::to_string(c.tree)))
            << what;
        EXPECT_TRUE(contains(what, "chunk checksum mismatch")) << what;
    }
}

TEST_F(Verify, ReadTileRefusesASegmentReplacedSinceTheCacheWasOpened) {
    const Chunk c = chunks().at(0);
    const CacheReader reader(path);
    // The same bytes under the same name, another file: what a tool that
    // rewrites segments and renames them in leaves.
    const std::string segment = file("segment-000000.rlb");
    const std::vector<uint8_t> same = test::readBytes(segment);
    ASSERT_EQ(std::remove(segment.c_str()), 0);
    std::vector<uint8_t> bytes;
    try {
        reader.readTile(c.tile, bytes);
        FAIL() << "no error for a removed segment";
    } catch (const CacheIoError& e) {
        EXPECT_TRUE(contains(e.what(), segment + ": tile " + std::to_string(c.tile)));
        EXPECT_TRUE(contains(e.what(), "the segment was removed since the cache was opened"))
            << e.what();
    }
    test::writeBytes(segment, same);
    try {
        reader.readTile(c.tile, bytes);
        FAIL() << "no error for a replaced segment";
    } catch (const CacheIoError& e) {
        EXPECT_TRUE(contains(e.what(), "the segment was replaced since the cache was opened"))
            << e.what();
    }
}

TEST(VerifyErrors, NoCacheThereIsAnErrorNotAVerdict) {
    TempDir dir;
    EXPECT_THROW(verify(dir.path()), NotACacheError);
}

}  // namespace
}  // namespace relume::cache
