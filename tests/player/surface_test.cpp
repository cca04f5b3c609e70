// A surface cache (relume-precompute --surface) played from any camera
// (SurfaceFrames): from the bake's own camera it gives the screen cache's
// frame of the same trees up to the atlas' resolution, its lookups never mix
// charts, and relume-player refuses what does not apply to each kind.
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "frame_measures.h"
#include "relume/cache_format/reader.h"
#include "relume/core/cpu.h"
#include "relume/core/error.h"
#include "relume/core/image.h"
#include "relume/live/player_main.h"
#include "relume/player/player.h"
#include "relume/player/surface_frames.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/camera.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/light.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/transport/keys.h"
#include "relume/transport/surface.h"
#include "test_support.h"

using namespace relume;

namespace {

constexpr uint32_t kTreesPerKey = 8;

// The bundled box scene's 6 keys × 8 trees, baked twice with the same
// trees: at width × height on the screen, and on a surface atlas of
// `texelSize` scene units per texel.
struct TwoCaches {
    test::TempDir dir;
    std::string scenePath, screenDir, surfaceDir;
};

PrecomputeSettings boxSettings(const Scene& scene, int width, int height) {
    PrecomputeSettings s;
    s.width = width;
    s.height = height;
    s.seed = 5;
    s.quiet = true;
    s.syncToDisk = false;
    s.clampDistance = defaultClampDistance(scene);
    return s;
}

void bakeSurface(const Scene& scene, const std::vector<Key>& keys, PrecomputeSettings s,
                 double texelSize, const std::string& scenePath, const std::string& dir) {
    s.surface = true;
    s.texelSize = texelSize;
    const SurfaceTexels atlas = makeSurfaceTexels(scene, texelSize, 0);
    s.width = static_cast<int>(atlas.atlas.width);
    s.height = static_cast<int>(atlas.atlas.height);
    s.samplesPerPixel = 1;
    runPrecompute(scene, scene.camera(), keys, s, dir, recordedSettings(s, keys, scenePath), false);
}

void bakeBoth(TwoCaches& c, int width, int height, double texelSize) {
    c.scenePath = c.dir.file("box.gltf");
    defaultCornellScene(6).write(c.scenePath);
    const Scene scene = loadGltf(c.scenePath);
    const std::vector<Key> keys =
        keysFromAnimation(scene.light(), scene.light().frameTimes(), kTreesPerKey);
    const PrecomputeSettings s = boxSettings(scene, width, height);
    c.screenDir = c.dir.file("screen");
    c.surfaceDir = c.dir.file("surface");
    runPrecompute(scene, scene.camera(), keys, s, c.screenDir,
                  recordedSettings(s, keys, c.scenePath), false);
    bakeSurface(scene, keys, s, texelSize, c.scenePath, c.surfaceDir);
}

// From the bake's own camera, sampled exactly as the screen cache's G-buffer
// (the same jitter), the surface frame differs from the screen frame of the
// same trees only where the atlas' texels stand in for the pixels' points:
// the direct layers agree to float rounding and the indirect layers' means to
// 3 % at every key (the texels sample the same surfaces, and interpolation is
// linear), and the indirect RMSE is the atlas' resolution error: it falls as
// the texels shrink (at 2 cm at most 0.65 of that at 4 cm: measured 0.44 over
// the six keys) and at 2 cm is within 15 % of the mean (measured 8 %). The
// bakes are deterministic (the same whatever the thread count); the margins
// leave room for another Embree ISA.
TEST(SurfaceFrames, TheBakesOwnCameraPlaysTheScreenCachesFrameOfTheSameTrees) {
    TwoCaches c;
    bakeBoth(c, 64, 64, 0.04);
    const std::string fine = c.dir.file("surface-fine");
    {
        const Scene scene = loadGltf(c.scenePath);
        const std::vector<Key> keys =
            keysFromAnimation(scene.light(), scene.light().frameTimes(), kTreesPerKey);
        bakeSurface(scene, keys, boxSettings(scene, 64, 64), 0.02, c.scenePath, fine);
    }
    CachePlayer screen(c.screenDir, {});
    CachePlayer coarse(c.surfaceDir, {}), surface(fine, {});
    ASSERT_TRUE(surface.reader().manifest().surface());
    ASSERT_FALSE(screen.reader().manifest().surface());
    EXPECT_THROW(SurfaceFrames{screen}, std::invalid_argument);
    SurfaceFrames coarseFrames(coarse), frames(surface);
    SurfaceView view;
    view.camera = surface.camera();
    view.width = 64, view.height = 64, view.samplesPerPixel = 1, view.seed = 5;
    double coarseError = 0.0, fineError = 0.0, indirectMean = 0.0;
    for (size_t key = 0; key < screen.keys().size(); ++key) {
        const std::vector<PunctualLight> lights = {screen.keyLights()[key]};
        const Frame a = screen.render(lights);
        const Frame b = frames.render(lights, view);
        const Frame b4 = coarseFrames.render(lights, view);
        ASSERT_EQ(b.indirect.width, 64);
        EXPECT_LE(test::rmseOf(a.direct, b.direct), 1e-5 * test::meanOf(a.direct)) << "key " << key;
        const double m = test::meanOf(a.indirect);
        ASSERT_GT(m, 0.0);
        EXPECT_NEAR(test::meanOf(b.indirect) / m, 1.0, 0.03) << "key " << key;
        EXPECT_NEAR(test::meanOf(b4.indirect) / m, 1.0, 0.03) << "key " << key;
        fineError += test::rmseOf(a.indirect, b.indirect);
        coarseError += test::rmseOf(a.indirect, b4.indirect);
        indirectMean += m;
    }
    std::printf("indirect RMSE: 4 cm texels %.2f %%, 2 cm %.2f %% of the mean\n",
                100.0 * coarseError / indirectMean, 100.0 * fineError / indirectMean);
    EXPECT_LE(fineError, 0.65 * coarseError);
    EXPECT_LE(fineError, 0.15 * indirectMean);
}

// With bias compensation (a clamp of 5 % of the diagonal, 8 chains per
// sample) the surface cache restores what the clamp removes as the screen
// cache does: from the bake's own camera the indirect means agree to 3 % at
// every key, the RMSE stays the atlas' resolution error (within 15 % of the
// mean at 2 cm texels; measured 9.1 %), and the compensation adds light (at
// least 1 % of the mean over the keys; measured 1.86 %), in both caches
// alike (their gains within 0.5 % of the mean of each other; measured 1.86 %
// and 1.78 %).
TEST(SurfaceFrames, WithCompensationTheSurfaceCacheRestoresWhatTheClampRemovesAsTheScreenDoes) {
    test::TempDir dir;
    const std::string scenePath = dir.file("box.gltf");
    defaultCornellScene(6).write(scenePath);
    const Scene scene = loadGltf(scenePath);
    const std::vector<Key> keys =
        keysFromAnimation(scene.light(), scene.light().frameTimes(), kTreesPerKey);
    PrecomputeSettings s = boxSettings(scene, 64, 64);
    s.clampDistance = 0.05 * static_cast<double>(scene.bounds.diagonal());
    PrecomputeSettings compensated = s;
    compensated.compensationRays = 8;
    auto bake = [&](const PrecomputeSettings& settings, bool surface, const std::string& name) {
        const std::string path = dir.file(name);
        if (surface)
            bakeSurface(scene, keys, settings, 0.02, scenePath, path);
        else
            runPrecompute(scene, scene.camera(), keys, settings, path,
                          recordedSettings(settings, keys, scenePath), false);
        return path;
    };
    CachePlayer screen(bake(compensated, false, "screen"), {});
    CachePlayer screenClamped(bake(s, false, "screen-clamped"), {});
    CachePlayer surface(bake(compensated, true, "surface"), {});
    CachePlayer surfaceClamped(bake(s, true, "surface-clamped"), {});
    ASSERT_TRUE(surface.compensates());
    SurfaceFrames frames(surface), clampedFrames(surfaceClamped);
    SurfaceView view;
    view.camera = surface.camera();
    view.width = 64, view.height = 64, view.seed = 5;
    double error = 0.0, total = 0.0, screenGain = 0.0, surfaceGain = 0.0;
    for (size_t key = 0; key < screen.keys().size(); ++key) {
        const std::vector<PunctualLight> lights = {screen.keyLights()[key]};
        const double m = test::meanOf(screen.render(lights).indirect);
        const Frame b = frames.render(lights, view);
        EXPECT_NEAR(test::meanOf(b.indirect) / m, 1.0, 0.03) << "key " << key;
        error += test::rmseOf(screen.render(lights).indirect, b.indirect);
        total += m;
        screenGain += m - test::meanOf(screenClamped.render(lights).indirect);
        surfaceGain +=
            test::meanOf(b.indirect) - test::meanOf(clampedFrames.render(lights, view).indirect);
    }
    std::printf(
        "compensated: RMSE %.2f %% of the mean; the compensation adds %.2f %% (screen) and "
        "%.2f %% (surface)\n",
        100.0 * error / total, 100.0 * screenGain / total, 100.0 * surfaceGain / total);
    EXPECT_LE(error, 0.15 * total);
    EXPECT_GE(screenGain, 0.01 * total);
    EXPECT_NEAR(surfaceGain / total, screenGain / total, 0.005);
}

// Two quads, a floor and a ceiling lit by a point light between them, whose
// lightmap UVs (TEXCOORD_1) lie side by side with no gap: the floor's chart
// in u ∈ [0, ½], the ceiling's in [½, 1] (tight packing, as a file may do).
std::string writeAdjacentCharts(const test::TempDir& dir) {
    GltfBuilder b;
    const int white = b.addMaterial("White", glm::vec3(0.8f));
    const std::vector<glm::vec3> quads = {
        {0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {1, 0, 0}, {0, 0, 1}, {1, 0, 1},   // floor, facing +y
        {0, 1, 0}, {1, 1, 0}, {0, 1, 1}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}};  // ceiling, facing −y
    const int mesh = b.addMesh("Quads", quads, white);
    b.addRootNode(b.addNode("Quads", mesh));
    const int light = b.addNode("Light", -1, glm::vec3(0.5f, 0.5f, 0.5f));
    b.addPointLight(light, "Light", glm::vec3(1.0f), 100.0f);
    b.addRootNode(light);
    const int camera =
        b.addNode("Camera", -1, glm::vec3(0.5f, 0.5f, -1.0f), glm::quat(0.0f, 0.0f, 1.0f, 0.0f));
    b.addCamera(camera, "Camera", 0.9f, 1.0f);
    b.addRootNode(camera);
    std::vector<float> uv;
    for (size_t i = 0; i < quads.size(); ++i) {
        uv.push_back((i < 6 ? 0.0f : 0.5f) + 0.5f * quads[i].x);
        uv.push_back(quads[i].z);
    }
    const int accessor =
        b.addAccessor(uv.data(), uv.size() * sizeof(float), quads.size(), 5126, "VEC2");
    b.json()["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = accessor;
    const std::string path = dir.file("quads.gltf");
    b.write(path);
    return path;
}

// A lookup reads only its own chart's texels: on an atlas holding each
// texel's chart number, every point of every triangle (its corners, where
// bilinear taps reach into the neighbouring chart, and inside) gives back
// the triangle's chart exactly. Without the chart rule the corners on the
// shared UV edge read half the other chart's number.
TEST(SurfaceFrames, ALookupNeverMixesTwoCharts) {
    test::TempDir dir;
    const std::string scenePath = writeAdjacentCharts(dir);
    const Scene scene = loadGltf(scenePath);
    ASSERT_EQ(scene.lightmapTexcoords.size(), 12u);
    const std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 4);
    PrecomputeSettings s = boxSettings(scene, 32, 32);
    s.surface = true;
    s.texelBudget = 1024;  // the file's UVs on 32 × 32 texels
    const std::string cacheDir = dir.file("cache");
    runPrecompute(scene, scene.camera(), keys, s, cacheDir, recordedSettings(s, keys, scenePath),
                  false);
    CachePlayer surface(cacheDir, {});
    SurfaceFrames frames(surface);
    ASSERT_EQ(frames.atlasWidth(), 32);
    const cache::ManifestView& m = surface.reader().manifest();
    ASSERT_EQ(m.atlas->chartCount, 2u);
    EXPECT_NE(m.atlas->flags & cache::kAtlasFlagUvsFromFile, 0u);
    ImageRGB charts(frames.atlasWidth(), frames.atlasHeight());
    for (size_t i = 0; i < charts.pixels.size(); ++i)
        if (frames.texelCharts()[i] != SurfaceFrames::kNoChart)
            charts.pixels[i] = glm::vec3(static_cast<float>(frames.texelCharts()[i]) + 1.0f);
    const glm::vec2 points[] = {{0.0f, 0.0f}, {1.0f, 0.0f}, {0.0f, 1.0f}, {0.3f, 0.3f}};
    for (uint32_t t = 0; t < m.atlasTriangles.size(); ++t)
        for (const glm::vec2& b : points)
            EXPECT_FLOAT_EQ(frames.lookup(charts, t, b.x, b.y).x,
                            static_cast<float>(m.atlasTriangles[t].chart) + 1.0f)
                << "triangle " << t << " at (" << b.x << ", " << b.y << ")";
}

// A floor of two quads, x ∈ [0, 1] and [1, 2], each its own island of the
// file's lightmap UVs (a seam at x = 1 on one flat surface), under a ceiling
// and a back wall (islands of their own) that bounce a point light's light
// onto it.
std::string writeSeamedFloor(const test::TempDir& dir) {
    GltfBuilder b;
    const int white = b.addMaterial("White", glm::vec3(0.8f));
    std::vector<glm::vec3> t;
    std::vector<glm::vec2> uv;
    // A quad a, b, c, d (counter-clockwise seen from its front) and its UV
    // island: corner a at `origin`, b − a along u, d − a along v, `scale` UV
    // units per scene unit.
    auto quad = [&](glm::vec3 a, glm::vec3 bb, glm::vec3 c, glm::vec3 d, glm::vec2 origin,
                    float scale) {
        const glm::vec3 eu = glm::normalize(bb - a), ev = glm::normalize(d - a);
        for (const glm::vec3& p : {a, bb, c, a, c, d}) {
            t.push_back(p);
            uv.push_back(origin + scale * glm::vec2(glm::dot(p - a, eu), glm::dot(p - a, ev)));
        }
    };
    const float k = 0.44f;  // UV units per scene unit: each 1 × 1 quad a 0.44 island
    quad({0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}, {0.03f, 0.03f}, k);      // floor, left
    quad({1, 0, 0}, {1, 0, 1}, {2, 0, 1}, {2, 0, 0}, {0.53f, 0.03f}, k);      // floor, right
    quad({0, 1, 0}, {2, 1, 0}, {2, 1, 1}, {0, 1, 1}, {0.03f, 0.53f}, k / 2);  // ceiling
    quad({0, 0, 1}, {0, 1, 1}, {2, 1, 1}, {2, 0, 1}, {0.53f, 0.53f}, k / 2);  // back wall z = 1
    const int mesh = b.addMesh("Room", t, white);
    b.addRootNode(b.addNode("Room", mesh));
    const int light = b.addNode("Light", -1, glm::vec3(0.4f, 0.8f, 0.4f));
    b.addPointLight(light, "Light", glm::vec3(1.0f), 60.0f);
    b.addRootNode(light);
    // Above the floor, looking down at the seam.
    const int camera = b.addNode("Camera", -1, glm::vec3(1.0f, 0.95f, 0.5f),
                                 glm::angleAxis(glm::radians(-90.0f), glm::vec3(1, 0, 0)));
    b.addCamera(camera, "Camera", 1.3f, 1.0f);
    b.addRootNode(camera);
    const int accessor =
        b.addAccessor(uv.data(), uv.size() * sizeof(glm::vec2), uv.size(), 5126, "VEC2");
    b.json()["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = accessor;
    const std::string path = dir.file("seam.gltf");
    b.write(path);
    return path;
}

// No visible seam: along the split of one flat floor between two charts (the
// floor within 2 texels of x = 1), the surface cache's indirect light
// differs from the screen cache of the same trees no more than elsewhere on
// the floor (RMSE relative to the mean: measured 3.45 % at the seam, 7.0 %
// elsewhere; a lookup one texel off gives 15.9 % against 13.5 % and fails).
// Both bakes deterministic.
TEST(SurfaceFrames, NoSeamAlongAChartBoundaryOnAFlatFloor) {
    test::TempDir dir;
    const std::string scenePath = writeSeamedFloor(dir);
    const Scene scene = loadGltf(scenePath);
    const std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 48);
    PrecomputeSettings s = boxSettings(scene, 64, 64);
    const std::string screenDir = dir.file("screen"), surfaceDir = dir.file("surface");
    runPrecompute(scene, scene.camera(), keys, s, screenDir, recordedSettings(s, keys, scenePath),
                  false);
    s.surface = true;
    s.texelBudget = 4096;  // 64 × 64: the floor's 3.5 cm texels
    runPrecompute(scene, scene.camera(), keys, s, surfaceDir, recordedSettings(s, keys, scenePath),
                  false);
    CachePlayer screen(screenDir, {}), surface(surfaceDir, {});
    ASSERT_EQ(surface.reader().manifest().atlas->chartCount, 4u);
    SurfaceFrames frames(surface);
    SurfaceView view;
    view.camera = surface.camera();
    view.width = 64, view.height = 64, view.seed = 5;
    const std::vector<PunctualLight> lights = surface.keyLights();
    const Frame a = screen.render(lights), b = frames.render(lights, view);
    const float texel = surface.reader().manifest().atlas->texelSizeWorld;
    double seam[2] = {0, 0}, other[2] = {0, 0};
    size_t seamCount = 0, otherCount = 0;
    const auto gbuffer = screen.reader().gbuffer();
    for (size_t i = 0; i < a.indirect.pixels.size(); ++i) {
        const cache::GBufferSample& g = gbuffer[i];
        if (!(g.flags & cache::kGBufferFlagHit) || g.positionWorld[1] > 1e-4f) continue;  // floor
        const double d = glm::length(glm::dvec3(a.indirect.pixels[i] - b.indirect.pixels[i]));
        const double m = glm::length(glm::dvec3(a.indirect.pixels[i]));
        const bool atSeam = std::abs(g.positionWorld[0] - 1.0f) < 2.0f * texel;
        (atSeam ? seam : other)[0] += d * d;
        (atSeam ? seam : other)[1] += m;
        ++(atSeam ? seamCount : otherCount);
    }
    ASSERT_GT(seamCount, 40u);
    ASSERT_GT(otherCount, 400u);
    const double seamError = std::sqrt(seam[0] / seamCount) / (seam[1] / seamCount);
    const double otherError = std::sqrt(other[0] / otherCount) / (other[1] / otherCount);
    std::printf("indirect RMSE / mean on the floor: at the seam %.2f %%, elsewhere %.2f %%\n",
                100.0 * seamError, 100.0 * otherError);
    EXPECT_LE(seamError, otherError);
}

// Two rooms side by side, x ∈ [0, 1] and [1.01, 2.01], parted by a wall 1 cm
// thick; the floor, the ceiling and the long walls run on under the
// partition, one surface each (as in a game level), so texels of 5 cm on the
// lit side lie within one texel of the dark side's floor. A point light in
// the first room; the camera in the second, looking at the partition.
std::string writeTwoRooms(const test::TempDir& dir) {
    GltfBuilder b;
    const int white = b.addMaterial("White", glm::vec3(0.8f));
    std::vector<glm::vec3> t;
    // A quad with corners a, b, c, d (counter-clockwise seen from its front).
    auto quad = [&](glm::vec3 a, glm::vec3 bb, glm::vec3 c, glm::vec3 d) {
        t.insert(t.end(), {a, bb, c, a, c, d});
    };
    const float x1 = 2.01f;
    quad({0, 0, 0}, {0, 0, 1}, {x1, 0, 1}, {x1, 0, 0});    // floor, facing +y
    quad({0, 1, 0}, {x1, 1, 0}, {x1, 1, 1}, {0, 1, 1});    // ceiling, facing −y
    quad({0, 0, 1}, {0, 1, 1}, {x1, 1, 1}, {x1, 0, 1});    // back wall z = 1, facing −z
    quad({0, 0, 0}, {x1, 0, 0}, {x1, 1, 0}, {0, 1, 0});    // front wall z = 0, facing +z
    quad({0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1});      // end wall x = 0, facing +x
    quad({x1, 0, 0}, {x1, 0, 1}, {x1, 1, 1}, {x1, 1, 0});  // end wall x = 2.01, facing −x
    quad({1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0});      // partition, facing −x (lit)
    quad({1.01f, 0, 0}, {1.01f, 1, 0}, {1.01f, 1, 1}, {1.01f, 0, 1});  // facing +x (dark)
    b.addRootNode(b.addNode("Rooms", b.addMesh("Rooms", t, white)));
    const int light = b.addNode("Light", -1, glm::vec3(0.5f, 0.5f, 0.5f));
    b.addPointLight(light, "Light", glm::vec3(1.0f), 100.0f);
    b.addRootNode(light);
    // In the dark room, looking along −x at the partition and the floor.
    const int camera = b.addNode("Camera", -1, glm::vec3(1.95f, 0.6f, 0.5f),
                                 glm::angleAxis(glm::radians(90.0f), glm::vec3(0, 1, 0)));
    b.addCamera(camera, "Camera", 1.2f, 1.0f);
    b.addRootNode(camera);
    const std::string path = dir.file("rooms.gltf");
    b.write(path);
    return path;
}

// No light leaks through a 1 cm wall: the dark room's indirect layer is zero
// (no path reaches it: any value there is a leak, not noise), although the
// texels of the floor under the wall's lit side lie within reach of its
// bilinear lookups; the lit room is lit.
TEST(SurfaceFrames, NoLightLeaksThroughAThinWall) {
    test::TempDir dir;
    const std::string scenePath = writeTwoRooms(dir);
    const Scene scene = loadGltf(scenePath);
    const std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 64);
    const std::string cacheDir = dir.file("cache");
    bakeSurface(scene, keys, boxSettings(scene, 32, 32), 0.05, scenePath, cacheDir);
    CachePlayer surface(cacheDir, {});
    SurfaceFrames frames(surface);
    SurfaceView dark;
    dark.camera = surface.camera();
    dark.width = 64, dark.height = 64;
    const Frame f = frames.render(surface.keyLights(), dark);
    double darkest = 0.0;
    for (const glm::vec3& p : f.indirect.pixels) darkest = std::max(darkest, double{p.x});
    EXPECT_EQ(darkest, 0.0) << "light leaked into the dark room";
    EXPECT_EQ(test::meanOf(f.direct), 0.0);
    SurfaceView lit = dark;  // the same view from the lit room
    lit.camera.eyeWorld.x = 0.95f;
    EXPECT_GT(test::meanOf(frames.render(surface.keyLights(), lit).indirect), 0.0);
}

// No black texels at chart edges: inside the bundled box every surface sees
// many VPLs, so from four cameras inside it (every pixel on a surface's
// front side) every pixel's indirect light is above zero; a zero there is a
// lookup that found no texel of its chart (a sliver, a chart's very edge),
// not darkness. The box has a trim on its back wall, a strip 1 cm tall and
// 1.6 m long (a chart far thinner than a texel), which the fourth camera
// sees 6 pixels tall. Relume's own atlas at 8 cm (coarse: many texels at
// edges) and at 3 cm; 4 samples a pixel. (Checked: without the rasteriser's
// overlap rule the trim's pixels are black away from the texels of its
// triangles' centroids.)
TEST(SurfaceFrames, NoBlackPixelsAtChartEdges) {
    test::TempDir dir;
    const std::string scenePath = dir.file("box.gltf");
    {
        GltfBuilder b = defaultCornellScene(4);
        const glm::vec3 a(0.2f, 0.9f, 1.98f), up(0.0f, 0.01f, 0.0f), along(1.6f, 0.0f, 0.0f);
        const int white = b.addMaterial("Trim", {0.7f, 0.7f, 0.7f});
        b.addRootNode(b.addNode(
            "Trim",
            b.addMesh("Trim", {a, a + up, a + up + along, a, a + up + along, a + along}, white)));
        b.write(scenePath);
    }
    const Scene scene = loadGltf(scenePath);
    const std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 8);
    const char* const cameras[] = {
        "eye=1,1,0.4 target=1,1,2 fov=70", "eye=0.3,1.7,0.8 target=1.2,0.6,2.0 fov=50",
        "eye=1.7,0.4,0.8 target=0.6,1.3,2.0 fov=50", "eye=1,0.905,1.7 target=1,0.905,2 fov=20"};
    for (const double texelSize : {0.08, 0.03}) {
        const std::string cacheDir = dir.file("cache" + std::to_string(texelSize));
        bakeSurface(scene, keys, boxSettings(scene, 32, 32), texelSize, scenePath, cacheDir);
        CachePlayer surface(cacheDir, {});
        SurfaceFrames frames(surface);
        for (const char* spec : cameras) {
            SurfaceView view;
            view.camera = parseCameraSpec(spec);
            view.width = 96, view.height = 64, view.samplesPerPixel = 4;
            // The camera sees surfaces alone (not out of the box's open front).
            for (int y = 0; y < view.height; y += 4)
                for (int x = 0; x < view.width; x += 4)
                    for (const glm::vec2 corner : {glm::vec2(0.0f), glm::vec2(1.0f)})
                        ASSERT_TRUE(surface.tracer()
                                        .intersect(view.camera.eyeWorld,
                                                   view.camera.rayDirection(
                                                       static_cast<float>(x) + corner.x * 3.99f,
                                                       static_cast<float>(y) + corner.y * 3.99f,
                                                       view.width, view.height))
                                        .found)
                            << spec << " sees out of the box at pixel " << x << ", " << y;
            const Frame f = frames.render({surface.keyLights()[0]}, view);
            uint64_t black = 0;
            for (const glm::vec3& p : f.indirect.pixels) black += p.x + p.y + p.z > 0.0f ? 0 : 1;
            EXPECT_EQ(black, 0u) << texelSize << " m texels, camera " << spec;
            EXPECT_GT(test::meanOf(f.indirect), 0.0);
        }
    }
}

// The camera pass finds its samples' hits by rasterisation or with Embree's
// packets (PrimaryVisibility): the same frame either way, from inside and
// outside the box, at 1 and 4 samples: every pixel within 1e-4 of the
// other's (relative to the frame's largest; a sample within rounding of an
// edge may see the other triangle: at most 1 pixel in 1000 beyond that).
TEST(SurfaceFrames, TheRasterAndEmbreeGiveTheSameFrame) {
    TwoCaches c;
    bakeBoth(c, 32, 32, 0.05);
    CachePlayer surface(c.surfaceDir, {});
    SurfaceFrames raster(surface), embree(surface);
    for (const char* spec :
         {"eye=1,1,0.4 target=1,1,2 fov=70", "eye=0.3,1.7,0.8 target=1.2,0.6,2.0 fov=50",
          "eye=1,1,-3 target=1,1,1 fov=40"})
        for (const int spp : {1, 4}) {
            SurfaceView view;
            view.camera = parseCameraSpec(spec);
            view.width = 80, view.height = 48, view.samplesPerPixel = spp;
            view.visibility = PrimaryVisibility::Raster;
            const Frame a = raster.render({surface.keyLights()[1]}, view);
            view.visibility = PrimaryVisibility::RayTracer;
            const Frame b = embree.render({surface.keyLights()[1]}, view);
            for (const auto& [x, y, layer] : {std::tuple{&a.direct, &b.direct, "direct"},
                                              std::tuple{&a.indirect, &b.indirect, "indirect"}}) {
                float largest = 0.0f;
                for (const glm::vec3& p : x->pixels) largest = std::max({largest, p.x, p.y, p.z});
                ASSERT_GT(largest, 0.0f);
                size_t differing = 0;
                for (size_t i = 0; i < x->pixels.size(); ++i)
                    differing += glm::length(x->pixels[i] - y->pixels[i]) > 1e-4f * largest;
                EXPECT_LE(differing, x->pixels.size() / 1000)
                    << spec << ", " << spp << " spp, " << layer;
                EXPECT_NEAR(test::meanOf(*x) / test::meanOf(*y), 1.0, 1e-4)
                    << spec << ", " << layer;
            }
        }
}

// One SurfaceFrames playing a sequence of views (a moving camera keeps its
// samples' positions in their pixels; a new size, sample count or seed makes
// them again) gives each view's frame exactly as a fresh one does.
TEST(SurfaceFrames, AViewsFrameIsTheSameWhateverCameBeforeIt) {
    TwoCaches c;
    bakeBoth(c, 32, 32, 0.05);
    CachePlayer surface(c.surfaceDir, {});
    SurfaceFrames playing(surface);
    const std::vector<PunctualLight> lights = {surface.keyLights()[2]};
    auto view = [](const char* spec, int w, int h, int spp, uint64_t seed) {
        SurfaceView v;
        v.camera = parseCameraSpec(spec);
        v.width = w, v.height = h, v.samplesPerPixel = spp, v.seed = seed;
        return v;
    };
    const char* a = "eye=1,1,0.4 target=1,1,2 fov=70";
    const char* b = "eye=0.3,1.7,0.8 target=1.2,0.6,2.0 fov=50";
    for (const SurfaceView& v :
         {view(a, 48, 32, 1, 1), view(b, 48, 32, 1, 1), view(b, 48, 32, 1, 9),
          view(b, 40, 32, 1, 9), view(b, 40, 32, 3, 9), view(a, 48, 32, 1, 1)}) {
        SurfaceFrames fresh(surface);
        const Frame x = playing.render(lights, v), y = fresh.render(lights, v);
        EXPECT_EQ(x.direct.pixels, y.direct.pixels)
            << v.width << "x" << v.height << " seed " << v.seed;
        EXPECT_EQ(x.indirect.pixels, y.indirect.pixels)
            << v.width << "x" << v.height << " seed " << v.seed;
    }
}

// A view shown once makes and shades each row in one task; shown again, its
// rows are kept and every later frame shades them. The two ways give one
// frame, bit for bit, through the raster and Embree's packets alike, and
// under other lights on the kept rows.
TEST(SurfaceFrames, AStillCamerasKeptRowsGiveTheMovingCamerasFrame) {
    TwoCaches c;
    bakeBoth(c, 32, 32, 0.05);
    CachePlayer surface(c.surfaceDir, {});
    const std::vector<PunctualLight> a = {surface.keyLights()[2]};
    std::vector<PunctualLight> coloured = {surface.keyLights()[0], surface.keyLights()[3]};
    coloured[1].intensityWattsPerSr *= glm::vec3(0.2f, 0.5f, 1.0f);
    const std::vector<PunctualLight>& b = coloured;
    for (const PrimaryVisibility visibility :
         {PrimaryVisibility::Raster, PrimaryVisibility::RayTracer}) {
        SurfaceView v;
        v.camera = parseCameraSpec("eye=0.3,1.7,0.8 target=1.2,0.6,2.0 fov=50");
        v.width = 40, v.height = 30, v.samplesPerPixel = 2, v.visibility = visibility;
        SurfaceFrames still(surface);
        for (const std::vector<PunctualLight>* lights : {&a, &a, &b, &a}) {
            SurfaceFrames moving(surface);  // each frame the first of its view
            const Frame x = still.render(*lights, v), y = moving.render(*lights, v);
            EXPECT_EQ(x.direct.pixels, y.direct.pixels);
            EXPECT_EQ(x.indirect.pixels, y.indirect.pixels);
            EXPECT_GT(test::meanOf(x.indirect), 0.0);
        }
    }
}

// The direct light's AVX2 path (eight samples a step, point lights) and its
// portable loop, with the raster's two depth tests: the same frame bit for
// bit, for one light, two coloured ones over two samples a pixel (the sums
// into a pixel in the same order), nine (more than the AVX2 path takes) and
// a spot (the portable loop both times).
TEST(SurfaceFrames, TheAvx2AndPortableDirectLightGiveTheSameFrame) {
    if (!cpu::hasAvx2Fma()) GTEST_SKIP() << "this CPU has no AVX2 + FMA";
    TwoCaches c;
    bakeBoth(c, 32, 32, 0.05);
    CachePlayer surface(c.surfaceDir, {});
    std::vector<PunctualLight> coloured = {surface.keyLights()[0], surface.keyLights()[3]};
    coloured[1].intensityWattsPerSr *= glm::vec3(0.2f, 0.5f, 1.0f);
    std::vector<PunctualLight> nine;
    for (int i = 0; i < 9; ++i) nine.push_back(surface.keyLights()[static_cast<size_t>(i % 4)]);
    std::vector<PunctualLight> spot = {parseLightSpec("pos=1,1.9,1 spot=0,-1,0,20,40 intensity=2")};
    for (const std::vector<PunctualLight>& lights :
         {std::vector<PunctualLight>{surface.keyLights()[2]}, coloured, nine, spot}) {
        SurfaceView v;
        v.camera = parseCameraSpec("eye=0.3,1.7,0.8 target=1.2,0.6,2.0 fov=50");
        v.width = 41, v.height = 30, v.samplesPerPixel = 2;
        v.simd = SimdLimit::Scalar;
        SurfaceFrames portable(surface), avx2(surface);
        const Frame x = portable.render(lights, v);
        v.simd = SimdLimit::Avx2;
        const Frame y = avx2.render(lights, v);
        EXPECT_EQ(x.direct.pixels, y.direct.pixels) << lights.size() << " lights";
        EXPECT_EQ(x.indirect.pixels, y.indirect.pixels) << lights.size() << " lights";
        EXPECT_GT(test::meanOf(x.direct), 0.0) << lights.size() << " lights";
    }
}

// relume-player: a surface cache plays any camera (--camera, --resolution,
// --spp); a screen cache refuses them in one line, and a surface cache
// refuses what it does not do yet.
TEST(SurfaceFrames, ThePlayerTakesACameraForASurfaceCacheOnly) {
    TwoCaches c;
    bakeBoth(c, 32, 32, 0.05);
    const std::string out = c.dir.file("f.exr");
    EXPECT_EQ(
        test::runPlayer({c.surfaceDir, "-o", out, "--frames", "1:1", "--quiet", "--camera",
                         "eye=1,1,-2 target=1,1,1 fov=50", "--resolution", "48x32", "--spp", "2"}),
        0);
    EXPECT_TRUE(std::filesystem::exists(out));
    testing::internal::CaptureStderr();
    EXPECT_EQ(test::runPlayer({c.screenDir, "-o", out, "--frames", "1:1", "--camera",
                               "eye=1,1,-2 target=1,1,1 fov=50"}),
              2);
    std::string said = testing::internal::GetCapturedStderr();
    EXPECT_NE(said.find("--camera: " + c.screenDir + " is a screen cache"), std::string::npos)
        << said;
    // A walk-through: a trajectory whose frames carry cameras, the light still.
    const std::string walk = c.dir.file("walk.json");
    std::ofstream(walk) << R"({"frames": [
        {"pos": [1, 1.5, 1], "camera": "eye=1,1,-2 target=1,1,1 fov=50"},
        {"pos": [1, 1.5, 1], "camera": "eye=1.6,0.8,0.4 target=0.2,0.8,1.6 fov=70"}]})";
    const std::string pattern = c.dir.file("w_%d.exr");
    EXPECT_EQ(test::runPlayer({c.surfaceDir, "-o", pattern, "--trajectory", walk, "--quiet",
                               "--resolution", "40x30"}),
              0);
    const ImageRGB first = readExr(c.dir.file("w_1.exr")).at("");
    const ImageRGB second = readExr(c.dir.file("w_2.exr")).at("");
    ASSERT_EQ(first.width, 40);
    EXPECT_GT(test::rmseOf(first, second), 0.1 * test::meanOf(first)) << "the camera did not move";
    testing::internal::CaptureStderr();
    EXPECT_EQ(test::runPlayer({c.screenDir, "-o", pattern, "--trajectory", walk}), 1);
    said = testing::internal::GetCapturedStderr();
    EXPECT_NE(said.find("walk.json: frames[0].camera: " + c.screenDir + " is a screen cache"),
              std::string::npos)
        << said;
    testing::internal::CaptureStderr();
    EXPECT_EQ(test::runPlayer({c.surfaceDir, "-o", out, "--frames", "1:1", "--no-reuse"}), 2);
    said = testing::internal::GetCapturedStderr();
    EXPECT_NE(said.find("--no-reuse: does not apply to a surface cache"), std::string::npos)
        << said;
}

// --lightmaps and --gltf: the lit atlas as an EXR of irradiance (the sum of
// its direct and indirect layers; the indirect the combine of the frame's
// weights, the direct the lights' E·V at the texels), and the scene as a
// binary glTF whose TEXCOORD_1 is the cache's atlas and whose texture is a PNG.
TEST(SurfaceFrames, TheLitAtlasExportsAsAnExrAndAGlb) {
    TwoCaches c;
    bakeBoth(c, 32, 32, 0.05);
    const std::string exr = c.dir.file("lm.exr"), glb = c.dir.file("lit.glb");
    ASSERT_EQ(test::runPlayer({c.surfaceDir, "-o", c.dir.file("f.exr"), "--frames", "2:2",
                               "--quiet", "--lightmaps", exr, "--gltf", glb}),
              0);
    CachePlayer surface(c.surfaceDir, {});
    SurfaceFrames frames(surface);
    const std::vector<PunctualLight> lights = {surface.keyLights()[1]};
    const auto layers = readExr(exr);
    ASSERT_EQ(layers.count("direct") + layers.count("indirect") + layers.count(""), 3u);
    const ImageRGB& sum = layers.at("");
    const ImageRGB& direct = layers.at("direct");
    const ImageRGB& indirect = layers.at("indirect");
    ASSERT_EQ(sum.width, frames.atlasWidth());
    ASSERT_EQ(sum.height, frames.atlasHeight());
    const ImageRGB combined = surface.combine(surface.weights(lights));
    const auto gbuffer = surface.reader().gbuffer();
    size_t lit = 0;
    for (size_t i = 0; i < sum.pixels.size(); ++i) {
        EXPECT_EQ(indirect.pixels[i], combined.pixels[i]) << "texel " << i;
        EXPECT_EQ(sum.pixels[i], direct.pixels[i] + indirect.pixels[i]) << "texel " << i;
        const cache::GBufferSample& g = gbuffer[i];
        if (!(g.flags & cache::kGBufferFlagHit)) {
            EXPECT_EQ(direct.pixels[i], glm::vec3(0.0f));
            continue;
        }
        // The point light's E = I cosθ / d² where the texel sees it, else 0.
        const glm::vec3 p(g.positionWorld[0], g.positionWorld[1], g.positionWorld[2]);
        const glm::vec3 n(g.normalWorld[0], g.normalWorld[1], g.normalWorld[2]);
        const glm::vec3 d = lights[0].positionWorld - p;
        const float cosine = glm::dot(n, glm::normalize(d));
        const glm::vec3 expected =
            cosine > 0.0f && surface.tracer().visible(p, n, lights[0].positionWorld)
                ? lights[0].intensityWattsPerSr * cosine / glm::dot(d, d)
                : glm::vec3(0.0f);
        EXPECT_NEAR(direct.pixels[i].x, expected.x, 1e-4f * (expected.x + 1e-3f)) << "texel " << i;
        lit += expected.x > 0.0f ? 1 : 0;
    }
    EXPECT_GT(lit, sum.pixels.size() / 4);
    // The glb: header, chunks, the atlas' UVs as TEXCOORD_1, a PNG image.
    std::ifstream file(glb, std::ios::binary);
    const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(file)),
                                     std::istreambuf_iterator<char>());
    ASSERT_GE(bytes.size(), 28u);
    auto u32 = [&](size_t at) {
        uint32_t v;
        std::memcpy(&v, bytes.data() + at, 4);
        return v;
    };
    EXPECT_EQ(u32(0), 0x46546C67u);
    EXPECT_EQ(u32(4), 2u);
    EXPECT_EQ(u32(8), bytes.size());
    const uint32_t jsonLength = u32(12);
    EXPECT_EQ(u32(16), 0x4E4F534Au);
    const auto doc = nlohmann::json::parse(bytes.begin() + 20, bytes.begin() + 20 + jsonLength);
    const size_t binAt = 20 + jsonLength + 8;
    EXPECT_EQ(u32(binAt - 4), 0x004E4942u);
    const auto& attributes = doc["meshes"][0]["primitives"][0]["attributes"];
    const auto& uvAccessor = doc["accessors"][attributes["TEXCOORD_1"].get<int>()];
    const auto& uvView = doc["bufferViews"][uvAccessor["bufferView"].get<int>()];
    const cache::ManifestView& m = surface.reader().manifest();
    ASSERT_EQ(uvAccessor["count"].get<size_t>(), 3 * m.atlasTriangles.size());
    for (size_t t = 0; t < m.atlasTriangles.size(); ++t)
        for (size_t k = 0; k < 3; ++k) {
            float uv[2];
            std::memcpy(
                uv, bytes.data() + binAt + uvView["byteOffset"].get<size_t>() + 8 * (3 * t + k), 8);
            ASSERT_EQ(uv[0], m.atlasTriangles[t].uv[k][0]) << "triangle " << t;
            ASSERT_EQ(uv[1], m.atlasTriangles[t].uv[k][1]) << "triangle " << t;
        }
    const auto& material = doc["materials"][0];
    EXPECT_TRUE(material["extensions"].contains("KHR_materials_unlit"));
    EXPECT_EQ(material["pbrMetallicRoughness"]["baseColorTexture"]["texCoord"], 1);
    const auto& imageView = doc["bufferViews"][doc["images"][0]["bufferView"].get<int>()];
    const size_t pngAt = binAt + imageView["byteOffset"].get<size_t>();
    EXPECT_EQ(std::memcmp(bytes.data() + pngAt, "\x89PNG\r\n\x1a\n", 8), 0);
    // A pattern is needed for several frames; a glb name ends in .glb.
    testing::internal::CaptureStderr();
    EXPECT_EQ(test::runPlayer({c.surfaceDir, "-o", c.dir.file("f_%d.exr"), "--frames", "1:2",
                               "--lightmaps", exr}),
              2);
    EXPECT_NE(
        testing::internal::GetCapturedStderr().find("--lightmaps: several frames need a pattern"),
        std::string::npos);
    testing::internal::CaptureStderr();
    EXPECT_EQ(test::runPlayer({c.surfaceDir, "-o", c.dir.file("f.exr"), "--frames", "1:1", "--gltf",
                               c.dir.file("lit.gltf")}),
              2);
    EXPECT_NE(testing::internal::GetCapturedStderr().find("--gltf: writes binary glTF"),
              std::string::npos);
}

}  // namespace
