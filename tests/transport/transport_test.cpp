// transport.h: the phases before gathering and gatherTiles, the tiles in
// memory as the bake and a long-lived process take them.
#include <atomic>
#include <cstring>

#include <gtest/gtest.h>

#include "relume/cache_format/format.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/scene.h"
#include "relume/transport/keys.h"
#include "relume/transport/transport.h"
#include "test_support.h"

using namespace relume;

namespace {

class TransportTiles : public ::testing::Test {
  protected:
    void SetUp() override {
        defaultCornellScene(3).write(dir_.file("box.gltf"));
        scene_ = loadGltf(dir_.file("box.gltf"));
        keys_ = keysFromAnimation(scene_.light(), scene_.light().frameTimes(), 2);
        parameters_.width = 80, parameters_.height = 48;  // 3×2 tiles, the last column partial
        parameters_.clampDistance = defaultClampDistance(scene_);
        parameters_.compensationRays = 2;
    }
    GatherInputs prepare(int threads) {
        PreparePhases phases;
        GatherInputs in =
            prepareGather(scene_, scene_.cameras.front(), keys_, parameters_, threads, phases);
        EXPECT_EQ(phases.gbufferRays, 80u * 48u);
        EXPECT_GT(phases.compensationPoints, 0u);
        return in;
    }
    test::TempDir dir_;
    Scene scene_;
    std::vector<Key> keys_;
    BuildParameters parameters_;
};

}  // namespace

TEST(TransportClamp, MaxGeometryTermIsOneOverTheFloatClampSquared) {
    BuildParameters p;
    EXPECT_EQ(maxGeometryTerm(p), kInfinity);
    p.clampDistance = 0.1;
    const float c = 0.1f;
    EXPECT_EQ(maxGeometryTerm(p), 1.0f / (c * c));
}

// Every tile comes in the order asked, with gatherTile's images and their
// RGBE chunks for exactly the non-black trees; the thread count changes nothing.
TEST_F(TransportTiles, TilesArriveInOrderAsGatherTileMakesThem) {
    const GatherInputs one = prepare(1), four = prepare(4);
    const std::vector<uint32_t> order = {5, 0, 3, 1, 4, 2};
    std::vector<GatheredTile> got;
    const GatherTotals totals = gatherTiles(four, parameters_.width, order, 100, 4, nullptr,
                                            [&](GatheredTile& t) { got.push_back(t); });
    ASSERT_EQ(got.size(), order.size());
    EXPECT_EQ(totals.tiles, order.size());
    uint64_t rays = 0;
    for (size_t i = 0; i < order.size(); ++i) {
        const GatheredTile& t = got[i];
        EXPECT_EQ(t.tileIndex, order[i]);
        TileImages expected;
        gatherTile(one.forest, one.gbuffer, *one.tracer, one.gather, static_cast<int>(order[i] % 3),
                   static_cast<int>(order[i] / 3), expected);
        ASSERT_EQ(t.images.rgb.size(), expected.rgb.size());
        EXPECT_EQ(std::memcmp(t.images.rgb.data(), expected.rgb.data(),
                              expected.rgb.size() * sizeof(glm::vec3)),
                  0);
        rays += t.images.occlusionRays;
        size_t nonBlack = 0;
        for (uint32_t tree = 0; tree < expected.nonBlack.size(); ++tree) {
            if (!expected.nonBlack[tree]) continue;
            ASSERT_LT(nonBlack, t.trees.size());
            EXPECT_EQ(t.trees[nonBlack], 100 + tree);
            ++nonBlack;
        }
        EXPECT_EQ(t.trees.size(), nonBlack);
        EXPECT_EQ(t.chunks.size(), nonBlack * cache::kChunkBytes);
    }
    EXPECT_EQ(totals.occlusionRays, rays);
}

TEST_F(TransportTiles, StopEndsBeforeTheNextTile) {
    const GatherInputs in = prepare(2);
    std::atomic<bool> stop{false};
    size_t seen = 0;
    const GatherTotals totals =
        gatherTiles(in, parameters_.width, {0, 1, 2, 3, 4, 5}, 0, 1, &stop, [&](GatheredTile&) {
            ++seen;
            stop = true;
        });
    EXPECT_EQ(totals.tiles, seen);
    EXPECT_LT(seen, 6u);
}
