// A cache with a compact part grows (relume/live/live_engine.h): the trees
// added after the factors play exactly beside them, from memory and, once
// committed, from the cache's files (CachePlayer::adoptReader), giving the
// same frame.
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "box_cache.h"
#include "relume/compact/compact.h"
#include "relume/live/live_engine.h"
#include "relume/player/player.h"
#include "test_support.h"

namespace relume {
namespace {

TEST(CompactGrowth, TreesAddedAfterTheCompactPartPlayBesideIt) {
    test::TempDir dir;
    const std::string cacheDir = test::buildBoxCache(dir, 24, 20, 5);
    {
        CachePlayer exact(cacheDir, PlayerOptions{});
        buildCompact(exact, cacheDir, CompactBuildOptions{});
    }
    auto player = std::make_shared<CachePlayer>(cacheDir, PlayerOptions{});
    ASSERT_TRUE(player->playsCompact());
    PunctualLight light;
    light.positionWorld = player->keyLights()[0].positionWorld + glm::vec3(0.1f, -0.4f, 0.1f);
    const Frame before = player->render({light});
    LiveOptions options;
    options.threads = 2;
    options.write.syncToDisk = false;
    options.write.commitIntervalSeconds = 0;
    LiveEngine engine(*player, cacheDir, options);
    engine.addKey(light, 4);
    engine.addKey(light, 4);
    engine.flush();
    const Frame grown = player->render({light});
    EXPECT_NE(grown.indirect.pixels, before.indirect.pixels);
    engine.adoptCommitted();
    EXPECT_EQ(player->treesInMemory(), 0u);
    EXPECT_TRUE(player->playsCompact());
    EXPECT_EQ(player->render({light}).indirect.pixels, grown.indirect.pixels);
}

}  // namespace
}  // namespace relume
