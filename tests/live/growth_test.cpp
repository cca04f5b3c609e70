// CacheGrowth (relume/live/growth.h): the flags both programs share and which
// lights need trees; the live engine (relume/live/live_engine.h): its window
// frames are the batch window's, the cache it writes behind is one build of
// all its keys.
#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "box_cache.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/verify.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/live/growth.h"
#include "relume/live/live_engine.h"
#include "relume/live/online_playback.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/scene.h"
#include "relume/transport/transport.h"
#include "test_support.h"

namespace relume {
namespace {

// The flags of `argv` (after the program name) as relume-player declares them.
GrowthOptions parsePlayerFlags(std::vector<const char*> argv, bool enabled) {
    cli::Args args("relume-player", "test");
    args.flag("--online", "mode");
    declareGrowthFlags(args, "--online", "--threads");
    argv.insert(argv.begin(), "relume-player");
    EXPECT_TRUE(args.parse(static_cast<int>(argv.size()), argv.data()));
    return growthOptionsFromArgs(args, enabled, "--online");
}

std::string usageError(std::vector<const char*> argv, bool enabled) {
    try {
        parsePlayerFlags(std::move(argv), enabled);
    } catch (const UsageError& e) {
        return e.what();
    }
    return "";
}

TEST(GrowthFlags, OneSetOfNamesWithTheOnlineNamesAsAliases) {
    const GrowthOptions defaults = parsePlayerFlags({}, true);
    EXPECT_EQ(defaults.coverage, 0.99);
    EXPECT_EQ(defaults.treesPerKey, 32u);
    EXPECT_EQ(defaults.threads, 0);
    const GrowthOptions grow = parsePlayerFlags(
        {"--grow-trees", "8", "--grow-coverage", "0.5", "--grow-threads", "3"}, true);
    EXPECT_EQ(grow.treesPerKey, 8u);
    EXPECT_EQ(grow.coverage, 0.5);
    EXPECT_EQ(grow.threads, 3);
    const GrowthOptions online =
        parsePlayerFlags({"--online-trees", "8", "--online-coverage", "0.5"}, true);
    EXPECT_EQ(online.treesPerKey, 8u);
    EXPECT_EQ(online.coverage, 0.5);
    EXPECT_EQ(usageError({"--online-trees", "4"}, false),
              "--online-trees: only applies with --online");
    EXPECT_EQ(usageError({"--grow-trees", "4"}, false), "--grow-trees: only applies with --online");
    EXPECT_EQ(usageError({"--grow-threads", "2"}, false),
              "--grow-threads: only applies with --online");
    EXPECT_EQ(usageError({"--online-trees", "4", "--grow-trees", "4"}, true),
              "--online-trees: give --grow-trees or --online-trees, not both");
    EXPECT_NE(usageError({"--grow-coverage", "2"}, true).find("--grow-coverage: "),
              std::string::npos);
}

// Each program's mode flag has the other's name as its alias.
TEST(GrowthFlags, TheModeByEitherName) {
    for (const char* mode : {"--online", "--grow"}) {
        cli::Args args("relume-player", "test");
        args.flag("--online", "mode");
        declareGrowthFlags(args, "--online", "--threads");
        const char* argv[] = {"relume-player", mode};
        ASSERT_TRUE(args.parse(2, argv));
        EXPECT_TRUE(growthAsked(args)) << mode;
    }
    cli::Args none("relume-view", "test");
    none.flag("--grow", "mode");
    declareGrowthFlags(none, "--grow", "all cores");
    const char* argv[] = {"relume-view"};
    ASSERT_TRUE(none.parse(1, argv));
    EXPECT_FALSE(growthAsked(none));
}

class GrowthTest : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        dir_ = new test::TempDir();
        cacheDir_ = test::buildBoxCache(*dir_, 24, 20, 5);
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }
    static GrowthOptions options() {
        GrowthOptions o;
        o.threads = 2;
        return o;
    }
    // A copy of the suite's cache in `work`, for a test that grows it.
    static std::string copyOfTheCache(const test::TempDir& work) {
        const std::string copy = work.file("cache");
        std::filesystem::copy(cacheDir_, copy, std::filesystem::copy_options::recursive);
        return copy;
    }
    static LiveOptions liveOptions() {
        LiveOptions o;
        o.threads = 2;
        o.write.syncToDisk = false;
        o.write.commitIntervalSeconds = 0;
        o.program = "relume-test";
        return o;
    }
    static test::TempDir* dir_;
    static std::string cacheDir_;
};
test::TempDir* GrowthTest::dir_ = nullptr;
std::string GrowthTest::cacheDir_;

// A light at a key never grows (more trees there would not raise its
// coverage); one away from every key grows where its coverage is under the
// threshold, and only there.
TEST_F(GrowthTest, PoorlyCoveredLightsAwayFromTheKeys) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    CacheGrowth growth(options());
    const std::vector<PunctualLight> keys = player.keyLights();
    ASSERT_FALSE(keys.empty());
    EXPECT_EQ(CacheGrowth::keyNear(player, keys[2].positionWorld), 2);
    EXPECT_FLOAT_EQ(CacheGrowth::nearKeyDistance(player), 0.01f * player.scene().bounds.diagonal());
    PunctualLight away = keys[0];
    away.positionWorld.y -= 0.4f;
    ASSERT_LT(CacheGrowth::keyNear(player, away.positionWorld), 0);
    const auto poor = growth.poorlyCovered(player, {keys[0], away}, {0.1, 0.5});
    ASSERT_EQ(poor.size(), 1u);
    EXPECT_EQ(poor[0].positionWorld, away.positionWorld);
    EXPECT_TRUE(growth.poorlyCovered(player, {away}, {0.99}).empty());
    EXPECT_FALSE(LiveEngine::finishInterruptedLayer(player, cacheDir_, liveOptions()));
}

// A session of five new positions with a window of three: every live frame
// equals the batch window (CachePlayer::renderWindow) of the cache the engine
// wrote behind, reopened from disk, bit for bit; that cache verifies, holds
// every new key and equals one build of all its keys.
TEST_F(GrowthTest, TheLiveWindowIsTheBatchWindowAndTheWrittenCacheOneBuild) {
    test::TempDir work;
    const std::string copy = copyOfTheCache(work);
    auto player = std::make_shared<CachePlayer>(copy, PlayerOptions{});
    const size_t trees = player->treeCount();
    const glm::vec3 origin = player->keyLights()[0].positionWorld;
    std::vector<std::vector<PunctualLight>> lights;
    std::vector<std::vector<uint32_t>> windows;
    std::vector<Frame> live;
    {
        LiveEngine engine(*player, copy, liveOptions());
        std::vector<uint32_t> window;
        for (int i = 0; i < 5; ++i) {
            PunctualLight light;
            light.positionWorld = origin + glm::vec3(0.1f * static_cast<float>(i), -0.3f,
                                                     0.05f * static_cast<float>(i));
            const uint32_t key = engine.addKey(light, 3);
            EXPECT_EQ(key, 6u + static_cast<uint32_t>(i));
            window.push_back(key);
            if (window.size() > 3) window.erase(window.begin());
            light.intensityWattsPerSr = glm::vec3(2.0f, 1.0f, 0.5f);
            lights.push_back({light});
            windows.push_back(window);
            live.push_back(engine.renderWindow(lights.back(), window));
        }
        EXPECT_EQ(player->treeCount(), trees + 15);
        // Once committed, the trees play from the cache's files: the same frame.
        engine.flush();
        engine.adoptCommitted();
        EXPECT_EQ(player->treesInMemory(), 0u);
        EXPECT_EQ(engine.renderWindow(lights.back(), windows.back()).indirect.pixels,
                  live.back().indirect.pixels);
    }  // the engine writes what is queued
    const cache::VerifyReport report = cache::verify(copy);
    EXPECT_TRUE(report.intact());
    CachePlayer written(copy, PlayerOptions{});
    ASSERT_TRUE(written.reader().isComplete());
    ASSERT_EQ(written.treeCount(), trees + 15);
    for (size_t f = 0; f < live.size(); ++f) {
        const Frame batch = written.renderWindow(lights[f], windows[f]);
        EXPECT_EQ(live[f].indirect.pixels, batch.indirect.pixels) << "frame " << f;
        EXPECT_EQ(live[f].direct.pixels, batch.direct.pixels) << "frame " << f;
    }
    // The grown player in memory plays as the written cache does.
    EXPECT_EQ(player->render(lights[2]).indirect.pixels, written.render(lights[2]).indirect.pixels);

    // One build of all its keys (the box cache's settings).
    const std::string scenePath = dir_->file("box.gltf");
    const Scene scene = loadGltf(scenePath);
    PrecomputeSettings s;
    s.width = written.width();
    s.height = written.height();
    s.seed = 5;
    s.quiet = true;
    s.syncToDisk = false;
    s.clampDistance = defaultClampDistance(scene);
    const std::vector<Key> keys = written.keys();
    const std::string oneDir = work.file("one");
    runPrecompute(scene, scene.camera(), keys, s, oneDir, recordedSettings(s, keys, scenePath),
                  false);
    CachePlayer one(oneDir, PlayerOptions{});
    for (const auto& l :
         {lights[0], lights[4], std::vector<PunctualLight>{written.keyLights()[1]}}) {
        EXPECT_EQ(one.render(l).indirect.pixels, written.render(l).indirect.pixels);
    }
}

// A disk slower than the frames: while the writer is held in its first layer,
// the uncommitted bytes are over the bound (1 byte here: one batch at a time),
// so the next batch and every later one stay out of the cache, and the frames
// go on with every tree. The cache then holds a prefix of the session's keys:
// it verifies and is complete.
TEST_F(GrowthTest, ADiskThatFallsBehindKeepsAPrefixOfTheKeys) {
    test::TempDir work;
    const std::string copy = copyOfTheCache(work);
    auto player = std::make_shared<CachePlayer>(copy, PlayerOptions{});
    const size_t trees = player->treeCount();
    const glm::vec3 origin = player->keyLights()[0].positionWorld;
    std::mutex gate;
    std::unique_lock<std::mutex> held(gate);
    LiveOptions o = liveOptions();
    o.write.queueBytes = 1;  // a batch is taken only when nothing else is uncommitted
    o.write.beforeLayerForTests = [&] { std::lock_guard<std::mutex> wait(gate); };
    WriteBehindStatus status;
    {
        LiveEngine engine(*player, copy, o);
        for (int i = 0; i < 6; ++i) {
            PunctualLight light;
            light.positionWorld = origin + glm::vec3(0.05f * static_cast<float>(i), -0.3f, 0.0f);
            engine.addKey(light, 2);
            if (i == 0)  // the first batch is being written (held) before the others come
                for (int t = 0; t < 2000 && engine.writeStatus().queuedBatches > 0 &&
                                !engine.writeStatus().writing;
                     ++t)
                    std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
        EXPECT_EQ(player->treeCount(), trees + 12);  // every tree plays
        held.unlock();
        engine.flush();
        status = engine.writeStatus();
    }
    EXPECT_EQ(status.keysWritten, 1u);  // the one held
    EXPECT_EQ(status.keysDropped, 5u);
    EXPECT_TRUE(status.error.empty());
    EXPECT_TRUE(cache::verify(copy).intact());
    CachePlayer written(copy, PlayerOptions{});
    EXPECT_TRUE(written.reader().isComplete());
    EXPECT_EQ(written.treeCount(), trees + 2);
}

// Online playback at the keys grows nothing: with a window of one, the frame
// is the key's own window frame; by coverage, the plain frame.
TEST_F(GrowthTest, OnlinePlaybackAtTheKeysGrowsNothing) {
    test::TempDir work;
    const std::string copy = copyOfTheCache(work);
    auto player = std::make_shared<CachePlayer>(copy, PlayerOptions{});
    const size_t trees = player->treeCount();
    const std::vector<PunctualLight> keys = player->keyLights();
    {
        OnlinePlayback window(copy, PlayerOptions{}, options(), liveOptions(), 1, player);
        const Frame w = window.render(1, {keys[1]});
        EXPECT_EQ(w.indirect.pixels, player->renderWindow({keys[1]}, {1}).indirect.pixels);
    }
    {
        OnlinePlayback byCoverage(copy, PlayerOptions{}, options(), liveOptions(), 0, player);
        const Frame c = byCoverage.render(1, {keys[2]});
        EXPECT_EQ(c.indirect.pixels, player->render({keys[2]}).indirect.pixels);
    }
    EXPECT_EQ(player->treeCount(), trees);
}

}  // namespace
}  // namespace relume
