// A writer never leaves a cache stuck: a first build killed before its first
// manifest is recognised and restarted, leftovers and orphan segments go on
// resume, a failed write (file too large / disk full) removes what it did not
// commit, and a second writer on one cache fails at once naming the first.
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cache_test_support.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/writer.h"

namespace relume::cache {
namespace {

namespace fs = std::filesystem;
using test::Synthetic;
using test::TempDir;

WriterOptions smallSegments() {
    WriterOptions options;
    options.maxSegmentBytes = 64 * 1024;
    options.syncToDisk = false;
    return options;
}

std::set<std::string> filesIn(const std::string& dir) {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
    return names;
}

void touch(const std::string& path, const std::string& text = "x") {
    std::ofstream(path) << text;
}

void buildAll(const std::string& dir, const Synthetic& s) {
    CacheWriter writer =
        CacheWriter::create(dir, s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments());
    for (uint32_t tile = 0; tile < writer.tileCount(); ++tile) s.writeTile(writer, tile, 0);
    writer.commit();
}

// Every file of `a` and `b` (the same names) has the same bytes.
void expectSameCache(const std::string& a, const std::string& b) {
    ASSERT_EQ(filesIn(a), filesIn(b));
    for (const std::string& name : filesIn(a)) {
        EXPECT_EQ(test::readBytes(a + "/" + name), test::readBytes(b + "/" + name)) << name;
    }
}

// Runs `body` in a child process; its exit status is the test's verdict
// (0: passed). A child may also "crash" by calling _exit from a crash point.
int inChild(const std::function<int()>& body) {
    const pid_t pid = ::fork();
    if (pid < 0) return -1;
    if (pid == 0) {
        int rc = 99;
        try {
            rc = body();
        } catch (...) {
            rc = 98;
        }
        ::_exit(rc);
    }
    int status = 0;
    if (::waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -2;
    return WEXITSTATUS(status);
}

TEST(WriterSafety, ClassifiesOnlyRelumesOwnFiles) {
    EXPECT_EQ(classifyCacheFile("manifest.rlm").kind, CacheFileKind::Manifest);
    EXPECT_EQ(classifyCacheFile("manifest.rlm.tmp").kind, CacheFileKind::ManifestTemporary);
    EXPECT_EQ(classifyCacheFile(".lock").kind, CacheFileKind::Lock);
    EXPECT_EQ(classifyCacheFile("segment-000012.rlb").kind, CacheFileKind::Segment);
    EXPECT_EQ(classifyCacheFile("segment-000012.rlb").segmentIndex, 12u);
    EXPECT_EQ(classifyCacheFile("segment-1234567.rlb").segmentIndex, 1234567u);
    EXPECT_EQ(classifyCacheFile("segment-000003.rlb.tmp").kind, CacheFileKind::SegmentTemporary);
    for (const char* other : {"segment-12.rlb", "segment-000001.rlbx", "segment-+00001.rlb",
                              "notes.tmp", "manifest.rlm.bak", "segment-.rlb", "README"}) {
        EXPECT_EQ(classifyCacheFile(other).kind, CacheFileKind::Other) << other;
    }
}

// kill -9 while the very first manifest is being written (a real crash in a
// child, at "manifest-written": manifest.rlm.tmp complete, not yet renamed).
TEST(WriterSafety, AFirstBuildKilledBeforeItsFirstManifestStartsAfresh) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic s;
    const int rc = inChild([&] {
        WriterOptions options = smallSegments();
        options.crashPointForTests = [](const char* at) {
            if (std::strcmp(at, "manifest-written") == 0) ::kill(::getpid(), SIGKILL);
        };
        CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), options);
        return 4;  // not reached
    });
    ASSERT_EQ(rc, -2);  // killed
    EXPECT_TRUE(fs::exists(c + "/manifest.rlm.tmp"));
    EXPECT_FALSE(fs::exists(c + "/manifest.rlm"));
    EXPECT_THROW(CacheReader{c}, NotACacheError);
    // What else such a crash may leave: a segment and its temporary (from an
    // earlier killed attempt), and the killed writer's lock file.
    touch(c + "/segment-000000.rlb");
    touch(c + "/segment-000001.rlb.tmp");
    EXPECT_TRUE(fs::exists(c + "/.lock"));
    EXPECT_TRUE(isInterruptedFirstBuild(c));

    buildAll(c, s);  // starts afresh
    TempDir fresh;
    buildAll(fresh / "c", s);
    expectSameCache(c, fresh / "c");  // the .lock went with the writer: not in either
    EXPECT_TRUE(CacheReader(c).isComplete());
}

TEST(WriterSafety, ADirectoryWithAnythingElseIsNotTouched) {
    TempDir dir;
    const std::string c = dir / "c";
    fs::create_directory(c);
    touch(c + "/manifest.rlm.tmp");
    touch(c + "/segment-000000.rlb");
    touch(c + "/my-notes.txt");
    EXPECT_FALSE(isInterruptedFirstBuild(c));
    const Synthetic s;
    EXPECT_THROW(CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments()),
                 CacheIoError);
    EXPECT_EQ(filesIn(c),
              (std::set<std::string>{"manifest.rlm.tmp", "segment-000000.rlb", "my-notes.txt"}));
    fs::create_directory(dir / "empty");
    EXPECT_FALSE(isInterruptedFirstBuild(dir / "empty"));
    EXPECT_FALSE(isInterruptedFirstBuild(dir / "missing"));
}

// An orphan segment (renamed, but the manifest never replaced: a crash or
// ENOSPC between the two), temporaries of ours and a stale lock go on resume;
// files that are not relume's stay.
TEST(WriterSafety, OpenRemovesTemporariesAndOrphanSegmentsOnly) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic s;
    {
        CacheWriter writer =
            CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments());
        for (uint32_t tile = 0; tile < 6; ++tile) s.writeTile(writer, tile, 0);
        writer.commit();
    }
    const std::set<std::string> committed = filesIn(c);
    ASSERT_FALSE(committed.count(".lock"));
    const uint32_t listed = static_cast<uint32_t>(CacheReader(c).segmentPaths().size());
    ASSERT_GE(listed, 1u);
    const std::string orphan = "segment-" + std::string(6 - std::to_string(listed).size(), '0') +
                               std::to_string(listed) + ".rlb";
    touch(c + "/" + orphan);
    touch(c + "/segment-000007.rlb.tmp");
    touch(c + "/manifest.rlm.tmp");
    touch(c + "/.lock", "12345\n");
    touch(c + "/notes.tmp");
    touch(c + "/segment-7.rlb");
    {
        CacheWriter writer = CacheWriter::open(c, smallSegments());
        std::set<std::string> expected = committed;
        expected.insert({"notes.tmp", "segment-7.rlb", ".lock"});
        EXPECT_EQ(filesIn(c), expected);  // the lock file is the writer's own now
        EXPECT_EQ(test::readBytes(c + "/.lock").size(), std::to_string(::getpid()).size() + 1);
    }
    EXPECT_FALSE(fs::exists(c + "/.lock"));
    EXPECT_TRUE(fs::exists(c + "/notes.tmp"));
}

TEST(WriterSafety, ASecondWriterFailsAtOnceNamingTheFirst) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic s;
    auto first = std::make_unique<CacheWriter>(
        CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments()));
    s.writeTile(*first, 0, 0);
    const std::string expected = c + ": in use by PID " + std::to_string(::getpid()) +
                                 " (another relume-precompute is writing it)";
    // From another process. (flock locks belong to an open file, so this
    // process is refused as well; see below.)
    const int rc = inChild([&] {
        try {
            CacheWriter::open(c, smallSegments());
        } catch (const CacheIoError& e) {
            return std::string(e.what()) == expected ? 0 : 2;
        }
        return 3;
    });
    EXPECT_EQ(rc, 0);
    try {
        CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments());
        ADD_FAILURE() << "a second create succeeded";
    } catch (const CacheIoError& e) {
        EXPECT_EQ(std::string(e.what()), expected);
    }
    EXPECT_THROW(WriterLock::acquire(c), CacheIoError);
    EXPECT_FALSE(CacheReader(c).isComplete());  // readers do not lock
    first->commit();
    first.reset();
    EXPECT_FALSE(fs::exists(c + "/.lock"));
    CacheWriter next = CacheWriter::open(c, smallSegments());
    EXPECT_EQ(next.tilesToDo().size(), next.tileCount() - 1);
}

// ENOSPC stand-in: RLIMIT_FSIZE in a child, SIGXFSZ ignored, so that write()
// fails with EFBIG once a file would grow past the limit. With a small limit
// the new segment's write fails; with a larger one the segment is written
// and renamed and the manifest's write fails.
TEST(WriterSafety, AFailedCommitRemovesWhatItDidNotCommit) {
    const Synthetic s;
    struct Case {
        rlim_t limit;
        const char* failingFile;
    };
    for (const Case& k :
         {Case{16 * 1024, "segment-000001.rlb.tmp"}, Case{200 * 1024, "manifest.rlm.tmp"}}) {
        SCOPED_TRACE(k.failingFile);
        TempDir dir;
        const std::string c = dir / "c";
        const int rc = inChild([&] {
            WriterOptions options = smallSegments();
            options.maxSegmentBytes = uint64_t{1} << 40;  // one segment per commit
            CacheWriter writer =
                CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), options);
            for (uint32_t tile = 0; tile < 5; ++tile) s.writeTile(writer, tile, 0);
            writer.commit();
            const std::set<std::string> committed = filesIn(c);
            ::signal(SIGXFSZ, SIG_IGN);
            const rlimit limit{k.limit, k.limit};
            if (::setrlimit(RLIMIT_FSIZE, &limit) != 0) return 10;
            for (uint32_t tile = 5; tile < 7; ++tile) s.writeTile(writer, tile, 0);
            try {
                writer.commit();
                return 11;
            } catch (const CacheIoError& e) {
                const std::string what = e.what();
                if (what.find('\n') != std::string::npos) return 12;
                if (what.rfind(c + "/" + k.failingFile + ": write failed", 0) != 0) return 13;
                if (what.find(std::strerror(EFBIG)) == std::string::npos) return 14;
            }
            if (filesIn(c) != committed) return 15;  // no temporary, no orphan segment
            try {
                writer.commit();
                return 16;
            } catch (const std::logic_error&) {
            }
            return 0;
        });
        ASSERT_EQ(rc, 0);
        EXPECT_EQ(filesIn(c), (std::set<std::string>{"manifest.rlm", "segment-000000.rlb"}));
        {
            const CacheReader reader(c);
            EXPECT_EQ(reader.tilesDone(0), 5u);
        }
        CacheWriter writer = CacheWriter::open(c, smallSegments());
        for (uint32_t tile : writer.tilesToDo()) s.writeTile(writer, tile, 0);
        writer.commit();
        EXPECT_TRUE(CacheReader(c).isComplete());
    }
}

// A failed first manifest (create) leaves nothing: not even the directory.
TEST(WriterSafety, AFailedCreateLeavesNothing) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic s;
    const int rc = inChild([&] {
        ::signal(SIGXFSZ, SIG_IGN);
        const rlimit limit{64 * 1024, 64 * 1024};
        if (::setrlimit(RLIMIT_FSIZE, &limit) != 0) return 10;
        try {
            CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments());
            return 11;
        } catch (const CacheIoError& e) {
            if (std::string(e.what()).rfind(c + "/manifest.rlm.tmp: write failed", 0) != 0)
                return 12;
        }
        return 0;
    });
    EXPECT_EQ(rc, 0);
    EXPECT_FALSE(fs::exists(c));
}

// ---- links planted by a hostile user --------------------------------------------

// A file outside the cache that links planted in the cache point at.
struct Victim {
    TempDir elsewhere;
    std::string path = elsewhere / "victim";
    std::string missing = elsewhere / "missing";  // a dangling link's target
    const std::vector<uint8_t> bytes{'v', 'i', 'c', 't', 'i', 'm', '\n'};
    Victim() { test::writeBytes(path, bytes); }
    bool intact() const { return test::readBytes(path) == bytes && !fs::exists(missing); }
};

// ln -s TARGET AT, replacing a file at AT.
void plantLink(const std::string& target, const std::string& at) {
    fs::remove(at);
    fs::create_symlink(target, at);
}

bool isRegularFile(const std::string& path) {
    return fs::symlink_status(path).type() == fs::file_type::regular;
}

std::set<std::string> temporariesIn(const std::string& dir) {
    std::set<std::string> found;
    for (const std::string& name : filesIn(dir))
        if (name.size() > 4 && name.compare(name.size() - 4, 4, ".tmp") == 0) found.insert(name);
    return found;
}

// Links at the manifest's and the next segments' temporary and final names:
// the writer removes those at its temporaries' names (unlink never follows)
// and creates them with O_EXCL | O_NOFOLLOW; rename replaces those at the
// final names. The victim keeps its bytes; the cache is whole and regular.
TEST(WriterSafety, LinksAtTheManifestAndSegmentNamesAreNeverFollowed) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic s;
    const Victim victim;
    CacheWriter writer =
        CacheWriter::create(c, s.setup(), s.gbuffer(), s.layer(0, 0, 0), smallSegments());
    plantLink(victim.path, c + "/manifest.rlm.tmp");
    plantLink(victim.path, c + "/manifest.rlm");  // the first manifest's name
    plantLink(victim.path, c + "/segment-000000.rlb.tmp");
    plantLink(victim.path, c + "/segment-000000.rlb");
    plantLink(victim.missing, c + "/segment-000001.rlb.tmp");
    for (uint32_t tile = 0; tile < writer.tileCount(); ++tile) s.writeTile(writer, tile, 0);
    writer.commit();
    EXPECT_TRUE(victim.intact());
    EXPECT_TRUE(isRegularFile(c + "/manifest.rlm"));
    const CacheReader reader(c);
    ASSERT_GE(reader.segmentPaths().size(), 2u);
    for (const std::string& segment : reader.segmentPaths())
        EXPECT_TRUE(isRegularFile(segment)) << segment;
    EXPECT_TRUE(reader.isComplete());
    reader.verifyAll();
    EXPECT_EQ(temporariesIn(c), std::set<std::string>{});
}

// The same for the compact part: compact.rlc.tmp and compact.rlc.
TEST(WriterSafety, LinksAtTheCompactPartsNamesAreNeverFollowed) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic s;
    buildAll(c, s);
    const Victim victim;
    plantLink(victim.path, c + "/" + kCompactFileName + kTemporarySuffix);
    plantLink(victim.path, c + "/" + kCompactFileName);
    const CacheReader reader(c);
    std::vector<CompactTileFactors> tiles;
    {
        CompactWriter writer(c, reader.manifest(), false);
        for (uint32_t t = 0; t < reader.tileCount(); ++t) {
            CompactTileFactors f;
            for (const TileRun& run : reader.tile(t))
                f.trees.insert(f.trees.end(), run.treeIndices, run.treeIndices + run.chunkCount);
            if (!f.trees.empty()) {  // rank 1, of values a half holds exactly
                f.sigma = {2.0f};
                f.u.assign(kCompactRows, 0.25f);
                f.vt.assign(f.trees.size(), -0.5f);
            }
            writer.writeTile(t, f);
            tiles.push_back(std::move(f));
        }
        const CompactSummary summary = test::syntheticCompactSummary();
        writer.finish(summary);
    }
    EXPECT_TRUE(victim.intact());
    ASSERT_TRUE(isRegularFile(c + "/" + kCompactFileName));
    const CompactFile file(c, reader.manifest());
    ASSERT_EQ(file.state(), CompactState::Current);
    for (uint32_t t = 0; t < tiles.size(); ++t) {
        const CompactTileFactors f = file.view().decode(t);
        EXPECT_EQ(f.trees, tiles[t].trees) << t;
        EXPECT_EQ(f.sigma, tiles[t].sigma) << t;
        EXPECT_EQ(f.u, tiles[t].u) << t;
        EXPECT_EQ(f.vt, tiles[t].vt) << t;
    }
    EXPECT_EQ(temporariesIn(c), std::set<std::string>{});
}

// relume-merge's output: links planted at manifest.rlm.tmp and manifest.rlm
// while the merge runs (after the segments are linked or copied, before the
// manifest is written: the merge's crash point). Both ways of bringing the
// segments (hard links, --copy) give a whole cache; the victim keeps its bytes.
TEST(WriterSafety, LinksAtTheMergedManifestsNamesAreNeverFollowed) {
    const Synthetic first;
    Synthetic second;
    second.seed = 2;
    second.treeCount = 25;
    second.keyCount = 2;
    for (const bool copy : {false, true}) {
        SCOPED_TRACE(copy ? "copy" : "link");
        TempDir dir;
        std::vector<std::string> shards = {dir / "a", dir / "b"};
        for (uint32_t shard = 0; shard < 2; ++shard) {
            WriterOptions options = smallSegments();
            options.segmentNumberFirst = shard;
            options.segmentNumberStride = 2;
            options.layerToWrite = shard;
            std::vector<LayerSetup> layers;
            layers.push_back(first.layer(0, 0, 0));
            layers.push_back(second.layer(first.keyCount, first.treeCount, first.keyCount));
            CacheWriter writer = CacheWriter::create(shards[shard], first.setup(), first.gbuffer(),
                                                     std::move(layers), options);
            for (uint32_t tile = 0; tile < writer.tileCount(); ++tile)
                (shard == 0 ? first : second)
                    .writeTile(writer, tile, shard == 0 ? 0 : first.treeCount);
            writer.commit();
        }
        const Victim victim;
        const std::string merged = dir / "m";
        MergeOptions options;
        options.copy = copy;
        options.syncToDisk = false;
        options.crashPointForTests = [&](const char* at) {
            if (std::strcmp(at, "segments-linked") != 0) return;
            plantLink(victim.path, merged + "/manifest.rlm.tmp");
            plantLink(victim.path, merged + "/manifest.rlm");
        };
        CacheWriter::mergeShards(shards, merged, options);
        EXPECT_TRUE(victim.intact());
        EXPECT_TRUE(isRegularFile(merged + "/manifest.rlm"));
        const CacheReader reader(merged);
        EXPECT_TRUE(reader.isComplete());
        reader.verifyAll();
        EXPECT_EQ(temporariesIn(merged), std::set<std::string>{});
    }
}

// A link planted at the writer's lock file is refused (O_NOFOLLOW), not
// followed: the lock file is truncated and written.
TEST(WriterSafety, ALinkAtTheLockFileIsRefused) {
    TempDir dir;
    const std::string c = dir / "c";
    const Synthetic s;
    buildAll(c, s);
    const Victim victim;
    plantLink(victim.path, c + "/.lock");
    try {
        CacheWriter::open(c, smallSegments());
        ADD_FAILURE() << "locked through a link";
    } catch (const CacheIoError& e) {
        EXPECT_EQ(std::string(e.what()),
                  c + "/.lock: cannot create the writer's lock file: " + std::strerror(ELOOP) +
                      " (a symbolic link is in the way)");
    }
    EXPECT_TRUE(victim.intact());
}

}  // namespace
}  // namespace relume::cache
