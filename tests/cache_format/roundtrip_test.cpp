// Writer → reader round trips: random trees × tiles across several segments,
// appending a layer, resuming after a crash, and determinism.
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <set>

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cache_test_support.h"
#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/writer.h"

namespace relume::cache {
namespace {

using test::Synthetic;
using test::TempDir;

WriterOptions smallSegments() {
    WriterOptions options;
    options.maxSegmentBytes = 64 * 1024;  // a few tiles per segment
    options.syncToDisk = false;
    return options;
}

// Every tile of the layer that starts at `firstTree` reads back exactly what
// Synthetic wrote: the present trees, in order, with identical bytes.
void expectLayerReadsBack(const CacheReader& reader, const Synthetic& synthetic,
                          uint32_t layerIndex) {
    const uint32_t firstTree = reader.layers()[layerIndex].firstTree;
    for (uint32_t tile = 0; tile < reader.tileCount(); ++tile) {
        const TileView view = reader.tile(tile);
        const TileRun* run = nullptr;
        for (const TileRun& r : view) {
            if (r.layerIndex == layerIndex) run = &r;
        }
        ASSERT_NE(run, nullptr) << "tile " << tile;
        std::vector<uint32_t> expected;
        for (uint32_t t = firstTree; t < firstTree + synthetic.treeCount; ++t) {
            if (synthetic.present(t, tile)) expected.push_back(t);
        }
        ASSERT_EQ(std::vector<uint32_t>(run->treeIndices, run->treeIndices + run->chunkCount),
                  expected)
            << "tile " << tile;
        for (uint32_t i = 0; i < run->chunkCount; ++i) {
            const auto chunk = synthetic.chunk(expected[i], tile);
            ASSERT_EQ(std::memcmp(run->chunk(i), chunk.data(), kChunkBytes), 0)
                << "tile " << tile << " tree " << expected[i];
            ASSERT_EQ(reinterpret_cast<uintptr_t>(run->chunk(i)) % 4096, 0u);
        }
    }
}

void buildSynthetic(const std::string& dir, const Synthetic& s, const WriterOptions& options) {
    CacheWriter writer =
        CacheWriter::create(dir, s.setup(), s.gbuffer(), s.layer(0, 0, 0), options);
    for (uint32_t tile = 0; tile < writer.tileCount(); ++tile) s.writeTile(writer, tile, 0);
    writer.commit();
}

std::vector<std::string> segmentFiles(const std::string& dir) {
    std::set<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        const std::string name = e.path().filename().string();
        if (name.rfind(kSegmentFilePrefix, 0) == 0) names.insert(name);
    }
    return {names.begin(), names.end()};
}

TEST(RoundTrip, RandomTreesAndTilesAcrossSegmentsReadBackBitIdentical) {
    TempDir dir;
    const Synthetic s;
    buildSynthetic(dir / "c", s, smallSegments());
    const CacheReader reader(dir / "c");
    EXPECT_GE(reader.manifest().segments.size(), 3u);
    EXPECT_EQ(reader.tileCount(), 4u * 3u);
    EXPECT_TRUE(reader.isComplete());
    expectLayerReadsBack(reader, s, 0);

    // Metadata comes back as written.
    const LayerSetup layer = s.layer(0, 0, 0);
    ASSERT_EQ(reader.keys().size(), layer.keys.size());
    EXPECT_EQ(
        std::memcmp(reader.keys().data(), layer.keys.data(), layer.keys.size() * sizeof(KeyRecord)),
        0);
    ASSERT_EQ(reader.trees().size(), layer.trees.size());
    EXPECT_EQ(std::memcmp(reader.trees().data(), layer.trees.data(),
                          layer.trees.size() * sizeof(TreeRecord)),
              0);
    const auto gbuffer = s.gbuffer();
    ASSERT_EQ(reader.gbuffer().size(), gbuffer.size());
    EXPECT_EQ(std::memcmp(reader.gbuffer().data(), gbuffer.data(),
                          gbuffer.size() * sizeof(GBufferSample)),
              0);
    EXPECT_EQ(reader.manifest().layerSettings(0), layer.settings);
    EXPECT_EQ(reader.info().width, 100u);
    EXPECT_EQ(reader.info().samplesPerPixel, 2u);
    EXPECT_EQ(reader.camera().yfovRad, 0.7f);
    EXPECT_EQ(reader.tileRect(3).width, 4u);  // 100 = 3 × 32 + 4
    EXPECT_EQ(reader.tileRect(11).height, 6u);
    EXPECT_NO_THROW(reader.verifyAll());
    // Kernel hints change nothing that is read; a released tile reads back the same.
    for (uint32_t tile = 0; tile < reader.tileCount(); ++tile) {
        reader.prefetchTile(tile);
        reader.releaseTile(tile);
    }
    expectLayerReadsBack(reader, s, 0);
    EXPECT_THROW(reader.tile(reader.tileCount()), std::out_of_range);
    EXPECT_EQ(reader.segmentPaths().size(), reader.manifest().segments.size());
}

TEST(RoundTrip, BlackChunksAreNotStored) {
    TempDir dir;
    Synthetic s;
    s.width = 32;
    s.height = 32;
    s.treeCount = 3;
    s.keyCount = 1;
    CacheWriter writer =
        CacheWriter::create(dir / "c", s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments());
    std::vector<uint8_t> chunks(3 * kChunkBytes, 0);
    chunks[kChunkBytes + 7] = 130;  // tree 1: one exponent byte set
    const uint32_t trees[3] = {0, 1, 2};
    writer.writeTile(0, trees, chunks.data(), 3);
    writer.commit();
    const CacheReader reader(dir / "c");
    const TileView view = reader.tile(0);
    ASSERT_EQ(view.runCount, 1u);
    ASSERT_EQ(view.runs[0].chunkCount, 1u);
    EXPECT_EQ(view.runs[0].treeIndices[0], 1u);
}

TEST(RoundTrip, SameInputsGiveIdenticalBytes) {
    TempDir dir;
    const Synthetic s;
    buildSynthetic(dir / "a", s, smallSegments());
    buildSynthetic(dir / "b", s, smallSegments());
    const auto names = segmentFiles(dir / "a");
    ASSERT_EQ(names, segmentFiles(dir / "b"));
    for (const std::string& name : names) {
        EXPECT_EQ(test::readBytes(dir / ("a/" + name)), test::readBytes(dir / ("b/" + name)))
            << name;
    }
    EXPECT_EQ(test::readBytes(dir / "a/manifest.rlm"), test::readBytes(dir / "b/manifest.rlm"));
}

TEST(RoundTrip, AppendingALayerLeavesEarlierSegmentsUntouched) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic first;
    buildSynthetic(c, first, smallSegments());
    const auto before = segmentFiles(c);
    std::vector<uint64_t> checksums;
    for (const auto& name : before) checksums.push_back(test::fileChecksum(c + "/" + name));

    Synthetic second;
    second.seed = 2;
    second.treeCount = 25;
    second.keyCount = 2;
    {
        CacheWriter writer = CacheWriter::open(c, smallSegments());
        EXPECT_TRUE(writer.layerComplete());
        std::vector<double> updated(first.treeCount);
        for (uint32_t t = 0; t < first.treeCount; ++t) updated[t] = 10.0 + t;
        writer.beginLayer(second.layer(first.keyCount, first.treeCount, first.keyCount), updated);
        EXPECT_EQ(writer.layerIndex(), 1u);
        EXPECT_FALSE(writer.layerComplete());
        for (uint32_t tile = 0; tile < writer.tileCount(); ++tile) {
            second.writeTile(writer, tile, first.treeCount);
        }
        writer.commit();
    }
    const auto after = segmentFiles(c);
    ASSERT_GT(after.size(), before.size());
    for (size_t i = 0; i < before.size(); ++i) {
        EXPECT_EQ(after[i], before[i]);
        EXPECT_EQ(test::fileChecksum(c + "/" + before[i]), checksums[i]) << before[i];
    }
    const CacheReader reader(c);
    ASSERT_EQ(reader.layers().size(), 2u);
    EXPECT_TRUE(reader.isComplete());
    EXPECT_EQ(reader.keys().size(), first.keyCount + second.keyCount);
    ASSERT_EQ(reader.trees().size(), first.treeCount + second.treeCount);
    EXPECT_EQ(reader.trees()[3].denominator, 13.0);
    EXPECT_EQ(reader.trees()[first.treeCount].denominator, 0.25 + first.treeCount);
    EXPECT_EQ(reader.manifest().layerSettings(1), second.layer(0, 0, 0).settings);
    expectLayerReadsBack(reader, first, 0);
    expectLayerReadsBack(reader, second, 1);
    EXPECT_EQ(reader.tile(0).runCount, 2u);
}

// Shard `shard` of two of one build (layers `first` and `second`), built as
// relume-precompute --shard writes one: both layers' records, its own layer's
// tiles (all, or half when !finish), segments numbered shard, shard + 2, ...
void buildTwoLayerShard(const std::string& path, const Synthetic& first, const Synthetic& second,
                        uint32_t shard, bool finish) {
    WriterOptions options = smallSegments();
    options.segmentNumberFirst = shard;
    options.segmentNumberStride = 2;
    options.layerToWrite = shard;
    std::vector<LayerSetup> layers;
    layers.push_back(first.layer(0, 0, 0));
    layers.push_back(second.layer(first.keyCount, first.treeCount, first.keyCount));
    CacheWriter writer =
        CacheWriter::create(path, first.setup(), first.gbuffer(), std::move(layers), options);
    EXPECT_EQ(writer.layerIndex(), shard);
    const Synthetic& mine = shard == 0 ? first : second;
    const uint32_t tiles = finish ? writer.tileCount() : writer.tileCount() / 2;
    for (uint32_t tile = 0; tile < tiles; ++tile)
        mine.writeTile(writer, tile, shard == 0 ? 0 : first.treeCount);
    writer.commit();
}

// Two shards of one build, each holding both layers' records and writing its
// own layer (segments numbered 0, 2, 4... and 1, 3, 5...), merge into a cache
// that reads back both layers, with the segment-number feature bit set; the
// merge links the files (the shards stay intact) and refuses the shards in
// the wrong order, a shard twice and an unfinished shard.
TEST(RoundTrip, ShardsMergeIntoOneCacheOfTheirLayers) {
    TempDir dir;
    const Synthetic first;
    Synthetic second;
    second.seed = 2;
    second.treeCount = 25;
    second.keyCount = 2;
    auto buildShard = [&](const std::string& path, uint32_t shard, bool finish) {
        buildTwoLayerShard(path, first, second, shard, finish);
    };
    const std::string a = dir / "a", b = dir / "b", half = dir / "half", merged = dir / "m";
    buildShard(a, 0, true);
    buildShard(b, 1, true);
    buildShard(half, 1, false);
    for (const std::string& name : segmentFiles(b)) {
        const uint32_t number = classifyCacheFile(name).segmentIndex;
        EXPECT_EQ(number % 2, 1u) << name;
    }
    EXPECT_FALSE(CacheReader(a).isComplete());  // a shard alone is not a cache to play
    EXPECT_THROW(CacheWriter::mergeShards({b, a}, dir / "x"), ShardMismatchError);
    EXPECT_THROW(CacheWriter::mergeShards({a, a}, dir / "x"), ShardMismatchError);
    EXPECT_THROW(CacheWriter::mergeShards({a, half}, dir / "x"), ShardMismatchError);
    EXPECT_FALSE(std::filesystem::exists(dir / "x"));
    const auto checksumB = test::fileChecksum(b + "/" + segmentFiles(b).front());
    const MergeReport report = CacheWriter::mergeShards({a, b}, merged, {false, false, {}});
    EXPECT_EQ(report.shards, 2u);
    EXPECT_EQ(report.segments, segmentFiles(a).size() + segmentFiles(b).size());
    const CacheReader reader(merged);
    EXPECT_TRUE(reader.isComplete());
    EXPECT_NE(reader.manifest().header.requiredFeatures & kFeatureSegmentNumbers, 0u);
    ASSERT_EQ(reader.layers().size(), 2u);
    expectLayerReadsBack(reader, first, 0);
    expectLayerReadsBack(reader, second, 1);
    reader.verifyAll();
    EXPECT_EQ(test::fileChecksum(b + "/" + segmentFiles(b).front()), checksumB);
    EXPECT_FALSE(CacheReader(b).isComplete());  // the shard is as it was
}

// A shard damaged on disk (one byte of one chunk flipped, its checksums not
// resealed) is refused before anything is linked or copied: one line naming
// the shard, its segment file and the chunk (tile, tree, byte), and the
// output as it was (absent, or the empty directory it was). The same shard
// repaired merges.
TEST(RoundTrip, AMergeRefusesADamagedShardAndLeavesTheOutputAsItWas) {
    TempDir dir;
    const Synthetic first;
    Synthetic second;
    second.seed = 2;
    second.treeCount = 25;
    second.keyCount = 2;
    const std::string a = dir / "a", b = dir / "b";
    buildTwoLayerShard(a, first, second, 0, true);
    buildTwoLayerShard(b, first, second, 1, true);
    const std::vector<std::string> names = segmentFiles(b);
    ASSERT_GE(names.size(), 2u);
    const std::string segment = b + "/" + names[1];
    std::vector<uint8_t> bytes = test::readBytes(segment);
    ASSERT_GE(test::loadAt<uint64_t>(bytes, offsetof(SegmentHeader, chunkCount)), 1u);
    const uint64_t flipped = kSegmentHeaderBytes + 123;  // inside its first chunk
    bytes[flipped] ^= 0x10;
    test::writeBytes(segment, bytes);
    std::filesystem::create_directory(dir / "empty");
    for (const bool copy : {false, true})
        for (const std::string& out : {dir / "m", dir / "empty"}) {
            SCOPED_TRACE(out + (copy ? " --copy" : ""));
            MergeOptions options;
            options.copy = copy;
            options.syncToDisk = false;
            try {
                CacheWriter::mergeShards({a, b}, out, options);
                ADD_FAILURE() << "a damaged shard was merged";
            } catch (const CorruptCacheError& e) {
                const std::string what = e.what();
                EXPECT_EQ(e.file(), segment) << what;
                EXPECT_EQ(e.offset(), kSegmentHeaderBytes) << what;  // where the chunk starts
                EXPECT_EQ(e.element().rfind("tile ", 0), 0u) << what;
                EXPECT_NE(what.find("chunk checksum mismatch"), std::string::npos) << what;
                EXPECT_NE(what.find("shard 1 (" + b + ") is damaged, nothing merged"),
                          std::string::npos)
                    << what;
                EXPECT_EQ(what.find('\n'), std::string::npos) << what;
            }
            if (out == dir / "m") {
                EXPECT_FALSE(std::filesystem::exists(out));
            } else {
                EXPECT_TRUE(std::filesystem::is_empty(out));
            }
        }
    bytes[flipped] ^= 0x10;
    test::writeBytes(segment, bytes);
    CacheWriter::mergeShards({a, b}, dir / "m", {false, false, {}});
    CacheReader(dir / "m").verifyAll();
}

// Runs `body` in a child process that "crashes" (exits without unwinding or
// flushing anything) when the writer reaches `stage` for the `nth` time.
void runUntilCrash(const std::function<void(WriterOptions&)>& body) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        WriterOptions options = smallSegments();
        try {
            body(options);
        } catch (...) {
            ::_exit(3);
        }
        ::_exit(0);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status));
    ASSERT_EQ(WEXITSTATUS(status), 0);
}

TEST(RoundTrip, ResumeAfterACrashCompletesTheSameCache) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic s;
    // The child commits 5 tiles, writes 3 more into a temporary segment, and dies.
    runUntilCrash([&](WriterOptions& options) {
        options.maxSegmentBytes = uint64_t{1} << 40;
        CacheWriter writer =
            CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), options);
        for (uint32_t tile = 0; tile < 5; ++tile) s.writeTile(writer, tile, 0);
        writer.commit();
        for (uint32_t tile = 5; tile < 8; ++tile) s.writeTile(writer, tile, 0);
        ::_exit(0);
    });
    EXPECT_TRUE(std::filesystem::exists(c + "/segment-000001.rlb.tmp"));
    {
        const CacheReader reader(c);
        EXPECT_FALSE(reader.isComplete());
        EXPECT_EQ(reader.tilesDone(0), 5u);
        EXPECT_TRUE(reader.tileDone(0, 4));
        EXPECT_FALSE(reader.tileDone(0, 5));
        EXPECT_EQ(reader.tile(5).runCount, 0u);
    }
    {
        CacheWriter writer = CacheWriter::open(c, smallSegments());
        EXPECT_FALSE(std::filesystem::exists(c + "/segment-000001.rlb.tmp"));
        const auto todo = writer.tilesToDo();
        ASSERT_EQ(todo.size(), 7u);
        EXPECT_EQ(todo.front(), 5u);
        for (uint32_t tile : todo) s.writeTile(writer, tile, 0);
        writer.commit();
    }
    const CacheReader reader(c);
    EXPECT_TRUE(reader.isComplete());
    expectLayerReadsBack(reader, s, 0);
}

TEST(RoundTrip, ACrashAtAnyCommitStageLeavesAConsistentCache) {
    const Synthetic s;
    for (const char* stage :
         {"segment-written", "segment-renamed", "manifest-written", "manifest-renamed"}) {
        TempDir dir;
        const std::string c = dir / "c";
        runUntilCrash([&](WriterOptions& options) {
            options.maxSegmentBytes = uint64_t{1} << 40;
            {
                CacheWriter writer =
                    CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), options);
                for (uint32_t tile = 0; tile < 4; ++tile) s.writeTile(writer, tile, 0);
                writer.commit();  // the state a crash must fall back to, at worst
            }                     // (its lock released: one writer at a time)
            options.crashPointForTests = [stage](const char* at) {
                if (std::strcmp(at, stage) == 0) ::_exit(0);
            };
            CacheWriter resumed = CacheWriter::open(c, options);
            for (uint32_t tile = 4; tile < 9; ++tile) s.writeTile(resumed, tile, 0);
            resumed.commit();
            ::_exit(4);  // not reached
        });
        SCOPED_TRACE(stage);
        const CacheReader reader(c);
        const bool committed = std::string(stage) == "manifest-renamed";
        EXPECT_EQ(reader.tilesDone(0), committed ? 9u : 4u);
        CacheWriter writer = CacheWriter::open(c, smallSegments());
        for (uint32_t tile : writer.tilesToDo()) s.writeTile(writer, tile, 0);
        writer.commit();
        const CacheReader done(c);
        EXPECT_TRUE(done.isComplete());
        expectLayerReadsBack(done, s, 0);
    }
}

// A merge that crashes at any stage leaves the shards intact and the output
// either without a manifest (not a cache; the next merge clears it) or merged
// and complete; never a mix. Merging again then gives the whole cache.
TEST(RoundTrip, AMergeCrashedAtAnyStageLeavesShardsIntactAndMergesAgain) {
    const Synthetic first;
    Synthetic second;
    second.seed = 2;
    second.treeCount = 25;
    second.keyCount = 2;
    for (const char* stage : {"segments-linked", "manifest-written", "manifest-renamed"}) {
        SCOPED_TRACE(stage);
        TempDir dir;
        std::vector<std::string> shards = {dir / "a", dir / "b"};
        for (uint32_t shard = 0; shard < 2; ++shard)
            buildTwoLayerShard(shards[shard], first, second, shard, true);
        const auto before = test::fileChecksum(shards[1] + "/" + kManifestFileName);
        const std::string merged = dir / "m";
        const pid_t pid = ::fork();
        ASSERT_GE(pid, 0);
        if (pid == 0) {
            MergeOptions options;
            options.syncToDisk = false;
            options.crashPointForTests = [stage](const char* at) {
                if (std::strcmp(at, stage) == 0) ::_exit(0);
            };
            try {
                CacheWriter::mergeShards(shards, merged, options);
            } catch (...) {
                ::_exit(3);
            }
            ::_exit(4);  // not reached: the crash point exits
        }
        int status = 0;
        ASSERT_EQ(::waitpid(pid, &status, 0), pid);
        ASSERT_TRUE(WIFEXITED(status));
        ASSERT_EQ(WEXITSTATUS(status), 0);
        EXPECT_EQ(test::fileChecksum(shards[1] + "/" + kManifestFileName), before);
        EXPECT_FALSE(CacheReader(shards[1]).isComplete());  // the shard as it was
        const bool done = std::string(stage) == "manifest-renamed";
        if (done) {
            EXPECT_TRUE(CacheReader(merged).isComplete());
        } else {
            EXPECT_THROW(CacheReader{merged}, NotACacheError);  // no manifest: not a cache
            CacheWriter::mergeShards(shards, merged, {false, false, {}});
        }
        const CacheReader reader(merged);
        EXPECT_TRUE(reader.isComplete());
        expectLayerReadsBack(reader, first, 0);
        expectLayerReadsBack(reader, second, 1);
    }
}

TEST(RoundTrip, WriterRejectsMisuse) {
    TempDir dir;
    Synthetic s;
    CacheWriter writer =
        CacheWriter::create(dir / "c", s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments());
    EXPECT_THROW(writer.beginTile(writer.tileCount()), std::invalid_argument);
    writer.beginTile(0);
    const auto chunk = s.chunk(3, 0);
    writer.addChunk(3, chunk.data());
    EXPECT_THROW(writer.addChunk(3, chunk.data()), std::invalid_argument);  // not ascending
    EXPECT_THROW(writer.addChunk(s.treeCount, chunk.data()), std::invalid_argument);
    EXPECT_THROW(writer.commit(), std::logic_error);  // tile open
    writer.endTile();
    EXPECT_THROW(writer.beginTile(0), std::invalid_argument);                 // already stored
    EXPECT_THROW(writer.beginLayer(s.layer(0, 0, 0), {}), std::logic_error);  // incomplete
    EXPECT_THROW(CacheWriter::create(dir / "c", s.setup(), s.gbuffer(), s.layer(0, 0, 0)),
                 CacheIoError);  // not empty
    EXPECT_THROW(CacheWriter::create(dir / "d", s.setup(), {}, s.layer(0, 0, 0)),
                 std::invalid_argument);  // G-buffer size
}

}  // namespace
}  // namespace relume::cache
