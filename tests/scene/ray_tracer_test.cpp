// The Embree wrapper: single, packet and stream queries agree, and the
// self-intersection rule holds on real geometry.
#include <gtest/gtest.h>

#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;

namespace {

class CornellTracer : public ::testing::Test {
  protected:
    void SetUp() override {
        defaultCornellScene(4).write(dir_.file("box.gltf"));
        scene_ = loadGltf(dir_.file("box.gltf"));
        tracer_ = std::make_unique<RayTracer>(scene_);
    }
    // A random point on a random triangle, with its geometric normal.
    void randomSurfacePoint(Rng& rng, glm::vec3& p, glm::vec3& n, uint32_t& tri) const {
        tri = rng.below(static_cast<uint32_t>(scene_.triangleCount()));
        float u = rng.uniform(), v = rng.uniform();
        if (u + v > 1.0f) u = 1.0f - u, v = 1.0f - v;
        const glm::vec3* q = &scene_.positionsWorld[3 * tri];
        p = (1.0f - u - v) * q[0] + u * q[1] + v * q[2];
        n = glm::normalize(glm::cross(q[1] - q[0], q[2] - q[0]));
    }
    test::TempDir dir_;
    Scene scene_;
    std::unique_ptr<RayTracer> tracer_;
};

}  // namespace

TEST_F(CornellTracer, HitsTheFloorStraightBelow) {
    Hit h = tracer_->intersect({0.3f, 1.0f, 0.3f}, {0, -1, 0});
    ASSERT_TRUE(h.found);
    EXPECT_NEAR(h.t, 1.0f, 1e-5f);
    EXPECT_NEAR(std::abs(h.geometricNormal.y), 1.0f, 1e-6f);
    EXPECT_EQ(scene_.materials[scene_.materialOfTriangle[h.triangle]].name, "White");
    EXPECT_FALSE(tracer_->intersect({1, 1, -1}, {0, 0, -1}).found);  // out of the open side
}

TEST_F(CornellTracer, PacketsAndStreamsAgreeWithSingleRays) {
    Rng rng(7, 0);
    const int n = 16 * 64;
    std::vector<Ray> stream(n);
    std::vector<bool> expected(n);
    RayPacket16 packet{};
    int valid[16];
    int mismatches = 0;
    for (int i = 0; i < n; ++i) {
        glm::vec3 o(0.1f + 1.8f * rng.uniform(), 0.1f + 1.8f * rng.uniform(),
                    0.1f + 1.8f * rng.uniform());
        glm::vec3 d = sampleUniformSphere(rng.uniform(), rng.uniform());
        float tfar = 0.05f + 2.0f * rng.uniform();
        expected[static_cast<size_t>(i)] = tracer_->occluded(o, d, tfar);
        stream[static_cast<size_t>(i)] =
            Ray{o.x, o.y, o.z, 0.0f, d.x, d.y, d.z, 0.0f, tfar, ~0u, 0, 0};
        int lane = i % 16;
        packet.orgX[lane] = o.x, packet.orgY[lane] = o.y, packet.orgZ[lane] = o.z,
        packet.tnear[lane] = 0;
        packet.dirX[lane] = d.x, packet.dirY[lane] = d.y, packet.dirZ[lane] = d.z,
        packet.time[lane] = 0;
        packet.tfar[lane] = tfar, packet.mask[lane] = ~0u, packet.id[lane] = 0,
        packet.flags[lane] = 0;
        valid[lane] = -1;
        if (lane == 15) {
            tracer_->occluded16(valid, packet, false);
            for (int k = 0; k < 16; ++k)
                mismatches += (packet.tfar[k] < 0.0f) != expected[static_cast<size_t>(i - 15 + k)];
        }
    }
    tracer_->occludedStream(stream.data(), stream.size(), false);
    for (int i = 0; i < n; ++i)
        mismatches +=
            (stream[static_cast<size_t>(i)].tfar < 0.0f) != expected[static_cast<size_t>(i)];
    EXPECT_EQ(mismatches, 0);
    int blocked = 0;
    for (bool b : expected) blocked += b;
    EXPECT_GT(blocked, n / 10);  // the test exercises both outcomes
    EXPECT_LT(blocked, n);
}

TEST_F(CornellTracer, InactivePacketLanesAreUntouched) {
    RayPacket16 packet{};
    int valid[16];
    for (int k = 0; k < 16; ++k) {
        packet.orgX[k] = 1, packet.orgY[k] = 1, packet.orgZ[k] = 1;
        packet.dirY[k] = -1, packet.tfar[k] = 5, packet.mask[k] = ~0u;
        valid[k] = k % 2 ? -1 : 0;
    }
    tracer_->occluded16(valid, packet, true);
    for (int k = 0; k < 16; ++k) EXPECT_EQ(packet.tfar[k] < 0.0f, k % 2 == 1) << k;
}

// Rays leaving a surface point never re-hit their own triangle, even at
// grazing angles, when offset by the documented rule.
TEST_F(CornellTracer, OffsetRaysDoNotSelfIntersect) {
    Rng rng(11, 0);
    int selfHits = 0;
    const int n = 20000;
    for (int i = 0; i < n; ++i) {
        glm::vec3 p, ng;
        uint32_t tri;
        randomSurfacePoint(rng, p, ng, tri);
        // Either side, down to 0.06° from the surface.
        glm::vec3 side = rng.uniform() < 0.5f ? ng : -ng;
        glm::vec3 d = sampleCosineHemisphere(side, rng.uniform(), rng.uniform());
        if (i % 4 == 0) d = glm::normalize(d - glm::dot(d, side) * side * 0.999f);
        Hit h = tracer_->intersect(tracer_->offsetAlong(p, ng, d), d);
        selfHits += h.found && h.triangle == tri;
    }
    EXPECT_EQ(selfHits, 0);
}

// Two points of the room's inner surfaces see each other unless a block is in
// between: shadow rays between points on the floor and the back wall near
// their shared edge are not blocked by either surface.
TEST_F(CornellTracer, VisibilityAcrossACornerIsNotBlockedByTheEndpoints) {
    Rng rng(5, 0);
    int blocked = 0;
    for (int i = 0; i < 2000; ++i) {
        float x = 0.05f + 0.2f * rng.uniform();  // left of both blocks
        glm::vec3 onFloor(x, 0.0f, 2.0f - 1e-3f * (1 + rng.uniform()));
        glm::vec3 onWall(x + 0.01f * rng.uniform(), 1e-3f * (1 + rng.uniform()), 2.0f);
        blocked += !tracer_->visible(onFloor, {0, 1, 0}, onWall, {0, 0, -1});
        blocked += !tracer_->visible(onWall, {0, 0, -1}, onFloor, {0, 1, 0});
    }
    EXPECT_EQ(blocked, 0);
    // And a real occluder does block: the ceiling above the tall block's top.
    EXPECT_FALSE(tracer_->visible({1.32f, 0.0f, 1.35f}, {0, 1, 0}, {1.32f, 1.9f, 1.35f}));
}

TEST_F(CornellTracer, EpsilonScalesWithTheScene) {
    // M = max(|corner|, diagonal) = diagonal of the 2 m cube = 2√3.
    EXPECT_NEAR(tracer_->epsilon(), kSelfIntersectionScale * 2.0f * std::sqrt(3.0f), 1e-9f);
}
