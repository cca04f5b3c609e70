// The Embree wrapper: single, packet and stream queries agree, and the
// self-intersection rule holds on real geometry.
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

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

// The packet tests below run on every Embree ISA this CPU can run, whatever
// RELUME_EMBREE_ISA says, so that an AVX-512 machine also meets the 8- and
// 4-wide paths of a user's CPU.
std::vector<std::string> isasOfThisCpu() {
    std::vector<std::string> isas{"native"};
    for (const std::string& isa : RayTracer::embreeIsasOfThisCpu()) isas.push_back(isa);
    return isas;
}

TEST_F(CornellTracer, PacketsAndStreamsAgreeWithSingleRaysOnEveryIsa) {
    for (const std::string& isa : isasOfThisCpu()) {
        SCOPED_TRACE("RELUME_EMBREE_ISA=" + isa);
        const RayTracer tracer(scene_, isa);
        Rng rng(7, 0);
        const int n = 16 * 64;
        std::vector<Ray> stream(n);
        std::vector<bool> expected(n);
        RayPacket16 packet;
        packet.reset();
        int valid[16];
        int mismatches = 0;
        for (int i = 0; i < n; ++i) {
            glm::vec3 o(0.1f + 1.8f * rng.uniform(), 0.1f + 1.8f * rng.uniform(),
                        0.1f + 1.8f * rng.uniform());
            glm::vec3 d = sampleUniformSphere(rng.uniform(), rng.uniform());
            float tfar = 0.05f + 2.0f * rng.uniform();
            expected[static_cast<size_t>(i)] = tracer.occluded(o, d, tfar);
            const Ray r{o.x, o.y, o.z, 0.0f, d.x, d.y, d.z, 0.0f, tfar, ~0u, 0, 0};
            stream[static_cast<size_t>(i)] = r;
            const int lane = i % 16;
            packet.set(lane, r);
            valid[lane] = -1;
            if (lane == 15) {
                tracer.occluded16(valid, packet, i % 32 == 15);
                for (int k = 0; k < 16; ++k)
                    mismatches +=
                        (packet.tfar[k] < 0.0f) != expected[static_cast<size_t>(i - 15 + k)];
            }
        }
        tracer.occludedStream(stream.data(), stream.size(), false);
        for (int i = 0; i < n; ++i)
            mismatches +=
                (stream[static_cast<size_t>(i)].tfar < 0.0f) != expected[static_cast<size_t>(i)];
        EXPECT_EQ(mismatches, 0);
        int blocked = 0;
        for (bool b : expected) blocked += b;
        EXPECT_GT(blocked, n / 10);  // the test exercises both outcomes
        EXPECT_LT(blocked, n);
    }
}

// intersect16 finds every active lane's closest hit as intersect() does (the
// same triangle, t and barycentrics to float rounding: Embree's packet and
// single-ray kernels), reports no hit on an inactive lane, and gives an
// inactive lane's ray back as given, on every ISA this CPU runs.
TEST_F(CornellTracer, HitPacketsAgreeWithSingleRaysOnEveryIsa) {
    for (const std::string& isa : isasOfThisCpu()) {
        SCOPED_TRACE("RELUME_EMBREE_ISA=" + isa);
        const RayTracer tracer(scene_, isa);
        Rng rng(11, 0);
        HitPacket16 packet;
        packet.ray.reset();
        alignas(64) int valid[16];
        int hits = 0, misses = 0;
        for (int round = 0; round < 64; ++round) {
            Hit expected[16];
            for (int l = 0; l < 16; ++l) {
                const glm::vec3 o(0.1f + 1.8f * rng.uniform(), 0.1f + 1.8f * rng.uniform(),
                                  -0.5f + 2.4f * rng.uniform());
                const glm::vec3 d = sampleUniformSphere(rng.uniform(), rng.uniform());
                packet.ray.set(l,
                               Ray{o.x, o.y, o.z, 0.0f, d.x, d.y, d.z, 0.0f, kInfinity, ~0u, 0, 0});
                valid[l] = (round + l) % 5 == 0 ? 0 : -1;  // some lanes inactive
                expected[l] = tracer.intersect(o, d);
            }
            const RayPacket16 given = packet.ray;
            tracer.intersect16(valid, packet, round % 2 == 0);
            for (int l = 0; l < 16; ++l) {
                if (valid[l] != -1) {
                    EXPECT_EQ(packet.geomID[l], HitPacket16::kNoHit16);
                    EXPECT_EQ(packet.ray.tfar[l], given.tfar[l]);
                    EXPECT_EQ(packet.ray.tnear[l], given.tnear[l]);
                    continue;
                }
                const bool found = packet.geomID[l] != HitPacket16::kNoHit16;
                ASSERT_EQ(found, expected[l].found) << "round " << round << " lane " << l;
                if (!found) {
                    ++misses;
                    continue;
                }
                ++hits;
                EXPECT_EQ(packet.primID[l], expected[l].triangle);
                EXPECT_NEAR(packet.ray.tfar[l], expected[l].t, 1e-5f * (1.0f + expected[l].t));
                EXPECT_NEAR(packet.u[l], expected[l].b1, 1e-4f);
                EXPECT_NEAR(packet.v[l], expected[l].b2, 1e-4f);
            }
        }
        EXPECT_GT(hits, 100);  // both outcomes exercised (the box is open at z = 0)
        EXPECT_GT(misses, 10);
    }
}

// The wrapper's guarantee (ray_tracer.h): inactive lanes come back bit for bit
// as given, whatever they hold: rays that would be blocked, NaN, values
// Embree's check refuses, never-written garbage. Embree 3.13 itself writes
// them where it has no native 16-wide packets (it ignores the mask there).
TEST_F(CornellTracer, InactivePacketLanesComeBackAsGivenOnEveryIsa) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (const std::string& isa : isasOfThisCpu()) {
        SCOPED_TRACE("RELUME_EMBREE_ISA=" + isa);
        const RayTracer tracer(scene_, isa);
        for (int pattern = 0; pattern < 3; ++pattern) {
            RayPacket16 packet;
            packet.reset();
            int valid[16];
            for (int k = 0; k < 16; ++k) {
                // A ray straight down from the middle of the room: blocked by the floor.
                packet.set(k, Ray{1, 1, 1, 0, 0, -1, 0, 0, 5, ~0u, 0, 0});
                valid[k] = (pattern == 0 ? k % 2 : pattern == 1 ? k < 5 : k == 15) ? -1 : 0;
                if (valid[k] == -1) continue;
                if (k % 3 == 1) packet.dirX[k] = nan, packet.tfar[k] = 1e30f;
                if (k % 3 == 2) packet.orgY[k] = 7e22f, packet.tnear[k] = -3.0f;
            }
            RayPacket16 given;
            std::memcpy(&given, &packet, sizeof packet);
            tracer.occluded16(valid, packet, pattern != 1);
            for (int k = 0; k < 16; ++k) {
                if (valid[k] == -1) {
                    EXPECT_LT(packet.tfar[k], 0.0f) << "active lane " << k << " not blocked";
                    continue;
                }
                RayPacket16 laneOnly = given;
                laneOnly.set(k, Ray{packet.orgX[k], packet.orgY[k], packet.orgZ[k], packet.tnear[k],
                                    packet.dirX[k], packet.dirY[k], packet.dirZ[k], packet.time[k],
                                    packet.tfar[k], packet.mask[k], packet.id[k], packet.flags[k]});
                EXPECT_EQ(std::memcmp(&laneOnly, &given, sizeof given), 0)
                    << "inactive lane " << k << " changed (pattern " << pattern << ")";
            }
        }
    }
}

// The empty ray (shadowRay within ε of the light) reads as unblocked on every
// ISA, in packets and streams, even where a surface passes through its origin.
TEST_F(CornellTracer, TheEmptyRayIsUnblockedOnEveryIsa) {
    for (const std::string& isa : isasOfThisCpu()) {
        SCOPED_TRACE("RELUME_EMBREE_ISA=" + isa);
        const RayTracer tracer(scene_, isa);
        const glm::vec3 onFloor(0.3f, 0.0f, 0.3f);
        const Ray empty = tracer.shadowRay(onFloor, {0, 1, 0}, onFloor + glm::vec3(0, 1e-7f, 0));
        EXPECT_GT(empty.tnear, empty.tfar);
        EXPECT_TRUE(rayIsTraceable(empty));
        std::vector<Ray> stream(5, empty);
        tracer.occludedStream(stream.data(), stream.size(), true);
        for (const Ray& r : stream) EXPECT_EQ(r.tfar, kEmptyRayTfar);
        RayPacket16 packet;
        packet.reset();
        int valid[16];
        for (int k = 0; k < 16; ++k) packet.set(k, empty), valid[k] = -1;
        tracer.occluded16(valid, packet, true);
        for (int k = 0; k < 16; ++k) EXPECT_EQ(packet.tfar[k], kEmptyRayTfar) << k;
        EXPECT_TRUE(tracer.visible(onFloor, {0, 1, 0}, onFloor + glm::vec3(0, 1e-7f, 0)));
    }
}

// RELUME_EMBREE_ISA reaches Embree: the forced 8- and 4-wide devices have no
// native 16-wide packets (the path a user's AVX2 CPU takes), and a name Embree
// does not know is refused rather than silently run as SSE2.
TEST_F(CornellTracer, TheEmbreeIsaIsTheOneAskedFor) {
    for (const std::string& isa : isasOfThisCpu()) {
        const RayTracer tracer(scene_, isa);
        // 16-wide packets need AVX-512 (whether an avx512 device has them
        // depends on how Embree was built: not asserted).
        if (isa != "native" && isa != "avx512") {
            EXPECT_FALSE(tracer.nativePackets16()) << isa;
        }
    }
    try {
        RayTracer tracer(scene_, "avx3");
        FAIL() << "an unknown ISA was accepted";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find("RELUME_EMBREE_ISA=avx3: expected one of"),
                  std::string::npos)
            << e.what();
    }
}

#if defined(RELUME_CHECK_RAYS)
// A ray Embree would refuse never reaches it: the wrapper aborts naming the
// caller (this file) and the lane, on every query kind.
TEST_F(CornellTracer, AnUntraceableRayAbortsNamingItsCaller) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    const float nan = std::numeric_limits<float>::quiet_NaN();
    EXPECT_DEATH(tracer_->intersect({nan, 1, 1}, {0, -1, 0}),
                 "ray_tracer_test.cpp:[0-9]+ .*RayTracer::intersect an untraceable ray");
    EXPECT_DEATH(tracer_->occluded({1, 1, 1}, {0, 2e19f, 0}, 1.0f),
                 "ray_tracer_test.cpp:[0-9]+ .*RayTracer::occluded an untraceable ray");
    EXPECT_DEATH(tracer_->visible({1, 1, nan}, {0, 1, 0}, {1, 1.5f, 1}),
                 "ray_tracer_test.cpp:[0-9]+ .*RayTracer::visible an untraceable ray");
    EXPECT_DEATH(tracer_->visible({1, 1, 1}, {0, 1, 0}, {1, nan, 1}, {0, -1, 0}),
                 "ray_tracer_test.cpp:[0-9]+ .*RayTracer::visible an untraceable ray");
    RayPacket16 packet;
    packet.reset();
    int valid[16] = {};
    valid[9] = -1;
    packet.tfar[9] = nan;
    EXPECT_DEATH(
        tracer_->occluded16(valid, packet, true),
        "ray_tracer_test.cpp:[0-9]+ .*RayTracer::occluded16 an untraceable ray \\(lane 9\\)");
    std::vector<Ray> stream(3, Ray{1, 1, 1, 0, 0, -1, 0, 0, 5, ~0u, 0, 0});
    stream[2].orgZ = -std::numeric_limits<float>::infinity();
    EXPECT_DEATH(
        tracer_->occludedStream(stream.data(), stream.size(), false),
        "ray_tracer_test.cpp:[0-9]+ .*RayTracer::occludedStream an untraceable ray \\(lane 2\\)");
}
#endif

TEST(RayIsTraceable, IsEmbreesPredicate) {
    const float inf = std::numeric_limits<float>::infinity(),
                nan = std::numeric_limits<float>::quiet_NaN();
    EXPECT_TRUE(rayIsTraceable(0, 0, 0, 0, 0, 1, 0, inf));
    EXPECT_TRUE(rayIsTraceable(1.8e18f, -1.8e18f, 0, 0, 0, 1, -inf, inf));
    EXPECT_FALSE(rayIsTraceable(1.9e18f, 0, 0, 0, 0, 1, 0, 1));
    EXPECT_FALSE(rayIsTraceable(0, 0, 0, 0, -inf, 1, 0, 1));
    EXPECT_FALSE(rayIsTraceable(0, 0, 0, 0, 0, nan, 0, 1));
    EXPECT_FALSE(rayIsTraceable(0, 0, 0, 0, 0, 1, nan, 1));
    EXPECT_FALSE(rayIsTraceable(0, 0, 0, 0, 0, 1, 0, nan));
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
