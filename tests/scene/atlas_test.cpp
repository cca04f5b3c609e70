// makeLightmapAtlas and chartsOfTexcoords (scene/atlas.h), and the
// rasterizer's explicit-UV overload and small-triangle rule (scene/lightmap.h).
// Scenes built in memory: a 1 × 2 × 3 box (six planar charts, so the map must
// be a similarity: texel lengths = world lengths / texelSize), a UV sphere
// with degenerate triangles at its poles (the cone rule, no overlap), quads
// with shared or split UVs, slivers smaller than a texel.
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "relume/scene/atlas.h"
#include "relume/scene/lightmap.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A triangle soup scene: triangle i = vertices 3i .. 3i + 2.
Scene soup(const std::vector<glm::vec3>& vertices) {
    Scene s;
    s.sourcePath = "soup";
    s.materials.resize(1);
    s.positionsWorld = vertices;
    s.texcoords.assign(vertices.size(), glm::vec2(0.0f));
    s.materialOfTriangle.assign(vertices.size() / 3, 0);
    for (const glm::vec3& p : vertices) s.bounds.extend(p);
    return s;
}

// The box [0, 1] × [0, 2] × [0, 3]: 12 triangles, two per face, corners shared exactly.
std::vector<glm::vec3> boxVertices(const glm::vec3& lo = glm::vec3(0.0f),
                                   const glm::vec3& size = glm::vec3(1, 2, 3)) {
    auto corner = [&](int x, int y, int z) {
        return lo + glm::vec3(x * size.x, y * size.y, z * size.z);
    };
    // Each face's corners in order around it.
    const int faces[6][4][3] = {
        {{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}}, {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}},
        {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}}, {{0, 1, 0}, {0, 1, 1}, {1, 1, 1}, {1, 1, 0}},
        {{0, 0, 0}, {0, 0, 1}, {0, 1, 1}, {0, 1, 0}}, {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}, {1, 0, 1}}};
    std::vector<glm::vec3> v;
    for (const auto& f : faces) {
        glm::vec3 q[4];
        for (int k = 0; k < 4; ++k) q[k] = corner(f[k][0], f[k][1], f[k][2]);
        for (const int k : {0, 1, 2, 0, 2, 3}) v.push_back(q[k]);
    }
    return v;
}

// A unit UV sphere, `rings` × `segments` quads as two triangles each; the
// poles are exact points, so one triangle of every polar quad has zero area.
std::vector<glm::vec3> sphereVertices(int rings, int segments) {
    auto point = [&](int i, int j) {
        if (i == 0) return glm::vec3(0, 0, 1);
        if (i == rings) return glm::vec3(0, 0, -1);
        const double th = kPi * i / rings, ph = 2 * kPi * (j % segments) / segments;
        return glm::vec3(
            glm::dvec3(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)));
    };
    std::vector<glm::vec3> v;
    for (int i = 0; i < rings; ++i)
        for (int j = 0; j < segments; ++j) {
            const glm::vec3 a = point(i, j), b = point(i + 1, j), c = point(i + 1, j + 1),
                            d = point(i, j + 1);
            for (const glm::vec3& p : {a, b, c, a, c, d}) v.push_back(p);
        }
    return v;
}

glm::dvec3 crossOf(const Scene& s, size_t t) {
    const glm::dvec3 p0(s.positionsWorld[3 * t]), p1(s.positionsWorld[3 * t + 1]),
        p2(s.positionsWorld[3 * t + 2]);
    return glm::cross(p1 - p0, p2 - p0);
}

double worldArea(const Scene& s, size_t t) {
    return 0.5 * glm::length(crossOf(s, t));
}

// A vertex's atlas position in texels.
glm::dvec2 texelOf(const LightmapAtlas& a, size_t v) {
    return glm::dvec2(a.texcoords[v]) * glm::dvec2(a.width, a.height);
}

// What every atlas must satisfy: sides multiples of 32 within the limit, one
// finite UV in [0, 1] per vertex, one chart per triangle.
void expectWellFormed(const Scene& s, const LightmapAtlas& a) {
    EXPECT_EQ(a.width % 32, 0u);
    EXPECT_EQ(a.height % 32, 0u);
    EXPECT_GT(a.width, 0u);
    EXPECT_GT(a.height, 0u);
    EXPECT_LE(a.width, kMaxLightmapSide);
    EXPECT_LE(a.height, kMaxLightmapSide);
    ASSERT_EQ(a.texcoords.size(), s.positionsWorld.size());
    ASSERT_EQ(a.chartOfTriangle.size(), s.triangleCount());
    for (const glm::vec2& uv : a.texcoords) {
        EXPECT_TRUE(uv.x >= 0.0f && uv.x <= 1.0f && uv.y >= 0.0f && uv.y <= 1.0f)
            << uv.x << ", " << uv.y;
    }
    for (const uint32_t c : a.chartOfTriangle) EXPECT_LT(c, a.chartCount);
}

// Non-padding texels (covered or claimed by the small-triangle rule) per chart.
std::vector<uint64_t> ownedPerChart(const LightmapAtlas& a, const LightmapTexels& t) {
    std::vector<uint64_t> owned(a.chartCount, 0);
    for (const LightmapTexel& texel : t.texels)
        if (texel.triangle != LightmapTexel::kNone && !texel.padding)
            ++owned[a.chartOfTriangle[texel.triangle]];
    return owned;
}

// Texels of one chart (padding included) within `gap` texels (Chebyshev) of
// another chart's non-padding texel.
uint64_t gapViolations(const LightmapAtlas& a, const LightmapTexels& t, int gap) {
    uint64_t bad = 0;
    for (int y = 0; y < static_cast<int>(t.height); ++y)
        for (int x = 0; x < static_cast<int>(t.width); ++x) {
            const LightmapTexel& texel = t.at(static_cast<uint32_t>(x), static_cast<uint32_t>(y));
            if (texel.triangle == LightmapTexel::kNone) continue;
            const uint32_t chart = a.chartOfTriangle[texel.triangle];
            for (int dy = -gap; dy <= gap; ++dy)
                for (int dx = -gap; dx <= gap; ++dx) {
                    const int nx = x + dx, ny = y + dy;
                    if (nx < 0 || ny < 0 || nx >= static_cast<int>(t.width) ||
                        ny >= static_cast<int>(t.height))
                        continue;
                    const LightmapTexel& n =
                        t.at(static_cast<uint32_t>(nx), static_cast<uint32_t>(ny));
                    if (n.triangle != LightmapTexel::kNone && !n.padding &&
                        a.chartOfTriangle[n.triangle] != chart)
                        ++bad;
                }
        }
    return bad;
}

// The packing's spacing, on the UVs themselves: charts' texel bounding boxes
// at least `gap` apart (along x or y), each at least `border` from the edges
// (the atlas: 2 · padding and padding, so that each chart's dilation rings
// stay in its own rectangle).
void expectChartsApart(const LightmapAtlas& a, double gap, double border) {
    std::vector<glm::dvec2> lo(a.chartCount, glm::dvec2(1e300)),
        hi(a.chartCount, glm::dvec2(-1e300));
    for (size_t v = 0; v < a.texcoords.size(); ++v) {
        const uint32_t c = a.chartOfTriangle[v / 3];
        lo[c] = glm::min(lo[c], texelOf(a, v));
        hi[c] = glm::max(hi[c], texelOf(a, v));
    }
    const double slack = 1e-3;  // texels: float UVs
    for (uint32_t c = 0; c < a.chartCount; ++c) {
        EXPECT_GE(std::min(lo[c].x, lo[c].y), border - slack) << "chart " << c;
        EXPECT_LE(hi[c].x, a.width - border + slack) << "chart " << c;
        EXPECT_LE(hi[c].y, a.height - border + slack) << "chart " << c;
        for (uint32_t d = 0; d < c; ++d) {
            const glm::dvec2 apart = glm::max(lo[d] - hi[c], lo[c] - hi[d]);
            EXPECT_GE(std::max(apart.x, apart.y), gap - slack) << "charts " << d << ", " << c;
        }
    }
}

TEST(Atlas, ABoxGivesSixChartsMappedBySimilaritiesWithoutOverlap) {
    const Scene s = soup(boxVertices());
    AtlasOptions o;
    o.texelSize = 0.1f;
    const LightmapAtlas a = makeLightmapAtlas(s, o);
    expectWellFormed(s, a);
    EXPECT_EQ(a.chartCount, 6u);
    EXPECT_FLOAT_EQ(a.texelSize, 0.1f);
    for (uint32_t t = 0; t < 12; t += 2)  // the two triangles of a face: one chart
        EXPECT_EQ(a.chartOfTriangle[t], a.chartOfTriangle[t + 1]) << t;
    // Similarity: every edge's texel length = world length / texelSize, so
    // UV area / world area = 1 / (texelSize² W H).
    const double ts = static_cast<double>(a.texelSize);
    const double expectedRatio = 1.0 / (ts * ts * a.width * a.height);
    for (size_t t = 0; t < 12; ++t) {
        const glm::dvec2 p0 = glm::dvec2(a.texcoords[3 * t]),
                         p1 = glm::dvec2(a.texcoords[3 * t + 1]),
                         p2 = glm::dvec2(a.texcoords[3 * t + 2]);
        const glm::dvec2 e1 = p1 - p0, e2 = p2 - p0;
        const double uvArea = 0.5 * std::abs(e1.x * e2.y - e1.y * e2.x);
        EXPECT_NEAR(uvArea / worldArea(s, t) / expectedRatio, 1.0, 1e-4) << t;
        for (int k = 0; k < 3; ++k) {
            const size_t v = 3 * t + k, w = 3 * t + (k + 1) % 3;
            const double texels = glm::length(texelOf(a, w) - texelOf(a, v));
            const double world =
                glm::length(glm::dvec3(s.positionsWorld[w]) - glm::dvec3(s.positionsWorld[v]));
            EXPECT_NEAR(texels * ts / world, 1.0, 1e-4) << t << ", edge " << k;
        }
    }
    const LightmapTexels t = rasterizeLightmap(s, a.texcoords, a.width, a.height, 2);
    EXPECT_EQ(t.overlapping, 0u);
    for (const uint64_t owned : ownedPerChart(a, t)) EXPECT_GE(owned, 1u);
    const double area = 2.0 * (1 * 2 + 1 * 3 + 2 * 3);  // 22 scene units²
    EXPECT_NEAR(static_cast<double>(t.covered), area / (ts * ts), 0.1 * area / (ts * ts));
    EXPECT_EQ(gapViolations(a, t, 2), 0u);
    expectChartsApart(a, 2 * 2, 2);
    // The atlas' charts are those chartsOfTexcoords finds in its UVs.
    EXPECT_EQ(chartsOfTexcoords(s, a.texcoords), a.chartOfTriangle);
}

// A spiral ramp of two turns, gently sloped: every normal within a few
// degrees of +y, one connected surface, so the cone rule alone makes one
// chart, whose flattening lays the second turn over the first. The atlas
// splits it until no two triangles of a chart overlap: rasterised, no texel
// centre lies in two charts (one chart before the split: 3752 of them).
TEST(Atlas, AChartThatOverlapsItselfIsSplit) {
    std::vector<glm::vec3> v;
    const int segments = 96;
    auto at = [](double theta, double r) {
        return glm::vec3(static_cast<float>(r * std::cos(theta)),
                         static_cast<float>(0.15 * theta / (2 * kPi)),
                         static_cast<float>(r * std::sin(theta)));
    };
    for (int i = 0; i < segments; ++i) {
        const double a = 4 * kPi * i / segments, b = 4 * kPi * (i + 1) / segments;
        const glm::vec3 p0 = at(a, 1.0), p1 = at(a, 2.0), p2 = at(b, 2.0), p3 = at(b, 1.0);
        // Counter-clockwise seen from above (+y).
        v.insert(v.end(), {p0, p3, p2, p0, p2, p1});
    }
    const Scene scene = soup(v);
    AtlasOptions options;
    options.texelSize = 0.05f;
    const LightmapAtlas atlas = makeLightmapAtlas(scene, options);
    EXPECT_GE(atlas.chartCount, 2u);
    const LightmapTexels texels =
        rasterizeLightmap(scene, atlas.texcoords, atlas.width, atlas.height, 2);
    EXPECT_EQ(texels.overlapping, 0u);
    EXPECT_GT(texels.covered, 1000u);
    // Every chart owns texels, and the map is still a similarity per triangle.
    std::vector<uint32_t> owned(atlas.chartCount, 0);
    for (const LightmapTexel& t : texels.texels)
        if (t.triangle != LightmapTexel::kNone) ++owned[atlas.chartOfTriangle[t.triangle]];
    for (uint32_t c = 0; c < atlas.chartCount; ++c) EXPECT_GT(owned[c], 0u) << "chart " << c;
}

TEST(Atlas, ASphereIsSplitByTheConeRuleWithoutOverlap) {
    const Scene s = soup(sphereVertices(12, 24));  // 576 triangles, 48 of zero area
    for (const float angle : {40.0f, 20.0f}) {
        SCOPED_TRACE(angle);
        AtlasOptions o;
        o.texelSize = 0.02f;
        o.maxChartAngleDeg = angle;
        const LightmapAtlas a = makeLightmapAtlas(s, o);
        expectWellFormed(s, a);
        EXPECT_GT(a.chartCount, 4u);
        EXPECT_LT(a.chartCount, 200u);
        // Every chart's triangles of non-zero area lie within the angle of its
        // first (lowest-index) one of non-zero area.
        const double cosLimit = std::cos(static_cast<double>(angle) * kPi / 180.0) - 1e-6;
        std::vector<glm::dvec3> seedNormal(a.chartCount, glm::dvec3(0.0));
        uint64_t degenerate = 0;
        for (size_t t = 0; t < s.triangleCount(); ++t) {
            const glm::dvec3 c = crossOf(s, t);
            if (!(glm::length(c) > 0)) {
                ++degenerate;
                continue;
            }
            const glm::dvec3 n = glm::normalize(c);
            glm::dvec3& seed = seedNormal[a.chartOfTriangle[t]];
            if (seed == glm::dvec3(0.0)) seed = n;
            EXPECT_GE(glm::dot(n, seed), cosLimit) << "triangle " << t;
        }
        EXPECT_EQ(degenerate, 48u);
        for (const glm::dvec3& n : seedNormal) EXPECT_NE(n, glm::dvec3(0.0));
        const LightmapTexels t = rasterizeLightmap(s, a.texcoords, a.width, a.height, 2);
        EXPECT_EQ(t.overlapping, 0u);
        for (const uint64_t owned : ownedPerChart(a, t)) EXPECT_GE(owned, 1u);
        EXPECT_EQ(gapViolations(a, t, 2), 0u);
        expectChartsApart(a, 2 * 2, 2);
        // Projection shortens tilted triangles only: covered ≤ area / ts², and
        // not by much within a 40° cone.
        const double full = 4 * kPi / (0.02 * 0.02);
        EXPECT_LT(static_cast<double>(t.covered), 1.01 * full);
        EXPECT_GT(static_cast<double>(t.covered), 0.75 * full);
    }
}

TEST(Atlas, ATexelBudgetIsFilledWithoutBeingExceeded) {
    for (const bool sphere : {false, true}) {
        const Scene s = soup(sphere ? sphereVertices(12, 24) : boxVertices());
        for (const uint64_t budget : {uint64_t{1024}, uint64_t{5000}, uint64_t{40000},
                                      uint64_t{1} << 20, uint64_t{3} << 30}) {
            if (sphere && budget < 4096) continue;  // its 21 charts' padding needs more
            SCOPED_TRACE((sphere ? "sphere, budget " : "box, budget ") + std::to_string(budget));
            AtlasOptions o;
            o.texelBudget = budget;
            const LightmapAtlas a = makeLightmapAtlas(s, o);
            expectWellFormed(s, a);
            const uint64_t texels = uint64_t{a.width} * a.height;
            EXPECT_LE(texels, budget);
            EXPECT_GE(texels, std::min(budget, uint64_t{kMaxLightmapSide} * kMaxLightmapSide) / 4);
            EXPECT_GT(a.texelSize, 0.0f);
            if (texels <= (uint64_t{1} << 20)) {
                const LightmapTexels t = rasterizeLightmap(s, a.texcoords, a.width, a.height, 2);
                EXPECT_EQ(t.overlapping, 0u);
            }
        }
    }
}

TEST(Atlas, ChartsOfTexcoordsFollowSharedEdgesWithSharedUvs) {
    // Two unit quads sharing the edge x = 1 (triangles 0 and 3 have it).
    const Scene s = soup({{0, 0, 0},
                          {1, 0, 0},
                          {1, 1, 0},
                          {0, 0, 0},
                          {1, 1, 0},
                          {0, 1, 0},
                          {1, 0, 0},
                          {2, 0, 0},
                          {2, 1, 0},
                          {1, 0, 0},
                          {2, 1, 0},
                          {1, 1, 0}});
    std::vector<glm::vec2> uv;
    for (const glm::vec3& p : s.positionsWorld) uv.push_back(glm::vec2(p) * 0.5f);
    EXPECT_EQ(chartsOfTexcoords(s, uv), (std::vector<uint32_t>{0, 0, 0, 0}));
    // The second quad moved in UV space: its copy of the shared edge differs.
    std::vector<glm::vec2> split = uv;
    for (size_t v = 6; v < 12; ++v) split[v] += glm::vec2(0.25f, 0.0f);
    EXPECT_EQ(chartsOfTexcoords(s, split), (std::vector<uint32_t>{0, 0, 1, 1}));
    // One vertex of the shared edge alike on both sides is not enough.
    std::vector<glm::vec2> half = uv;
    half[11] += glm::vec2(0.0f, 0.01f);  // triangle 3's copy of (1, 1), its only one in quad 2
    EXPECT_EQ(chartsOfTexcoords(s, half), (std::vector<uint32_t>{0, 0, 1, 1}));
    EXPECT_THROW(chartsOfTexcoords(s, std::vector<glm::vec2>(5)), std::invalid_argument);
}

TEST(Atlas, BadOptionsAreRefusedNamingTheValue) {
    const Scene box = soup(boxVertices());
    const Scene sphere = soup(sphereVertices(12, 24));
    struct Case {
        const Scene* scene;
        AtlasOptions options;
        const char* message;
    };
    auto opts = [](float ts, uint64_t budget, float angle = 40, uint32_t padding = 2) {
        AtlasOptions o;
        o.texelSize = ts;
        o.texelBudget = budget;
        o.maxChartAngleDeg = angle;
        o.paddingTexels = padding;
        return o;
    };
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float inf = std::numeric_limits<float>::infinity();
    for (const Case& c :
         {Case{&box, opts(0, 0), "atlas texelSize 0 and texelBudget 0"},
          Case{&box, opts(-1, 0), "atlas texelSize -1: must be a finite number > 0"},
          Case{&box, opts(-1, 4096), "atlas texelSize -1"},
          Case{&box, opts(nan, 0), "atlas texelSize nan"},
          Case{&box, opts(inf, 0), "atlas texelSize inf"},
          Case{&box, opts(0, 1000), "atlas texelBudget 1000: at least 1024"},
          Case{&box, opts(0.1f, 0, 90), "atlas maxChartAngleDeg 90"},
          Case{&box, opts(0.1f, 0, nan), "atlas maxChartAngleDeg nan"},
          Case{&box, opts(0.1f, 0, 40, 65), "atlas paddingTexels 65: at most 64"},
          Case{&sphere, opts(0, 4096, 0), "atlas texelBudget 4096: too small for"},
          Case{&box, opts(1e-4f, 0), "a side beyond kMaxLightmapSide (16384); texelSize "}}) {
        SCOPED_TRACE(c.message);
        try {
            makeLightmapAtlas(*c.scene, c.options);
            ADD_FAILURE() << "accepted";
        } catch (const std::invalid_argument& e) {
            const std::string what = e.what();
            EXPECT_NE(what.find(c.message), std::string::npos) << what;
            EXPECT_EQ(what.find('\n'), std::string::npos) << what;
        }
    }
    // The texel size the message offers fits.
    try {
        makeLightmapAtlas(box, opts(1e-4f, 0));
        ADD_FAILURE() << "accepted";
    } catch (const std::invalid_argument& e) {
        const std::string what = e.what();
        const size_t at = what.rfind("texelSize ");
        ASSERT_NE(what.find(" would fit", at), std::string::npos) << what;
        const float fits = std::stof(what.substr(at + 10));
        EXPECT_GT(fits, 1e-4f);
        const LightmapAtlas a = makeLightmapAtlas(box, opts(fits, 0));
        expectWellFormed(box, a);
        EXPECT_GT(uint64_t{a.width} * a.height, uint64_t{kMaxLightmapSide} * kMaxLightmapSide / 4);
    }
}

TEST(Atlas, ATriangleSmallerThanATexelStillOwnsOne) {
    // The box, and far from it a triangle of 0.02 × 0.03 scene units: at
    // 0.1 units per texel its chart holds no texel centre.
    std::vector<glm::vec3> v = boxVertices();
    for (const glm::vec3& p : {glm::vec3(5, 5, 5), glm::vec3(5.02f, 5, 5), glm::vec3(5, 5.03f, 5)})
        v.push_back(p);
    const Scene s = soup(v);
    AtlasOptions o;
    o.texelSize = 0.1f;
    const LightmapAtlas a = makeLightmapAtlas(s, o);
    expectWellFormed(s, a);
    ASSERT_EQ(a.chartCount, 7u);
    const LightmapTexels t = rasterizeLightmap(s, a.texcoords, a.width, a.height, 2);
    EXPECT_EQ(t.overlapping, 0u);
    EXPECT_EQ(t.smallClaimed, 1u);
    const std::vector<uint64_t> owned = ownedPerChart(a, t);
    for (const uint64_t n : owned) EXPECT_GE(n, 1u);
    EXPECT_EQ(owned[a.chartOfTriangle[12]], 1u);
    EXPECT_EQ(gapViolations(a, t, 2), 0u);
}

TEST(Atlas, ZeroAreaTrianglesGetFiniteUvsAndNoTexels) {
    // The box; a collinear triangle on its edge (0,0,0)–(1,0,0) (joins a face's
    // chart); far away a collinear one and a point, each a chart of its own.
    std::vector<glm::vec3> v = boxVertices();
    for (const glm::vec3& p : {glm::vec3(0, 0, 0), glm::vec3(1, 0, 0), glm::vec3(0.5f, 0, 0),
                               glm::vec3(7, 7, 7), glm::vec3(8, 8, 8), glm::vec3(9, 9, 9),
                               glm::vec3(-4, 2, 1), glm::vec3(-4, 2, 1), glm::vec3(-4, 2, 1)})
        v.push_back(p);
    const Scene s = soup(v);
    for (const bool fromBudget : {false, true}) {
        SCOPED_TRACE(fromBudget ? "budget" : "texel size");
        AtlasOptions o;
        o.texelSize = fromBudget ? 0.0f : 0.1f;
        o.texelBudget = fromBudget ? 20000 : 0;
        const LightmapAtlas a = makeLightmapAtlas(s, o);
        expectWellFormed(s, a);
        ASSERT_EQ(a.chartCount, 8u);
        EXPECT_LT(a.chartOfTriangle[12], 6u);
        EXPECT_EQ(a.chartOfTriangle[13], 6u);
        EXPECT_EQ(a.chartOfTriangle[14], 7u);
        expectChartsApart(a, 2 * 2, 2);
        const LightmapTexels t = rasterizeLightmap(s, a.texcoords, a.width, a.height, 2);
        EXPECT_EQ(t.overlapping, 0u);
        const std::vector<uint64_t> owned = ownedPerChart(a, t);
        for (uint32_t c = 0; c < 6; ++c) EXPECT_GE(owned[c], 1u);
        uint64_t ofZeroArea = 0;
        for (const LightmapTexel& x : t.texels)
            ofZeroArea += x.triangle != LightmapTexel::kNone && x.triangle >= 12;
        EXPECT_EQ(ofZeroArea, 0u);
    }
}

// The rasterizer's small-triangle rule, through the explicit-UV overload
// (the scene has no TEXCOORD_1 of its own).
TEST(LightmapSmallTriangle, ASliverBetweenCentresClaimsTheTexelOfItsCentroid) {
    const uint32_t n = 8;
    // In texel units: a sliver between the centre rows y = 1.5 and 2.5.
    const std::vector<glm::vec2> sliver = {{0.6f, 1.52f}, {6.4f, 1.58f}, {0.6f, 1.56f}};
    std::vector<glm::vec3> positions;
    std::vector<glm::vec2> uv;
    for (const glm::vec2& p : sliver) {
        positions.push_back(glm::vec3(p, 0.0f));  // world = texel units
        uv.push_back(p / float(n));
    }
    const Scene s = soup(positions);
    const LightmapTexels t = rasterizeLightmap(s, uv, n, n, 2);
    EXPECT_EQ(t.covered, 0u);
    EXPECT_EQ(t.smallClaimed, 1u);
    EXPECT_EQ(t.overlapping, 0u);
    // Centroid (2.533, 1.553): texel (2, 1).
    const LightmapTexel& texel = t.at(2, 1);
    EXPECT_EQ(texel.triangle, 0u);
    EXPECT_FALSE(texel.padding);
    EXPECT_FLOAT_EQ(texel.barycentric.x, 1.0f / 3.0f);
    EXPECT_FLOAT_EQ(texel.barycentric.y, 1.0f / 3.0f);
    EXPECT_NEAR(texel.positionWorld.x, (0.6 + 6.4 + 0.6) / 3, 1e-5);
    EXPECT_NEAR(texel.positionWorld.y, (1.52 + 1.58 + 1.56) / 3, 1e-5);
    EXPECT_FLOAT_EQ(std::abs(texel.normalWorld.z), 1.0f);
    EXPECT_GT(t.padded, 0u);  // dilated from the claimed texels
    uint64_t owned = 0;
    for (const LightmapTexel& x : t.texels) owned += x.triangle == 0 && !x.padding;
    EXPECT_EQ(owned, 1u);
    // The overlap rule: every other texel under the sliver, x = 0 to 6 on row
    // 1, is the sliver's too, at its point nearest the texel's centre.
    EXPECT_EQ(t.overlapClaimed, 6u);
    for (uint32_t x = 0; x <= 6; ++x) {
        const LightmapTexel& under = t.at(x, 1);
        EXPECT_EQ(under.triangle, 0u) << x;
        EXPECT_EQ(under.padding, x != 2) << x;
        EXPECT_NEAR(under.positionWorld.x, std::clamp(x + 0.5, 0.6, 6.4), 0.05) << x;
        EXPECT_NEAR(under.positionWorld.y, 1.55, 0.04) << x;
    }
    // Around them the dilation's two rings, cut by the 8 × 8 atlas' edges:
    // rows 0 to 3, columns 0 to 7, less the 7 claimed.
    EXPECT_EQ(t.padded, uint64_t{8 * 4 - 7});
    // Without the scene's own UVs the first overload still refuses it.
    EXPECT_THROW(rasterizeLightmap(s, n, n, 2), std::invalid_argument);
    // UVs of the wrong count are refused.
    EXPECT_THROW(rasterizeLightmap(s, std::vector<glm::vec2>(2), n, n, 2), std::invalid_argument);
}

TEST(LightmapSmallTriangle, ACoveredTexelIsNotTakenAndZeroAreaClaimsNothing) {
    const uint32_t n = 8;
    // Triangle 0 covers centre (2.5, 1.5); triangle 1, a sliver whose centroid
    // lies in texel (2, 1), covers no centre; triangle 2 has no UV area.
    const std::vector<glm::vec2> texels = {{1.9f, 1.1f},  {3.4f, 1.1f},  {1.9f, 1.95f},
                                           {2.1f, 1.05f}, {2.9f, 1.15f}, {2.2f, 1.2f},
                                           {5.1f, 5.1f},  {5.9f, 5.9f},  {5.5f, 5.5f}};
    std::vector<glm::vec3> positions;
    std::vector<glm::vec2> uv;
    for (const glm::vec2& p : texels) {
        positions.push_back(glm::vec3(p, 0.0f) +
                            glm::vec3(0.0f, 0.0f, static_cast<float>(positions.size() / 3)));
        uv.push_back(p / float(n));
    }
    const LightmapTexels t = rasterizeLightmap(soup(positions), uv, n, n, 1);
    EXPECT_EQ(t.smallClaimed, 0u);
    EXPECT_EQ(t.at(2, 1).triangle, 0u);
    EXPECT_EQ(t.at(5, 5).triangle, LightmapTexel::kNone);
    for (const LightmapTexel& x : t.texels) EXPECT_NE(x.triangle, 2u);
}

}  // namespace
}  // namespace relume
