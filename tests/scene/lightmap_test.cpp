// rasterizeLightmap (scene/lightmap.h): texel centres owned by exactly one
// triangle (shared edges included, either winding in UV space), the point
// each texel stands for, dilation to the nearest point of the chart, overlap
// counted, bad arguments refused. Scenes built in memory; exact expectations
// (the texel centres and the world points are affine images of each other).
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "relume/scene/lightmap.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

// Triangles of a world-space quad in z = 0 whose lightmap UV is (x, y) / size:
// world point = UV · size, so that every texel's expected point is known.
Scene quadScene(const std::vector<std::vector<glm::vec2>>& uvTriangles, float size) {
    Scene s;
    s.sourcePath = "quad";
    s.materials.resize(1);
    for (const auto& tri : uvTriangles) {
        for (const glm::vec2& uv : tri) {
            s.positionsWorld.push_back(glm::vec3(uv * size, 0.0f));
            s.texcoords.push_back(glm::vec2(0.0f));
            s.lightmapTexcoords.push_back(uv);
        }
        s.materialOfTriangle.push_back(0);
    }
    return s;
}

void expectNear(const glm::vec3& a, const glm::vec3& b, float tolerance) {
    EXPECT_NEAR(a.x, b.x, tolerance);
    EXPECT_NEAR(a.y, b.y, tolerance);
    EXPECT_NEAR(a.z, b.z, tolerance);
}

TEST(Lightmap, ASquareCoversEveryTexelOnceWhateverTheWinding) {
    for (const bool reversed : {false, true}) {
        // Two triangles sharing the diagonal, on which 6 of a 6 × 6 atlas'
        // centres lie; reversed: both wound the other way.
        std::vector<std::vector<glm::vec2>> tris = {{{0, 0}, {1, 0}, {1, 1}},
                                                    {{0, 0}, {1, 1}, {0, 1}}};
        if (reversed)
            for (auto& t : tris) std::swap(t[1], t[2]);
        const Scene s = quadScene(tris, 2.0f);
        for (const auto& [w, h] : {std::pair<uint32_t, uint32_t>{6, 6}, {8, 4}}) {
            SCOPED_TRACE(std::to_string(w) + "×" + std::to_string(h) +
                         (reversed ? ", reversed" : ""));
            const LightmapTexels t = rasterizeLightmap(s, w, h, 2);
            EXPECT_EQ(t.covered, uint64_t{w} * h);
            EXPECT_EQ(t.overlapping, 0u);
            EXPECT_EQ(t.padded, 0u);
            uint64_t ofFirst = 0;
            for (uint32_t y = 0; y < h; ++y)
                for (uint32_t x = 0; x < w; ++x) {
                    const LightmapTexel& texel = t.at(x, y);
                    ASSERT_LT(texel.triangle, 2u);
                    EXPECT_FALSE(texel.padding);
                    ofFirst += texel.triangle == 0;
                    expectNear(texel.positionWorld,
                               glm::vec3(2.0f * (x + 0.5f) / w, 2.0f * (y + 0.5f) / h, 0.0f),
                               1e-6f);
                    EXPECT_FLOAT_EQ(std::abs(texel.normalWorld.z), 1.0f);
                }
            EXPECT_GT(ofFirst, 0u);
            EXPECT_LT(ofFirst, uint64_t{w} * h);
        }
    }
}

TEST(Lightmap, PaddingTakesTheNearestPointOfTheChart) {
    const Scene s = quadScene({{{0.26f, 0.26f}, {0.76f, 0.26f}, {0.26f, 0.76f}}}, 1.0f);
    const uint32_t n = 16;
    const LightmapTexels t = rasterizeLightmap(s, n, n, 2);
    // Covered: the centres inside the triangle, counted here by its three
    // half-planes (u ≥ 0.26, v ≥ 0.26, u + v ≤ 1.02; no centre on an edge).
    uint64_t inside = 0;
    for (uint32_t y = 0; y < n; ++y)
        for (uint32_t x = 0; x < n; ++x) {
            const double u = (x + 0.5) / n, v = (y + 0.5) / n;
            const bool in = u > 0.26 && v > 0.26 && u + v < 1.02;
            inside += in;
            const LightmapTexel& texel = t.at(x, y);
            if (in) {
                EXPECT_EQ(texel.triangle, 0u) << x << ", " << y;
                EXPECT_FALSE(texel.padding);
            }
        }
    EXPECT_EQ(t.covered, inside);
    EXPECT_GT(t.padded, 0u);
    EXPECT_EQ(t.overlapping, 0u);
    // Left of the chart, one and two texels out: the nearest point of its
    // left edge (u = 0.26), at the texel's own v.
    for (const uint32_t x : {3u, 2u}) {
        const LightmapTexel& texel = t.at(x, 8);
        ASSERT_EQ(texel.triangle, 0u) << x;
        EXPECT_TRUE(texel.padding);
        expectNear(texel.positionWorld, glm::vec3(0.26f, 8.5f / n, 0.0f), 1e-6f);
        EXPECT_GE(texel.barycentric.x, 0.0f);
        EXPECT_GE(texel.barycentric.y, 0.0f);
        EXPECT_LE(texel.barycentric.x + texel.barycentric.y, 1.0f + 1e-6f);
    }
    // Three texels out: beyond the padding, no surface.
    EXPECT_EQ(t.at(1, 8).triangle, LightmapTexel::kNone);
    EXPECT_EQ(t.at(0, 0).triangle, LightmapTexel::kNone);
    // Without padding, nothing is dilated.
    const LightmapTexels bare = rasterizeLightmap(s, n, n, 0);
    EXPECT_EQ(bare.padded, 0u);
    EXPECT_EQ(bare.covered, inside);
    EXPECT_EQ(bare.at(3, 8).triangle, LightmapTexel::kNone);
}

TEST(Lightmap, OverlappingChartsAreCountedAndTheFirstTriangleKeepsTheTexel) {
    const std::vector<glm::vec2> tri = {{0.1f, 0.1f}, {0.9f, 0.1f}, {0.1f, 0.9f}};
    const LightmapTexels t = rasterizeLightmap(quadScene({tri, tri}, 1.0f), 10, 10, 1);
    EXPECT_GT(t.covered, 0u);
    EXPECT_EQ(t.overlapping, t.covered);
    for (const LightmapTexel& texel : t.texels)
        if (texel.triangle != LightmapTexel::kNone) {
            EXPECT_EQ(texel.triangle, 0u);
        }
    // A triangle of no area in UV space covers nothing.
    const LightmapTexels flat =
        rasterizeLightmap(quadScene({{{0.2f, 0.2f}, {0.8f, 0.8f}, {0.5f, 0.5f}}}, 1.0f), 10, 10, 1);
    EXPECT_EQ(flat.covered, 0u);
    EXPECT_EQ(flat.padded, 0u);
}

TEST(Lightmap, BadArgumentsAreRefusedInOneLine) {
    const Scene s = quadScene({{{0, 0}, {1, 0}, {1, 1}}}, 1.0f);
    Scene noUvs = s;
    noUvs.lightmapTexcoords.clear();
    struct Case {
        const Scene* scene;
        uint32_t w, h, padding;
        const char* message;
    };
    for (const Case& c : {Case{&noUvs, 4, 4, 2, "quad: the scene has no lightmap UVs"},
                          Case{&s, 0, 4, 2, "lightmap size 0×4: each side must be 1 to 16384"},
                          Case{&s, 4, 16385, 2, "lightmap size 4×16385"},
                          Case{&s, 4, 4, 65, "lightmap padding 65 texels: at most 64"}}) {
        try {
            rasterizeLightmap(*c.scene, c.w, c.h, c.padding);
            ADD_FAILURE() << c.message << ": accepted";
        } catch (const std::invalid_argument& e) {
            const std::string what = e.what();
            EXPECT_NE(what.find(c.message), std::string::npos) << what;
            EXPECT_EQ(what.find('\n'), std::string::npos) << what;
        }
    }
}

}  // namespace
}  // namespace relume
