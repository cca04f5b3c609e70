// CacheGrowth (relume/live/growth.h): the flags both programs share, which
// lights need trees, and an append of one position that the reopened cache
// plays with one more layer.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "box_cache.h"
#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/live/growth.h"
#include "relume/live/online_playback.h"
#include "relume/player/player.h"
#include "relume/scene/scene.h"
#include "test_support.h"

namespace relume {
namespace {

std::string precomputePath() {
    return std::string(RELUME_BINARY_DIR) + "/bin/relume-precompute";
}

// The flags of `argv` (after the program name) as relume-player declares them.
GrowthOptions parsePlayerFlags(std::vector<const char*> argv, bool enabled) {
    cli::Args args("relume-player", "test");
    args.flag("--online", "mode");
    declareGrowthFlags(args, "--online", "relume-player", "--threads");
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
    EXPECT_EQ(defaults.precomputePath, "");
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
    EXPECT_EQ(usageError({"--precompute", "x"}, false), "--precompute: only applies with --online");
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
        declareGrowthFlags(args, "--online", "relume-player", "--threads");
        const char* argv[] = {"relume-player", mode};
        ASSERT_TRUE(args.parse(2, argv));
        EXPECT_TRUE(growthAsked(args)) << mode;
    }
    cli::Args none("relume-view", "test");
    none.flag("--grow", "mode");
    declareGrowthFlags(none, "--grow", "relume-view", "all cores");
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
        o.precomputePath = precomputePath();
        o.threads = 2;
        return o;
    }
    static test::TempDir* dir_;
    static std::string cacheDir_;
};
test::TempDir* GrowthTest::dir_ = nullptr;
std::string GrowthTest::cacheDir_;

TEST_F(GrowthTest, RefusesAPrecomputeThatIsNotThere) {
    GrowthOptions o = options();
    o.precomputePath = dir_->file("no-such-precompute");
    try {
        CacheGrowth growth(cacheDir_, PlayerOptions{}, o, "relume-test", "--online");
        FAIL() << "no error";
    } catch (const FileError& e) {
        EXPECT_EQ(std::string(e.what()),
                  o.precomputePath +
                      ": --online: relume-precompute is not there (or not executable): give it "
                      "with --precompute PATH");
    }
}

// A light at a key never grows (more trees there would not raise its
// coverage); one away from every key grows where its coverage is under the
// threshold, and only there.
TEST_F(GrowthTest, PoorlyCoveredLightsAwayFromTheKeys) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    CacheGrowth growth(cacheDir_, PlayerOptions{}, options(), "relume-test", "--online");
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
    uint32_t n = 7;
    EXPECT_TRUE(CacheGrowth::interruptedLayer(player, &n).empty());
    EXPECT_EQ(n, 7u);
}

// One position grown by 4 trees: the reopened cache has one more layer and
// key, 4 more trees, and is complete.
TEST_F(GrowthTest, AnAppendGivesTheReopenedCacheOneLayerMore) {
    test::TempDir work;
    const std::string copy = work.file("cache");
    std::filesystem::copy(cacheDir_, copy, std::filesystem::copy_options::recursive);
    auto player = std::make_shared<CachePlayer>(copy, PlayerOptions{});
    const size_t trees = player->reader().trees().size();
    const size_t layers = player->reader().layers().size();
    CacheGrowth growth(copy, PlayerOptions{}, options(), "relume-test", "--online");
    PunctualLight key;
    key.positionWorld = player->keyLights()[0].positionWorld + glm::vec3(0.0f, -0.4f, 0.0f);
    ASSERT_EQ(growth.append(*player, {key}, 4), "");
    player = growth.reopen();
    EXPECT_EQ(player->reader().trees().size(), trees + 4);
    EXPECT_EQ(player->reader().layers().size(), layers + 1);
    EXPECT_TRUE(player->reader().isComplete());
    EXPECT_GE(CacheGrowth::keyNear(*player, key.positionWorld), 0);
    // A stopped growth appends nothing more.
    growth.stop();
    EXPECT_NE(growth.append(*player, {key}, 4), "");
}

// Online playback at the keys grows nothing: with a window of one, the frame
// is the key's own window frame; by coverage, the plain frame.
TEST_F(GrowthTest, OnlinePlaybackAtTheKeysGrowsNothing) {
    auto player = std::make_shared<CachePlayer>(cacheDir_, PlayerOptions{});
    const size_t trees = player->reader().trees().size();
    const std::vector<PunctualLight> keys = player->keyLights();
    CacheGrowth growth(cacheDir_, PlayerOptions{}, options(), "relume-test", "--online");
    OnlinePlayback window(growth, player, 1);
    window.finishInterruptedLayer();
    const Frame w = window.render(1, {keys[1]});
    EXPECT_EQ(w.indirect.pixels, player->renderWindow({keys[1]}, {1}).indirect.pixels);
    OnlinePlayback byCoverage(growth, player, 0);
    const Frame c = byCoverage.render(1, {keys[2]});
    EXPECT_EQ(c.indirect.pixels, player->render({keys[2]}).indirect.pixels);
    EXPECT_EQ(player->reader().trees().size(), trees);
}

}  // namespace
}  // namespace relume
