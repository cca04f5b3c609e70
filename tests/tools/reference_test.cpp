// The reference path tracer against analytic answers and against itself.
#include <cmath>

#include <gtest/gtest.h>

#include "relume/core/image.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/camera.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/tools/compare.h"
#include "relume/tools/reference.h"
#include "relume/transport/keys.h"
#include "run_main.h"
#include "test_support.h"

using namespace relume;

namespace {

// A 40 m × 40 m floor at y = 0 of albedo ρ, and nothing else.
Scene floorScene(const test::TempDir& dir, float albedo) {
    GltfBuilder b;
    int mat = b.addMaterial("Floor", glm::vec3(albedo));
    const float h = 20.0f;
    b.addRootNode(b.addNode(
        "Floor",
        b.addMesh("Floor", {{-h, 0, -h}, {-h, 0, h}, {h, 0, h}, {-h, 0, -h}, {h, 0, h}, {h, 0, -h}},
                  mat)));
    b.write(dir.file("floor.gltf"));
    return loadGltf(dir.file("floor.gltf"));
}

// Exact radiance of the floor point seen along `dir` from `eye`: L = ρ/π · I(ω) · cosθ / d².
double analyticRadiance(const glm::dvec3& eye, const glm::dvec3& dir, const PunctualLight& light,
                        double albedo) {
    if (dir.y >= 0.0) return 0.0;
    double t = -eye.y / dir.y;
    glm::dvec3 x = eye + t * dir;
    glm::dvec3 toLight = glm::dvec3(light.positionWorld) - x;
    double d2 = glm::dot(toLight, toLight), d = std::sqrt(d2);
    double cosTheta = toLight.y / d;
    if (cosTheta <= 0.0) return 0.0;
    double intensity = static_cast<double>(light.radiantIntensity(glm::vec3(-toLight / d)).x);
    return albedo / 3.141592653589793 * intensity * cosTheta / d2;
}

struct DirectCase {
    const char* name;
    const char* lightSpec;
};

class AnalyticDirect : public ::testing::TestWithParam<DirectCase> {};

}  // namespace

// The direct layer of a point (or spot) light over a plane equals the pixel
// average of the analytic radiance, integrated here on a 16×16 grid per pixel
// in double precision, within 1 % (the bound). The direct layer has no
// Monte Carlo noise beyond the jittered pixel positions (1024 per pixel, so a
// smooth pixel's quadrature error is ~0.1 %); the seed is fixed.
TEST_P(AnalyticDirect, DirectLayerMatchesTheIrradianceOfAPointLightOnAPlane) {
    test::TempDir dir;
    const float albedo = 0.5f;
    Scene scene = floorScene(dir, albedo);
    RayTracer tracer(scene);
    Camera camera = parseCameraSpec("eye=0.3,2.5,0.2 target=0,0,0 up=0,0,-1 fov=70");
    PunctualLight light = parseLightSpec(GetParam().lightSpec);
    ReferenceSettings s;
    s.width = s.height = 32;
    s.samplesPerPixel = 1024;
    s.quiet = true;
    ReferenceImage img = renderReference(scene, tracer, camera, light, s);

    double worst = 0.0;
    int compared = 0;
    for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x) {
            double sum = 0.0, lowest = 1e30;
            const int g = 16;
            for (int j = 0; j < g; ++j)
                for (int i = 0; i < g; ++i) {
                    glm::vec3 d = camera.rayDirection(x + (i + 0.5f) / g, y + (j + 0.5f) / g,
                                                      s.width, s.height);
                    double l =
                        analyticRadiance(glm::dvec3(camera.eyeWorld), glm::dvec3(d), light, albedo);
                    sum += l;
                    lowest = std::min(lowest, l);
                }
            double expected = sum / (g * g);
            double got = static_cast<double>(img.direct.at(x, y).x);
            // Only pixels over which the radiance varies by less than 4×: a
            // pixel on a spot's cone edge averages a steep, kinked function,
            // whose jittered-sample estimate keeps a random quadrature error
            // of order (variation) · spp^(−3/4), percent-level there. That is
            // the pixel filter's sampling, not transport error.
            if (!(lowest > 0.25 * expected)) continue;
            worst = std::max(worst, std::abs(got - expected) / expected);
            ++compared;
            // Nothing else is in the scene: light that leaves the plane escapes.
            EXPECT_EQ(img.indirect.at(x, y), glm::vec3(0.0f));
        }
    EXPECT_GT(compared, 100);
    EXPECT_LT(worst, 0.01) << "worst relative error " << worst;
    RecordProperty("worst_relative_error", std::to_string(worst));
}

INSTANTIATE_TEST_SUITE_P(
    Lights, AnalyticDirect,
    ::testing::Values(DirectCase{"Point", "pos=0.2,1.2,-0.1 intensity=3 color=1,0.5,0.25"},
                      DirectCase{"Spot", "pos=0,1.5,0 intensity=5 spot=0.3,-1,0,20,40"}),
    [](const ::testing::TestParamInfo<DirectCase>& p) { return std::string(p.param.name); });

namespace {

double rmse(const ImageRGB& a, const ImageRGB& b) {
    double sum = 0.0;
    for (size_t i = 0; i < a.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            double d = static_cast<double>(a.pixels[i][c]) - static_cast<double>(b.pixels[i][c]);
            sum += d * d;
        }
    return std::sqrt(sum / (3.0 * static_cast<double>(a.pixels.size())));
}

}  // namespace

// The indirect layer's RMSE against a 1024-spp run of itself falls like
// 1/sqrt(spp): from 4 to 64 spp the expected slope in log-log is −0.49 (−0.5,
// diluted slightly by the reference's own noise). Fixed seeds make this
// deterministic; with 24×24×3 values the RMSE ratios carry a few percent of
// sampling error, so the band [−0.6, −0.4] is a wide margin, not a fudge.
TEST(ReferenceConvergence, IndirectErrorShrinksLikeOneOverSqrtSpp) {
    test::TempDir dir;
    defaultCornellScene(4).write(dir.file("box.gltf"));
    Scene scene = loadGltf(dir.file("box.gltf"));
    RayTracer tracer(scene);
    const Camera& camera = scene.camera();
    PunctualLight light = scene.light().at(scene.light().frameTimes().front());
    ReferenceSettings s;
    s.width = s.height = 24;
    s.quiet = true;
    s.samplesPerPixel = 1024;
    s.seed = 999;
    ReferenceImage reference = renderReference(scene, tracer, camera, light, s);
    std::vector<double> errors;
    for (int spp : {4, 16, 64}) {
        s.samplesPerPixel = spp;
        s.seed = static_cast<uint64_t>(spp);
        errors.push_back(
            rmse(renderReference(scene, tracer, camera, light, s).indirect, reference.indirect));
    }
    double slope = std::log(errors[2] / errors[0]) / std::log(16.0);
    EXPECT_GT(slope, -0.6) << errors[0] << " " << errors[1] << " " << errors[2];
    EXPECT_LT(slope, -0.4) << errors[0] << " " << errors[1] << " " << errors[2];
    EXPECT_NEAR(errors[1] / errors[0], 0.5, 0.1);
    EXPECT_NEAR(errors[2] / errors[1], 0.5, 0.1);
    RecordProperty("slope", std::to_string(slope));
}

// The image depends on the seed only, not on the number of threads.
TEST(ReferenceDeterminism, SameSeedSameImageWithOneAndTwoThreads) {
    test::TempDir dir;
    defaultCornellScene(4).write(dir.file("box.gltf"));
    Scene scene = loadGltf(dir.file("box.gltf"));
    RayTracer tracer(scene);
    PunctualLight light = scene.light().at(0.1);
    ReferenceSettings s;
    s.width = 40;
    s.height = 30;
    s.samplesPerPixel = 8;
    s.quiet = true;
    s.threads = 1;
    ReferenceImage one = renderReference(scene, tracer, scene.camera(), light, s);
    s.threads = 2;
    ReferenceImage two = renderReference(scene, tracer, scene.camera(), light, s);
    EXPECT_EQ(one.combined.pixels, two.combined.pixels);
    EXPECT_EQ(one.direct.pixels, two.direct.pixels);
    s.seed = 2;
    ReferenceImage other = renderReference(scene, tracer, scene.camera(), light, s);
    EXPECT_NE(one.indirect.pixels, other.indirect.pixels);
}

// Direct + indirect is the combined layer, and the indirect light of a closed-
// ish box is a substantial, finite fraction of the direct light.
TEST(ReferenceLayers, CombinedIsDirectPlusIndirect) {
    test::TempDir dir;
    defaultCornellScene(4).write(dir.file("box.gltf"));
    Scene scene = loadGltf(dir.file("box.gltf"));
    RayTracer tracer(scene);
    ReferenceSettings s;
    s.width = s.height = 16;
    s.samplesPerPixel = 16;
    s.quiet = true;
    ReferenceImage img = renderReference(scene, tracer, scene.camera(), scene.light().at(0.1), s);
    double direct = 0, indirect = 0;
    for (size_t i = 0; i < img.combined.pixels.size(); ++i) {
        glm::vec3 sum = img.direct.pixels[i] + img.indirect.pixels[i];
        EXPECT_NEAR(img.combined.pixels[i].x, sum.x, 1e-5f * (1.0f + sum.x));
        direct += static_cast<double>(img.direct.pixels[i].x);
        indirect += static_cast<double>(img.indirect.pixels[i].x);
    }
    EXPECT_GT(indirect, 0.1 * direct);
    EXPECT_LT(indirect, 2.0 * direct);
}

// The cornell-moving-light scene (../shared) at frame 1: the ceiling pixel
// straight above the light shows ρ/π · I · cosθ / d², I = 13587.853/683 W/sr
// (its README checked the same quantity in Cycles' DiffDir pass to 0.4 %).
TEST(ReferenceOnSharedScene, CeilingAboveTheLightMatchesTheAnalyticRadiance) {
    std::string path = test::sharedScene("cornell-moving-light/cornell-moving-light.gltf");
    if (path.empty()) GTEST_SKIP() << "../shared/scenes is not present";
    Scene scene = loadGltf(path);
    RayTracer tracer(scene);
    const Camera& camera = scene.camera();
    PunctualLight light = scene.light().at(scene.light().frameTimes()[0]);
    const double ceilingY = 5.488, albedoX = 0.725;
    // Project the ceiling point above the light into the 300×300 image.
    glm::vec3 above(light.positionWorld.x, static_cast<float>(ceilingY), light.positionWorld.z);
    glm::vec3 local = glm::transpose(camera.worldFromCamera) * (above - camera.eyeWorld);
    float tanHalf = std::tan(0.5f * camera.yfovRad);
    int px = static_cast<int>((local.x / -local.z / tanHalf + 1.0f) * 150.0f);
    int py = static_cast<int>((1.0f - local.y / -local.z / tanHalf) * 150.0f);
    ReferenceSettings s;
    s.width = s.height = 300;
    s.samplesPerPixel = 16;
    s.quiet = true;
    ReferenceImage img = renderReference(scene, tracer, camera, light, s);
    double sum = 0.0;
    const int g = 16;
    for (int j = 0; j < g; ++j)
        for (int i = 0; i < g; ++i) {
            glm::dvec3 d(camera.rayDirection(px + (i + 0.5f) / g, py + (j + 0.5f) / g, 300, 300));
            glm::dvec3 eye(camera.eyeWorld);
            glm::dvec3 x = eye + d * ((ceilingY - eye.y) / d.y);
            glm::dvec3 toLight = glm::dvec3(light.positionWorld) - x;
            double d2 = glm::dot(toLight, toLight);
            double cosTheta = -toLight.y / std::sqrt(d2);  // ceiling normal faces −y
            sum += albedoX / 3.141592653589793 * 19.8944 * cosTheta / d2;
        }
    double expected = sum / (g * g);
    double got = static_cast<double>(img.direct.at(px, py).x);
    EXPECT_NEAR(got, expected, 0.01 * expected);
    RecordProperty("relative_error", std::to_string(std::abs(got - expected) / expected));
}

// Clean edges (relume-player --direct-spp): a direct layer traced at 16
// samples per pixel when the cache opens is closer to relume-reference's
// direct layer (1024 paths per pixel, the same box pixel filter) than the
// G-buffer's single sample per pixel, whose error sits on the edges; both
// have the same mean. Fixed seeds: deterministic.
TEST(DirectSamples, MoreDirectSamplesThanTheGBufferAntialiasTheEdges) {
    test::TempDir dir;
    defaultCornellScene(4).write(dir.file("box.gltf"));
    Scene scene = loadGltf(dir.file("box.gltf"));
    RayTracer tracer(scene);
    const std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 1);
    PrecomputeSettings s;
    s.width = 48, s.height = 48, s.quiet = true, s.syncToDisk = false, s.threads = 2;
    s.clampDistance = defaultClampDistance(scene);
    const std::string cacheDir = dir.file("cache");
    runPrecompute(scene, scene.camera(), keys, s, cacheDir,
                  recordedSettings(s, keys, dir.file("box.gltf")), false);
    const PunctualLight light = keys[0].light;
    ReferenceSettings rs;
    rs.width = rs.height = 48;
    rs.samplesPerPixel = 1024;
    rs.quiet = true;
    const ReferenceImage reference = renderReference(scene, tracer, scene.camera(), light, rs);
    PlayerOptions o;
    o.threads = 2;
    CachePlayer gbufferSamples(cacheDir, o);
    o.directSamplesPerPixel = 16;
    CachePlayer ownSamples(cacheDir, o);
    EXPECT_EQ(gbufferSamples.directSamplesPerPixel(), 1u);
    EXPECT_EQ(ownSamples.directSamplesPerPixel(), 16u);
    const ImageRGB a = gbufferSamples.direct({light}), b = ownSamples.direct({light});
    const ImageMetrics ma = compareImages(a, reference.direct),
                       mb = compareImages(b, reference.direct);
    EXPECT_LT(mb.rmse, 0.5 * ma.rmse) << "16 samples " << mb.rmse << ", 1 sample " << ma.rmse;
    EXPECT_NEAR(mb.meanRatio, 1.0, 0.01);
    EXPECT_NEAR(ma.meanRatio, 1.0, 0.03);
    RecordProperty("rmse_1spp", std::to_string(ma.rmse));
    RecordProperty("rmse_16spp", std::to_string(mb.rmse));
}

// relume-reference follows an animated scene camera: with --camera NAME (or
// the scene's first camera animated), frame f is renderReference's image from
// the camera's pose at the frame's time, bit for bit; --camera SPEC stays put.
TEST(ReferenceCamera, FollowsTheSceneCamerasAnimation) {
    test::TempDir dir;
    GltfBuilder b = defaultCornellScene(3);  // light keys at 0, 1/24, 2/24 s
    const int walker = b.addNode("Walker", -1, {1.0f, 1.0f, -2.0f},
                                 glm::angleAxis(3.14159265f, glm::vec3(0, 1, 0)));
    b.addCamera(walker, "Walker", 0.9f, 1.0f);
    b.addRootNode(walker);
    b.addAnimation("Walk", walker, "translation", {0.0f, 2.0f / 24.0f},
                   {{1.0f, 1.0f, -2.0f, 0.0f}, {0.4f, 1.3f, 0.5f, 0.0f}});
    const std::string path = dir.file("walk.gltf");
    b.write(path);
    const Scene scene = loadGltf(path);
    ASSERT_TRUE(scene.sceneCamera(scene.cameraIndex("Walker")).animated());
    const RayTracer tracer(scene);
    ReferenceSettings settings;
    settings.width = 24, settings.height = 16, settings.samplesPerPixel = 2, settings.quiet = true;
    const std::string out = dir.file("f_%d.exr");
    const auto [rc, printed] =
        test::runMain(referenceMain, "relume-reference",
                      {path, "-o", out, "--frames", "1:3", "--camera", "Walker", "--spp", "2",
                       "--resolution", "24x16", "--quiet"});
    ASSERT_EQ(rc, 0) << printed;
    const SceneLight& light = scene.light();
    const std::vector<double> times = light.frameTimes();
    ASSERT_EQ(times.size(), 3u);
    for (int f = 1; f <= 3; ++f) {
        const double t = times[static_cast<size_t>(f - 1)];
        const ReferenceImage expected =
            renderReference(scene, tracer, scene.cameraAt("Walker", t), light.at(t), settings);
        const auto layers = readExr(dir.file("f_" + std::to_string(f) + ".exr"));
        EXPECT_EQ(layers.at("indirect").pixels, expected.indirect.pixels) << "frame " << f;
        EXPECT_EQ(layers.at("direct").pixels, expected.direct.pixels) << "frame " << f;
    }
    // The first and last frames differ (the camera moved); a spec stays put.
    EXPECT_NE(readExr(dir.file("f_1.exr")).at("direct").pixels,
              readExr(dir.file("f_3.exr")).at("direct").pixels);
    const auto [rc2, printed2] = test::runMain(
        referenceMain, "relume-reference",
        {path, "-o", dir.file("s_%d.exr"), "--frames", "1:2", "--camera",
         "eye=1,1,-2 target=1,1,1 fov=50", "--spp", "2", "--resolution", "24x16", "--quiet"});
    ASSERT_EQ(rc2, 0) << printed2;
    const ReferenceImage still =
        renderReference(scene, tracer, parseCameraSpec("eye=1,1,-2 target=1,1,1 fov=50"),
                        light.at(times[1]), settings);
    EXPECT_EQ(readExr(dir.file("s_2.exr")).at("direct").pixels, still.direct.pixels);
}
