// relume-player on a surface cache whose scene camera is animated: frame f
// shows the glTF camera at the frame's time (the keys' times on the light's
// animation, or --fps), exactly as SurfaceFrames renders that pose and as a
// JSON trajectory of the same cameras plays; a JSON frame's camera and
// --camera SPEC win; a screen cache says that it plays its own camera.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "frame_measures.h"
#include "relume/core/image.h"
#include "relume/estimator/build_settings.h"
#include "relume/live/player_main.h"
#include "relume/player/playback.h"
#include "relume/player/player.h"
#include "relume/player/surface_frames.h"
#include "relume/player/trajectory.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/camera.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/light.h"
#include "relume/scene/scene.h"
#include "relume/transport/keys.h"
#include "relume/transport/surface.h"
#include "test_support.h"

using namespace relume;

namespace {

constexpr int kWidth = 32, kHeight = 24;
constexpr uint64_t kSeed = 5;

// The bundled box with 3 light keys (at 1/24, 2/24 and 3/24 s) and its camera
// (node 7, "Camera") animated from t = 0 to 4/24 s: it dollies in and turns
// 0.2 rad, so that the keys' times and 24 frames/s from the camera's first
// key (0, 1/24, 2/24) give different poses.
struct AnimatedBox {
    test::TempDir dir;
    std::string scenePath, surfaceDir, screenDir;
};

void bake(AnimatedBox& box, bool surface) {
    const Scene scene = loadGltf(box.scenePath);
    const std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 4);
    PrecomputeSettings s;
    s.width = 16, s.height = 16;
    s.seed = kSeed;
    s.quiet = true;
    s.syncToDisk = false;
    s.clampDistance = defaultClampDistance(scene);
    std::string& dir = surface ? box.surfaceDir : box.screenDir;
    dir = box.dir.file(surface ? "surface" : "screen");
    if (surface) {
        s.surface = true;
        s.texelSize = 0.1;
        const SurfaceTexels atlas = makeSurfaceTexels(scene, s.texelSize, 0);
        s.width = static_cast<int>(atlas.atlas.width);
        s.height = static_cast<int>(atlas.atlas.height);
    }
    // As relume-precompute records keys taken along the light's animation.
    BuildSettings recorded = recordedSettings(s, keys, box.scenePath);
    recorded.keys = {KeySource::Kind::Animation, scene.light().atRest.name, {}, keys.size()};
    runPrecompute(scene, scene.camera(), keys, s, dir, recorded, false);
}

void makeAnimatedBox(AnimatedBox& box, bool screenToo = false) {
    GltfBuilder b = defaultCornellScene(3);
    const glm::quat q0 = glm::angleAxis(3.14159265f, glm::vec3(0, 1, 0));
    const glm::quat q1 = glm::angleAxis(3.14159265f - 0.2f, glm::vec3(0, 1, 0));
    b.addAnimation("Dolly", 7, "translation", {0.0f, 4.0f / 24.0f},
                   {{1.0f, 1.0f, -2.85f, 0.0f}, {1.3f, 1.1f, -2.2f, 0.0f}});
    b.addAnimation("Pan", 7, "rotation", {0.0f, 4.0f / 24.0f},
                   {{q0.x, q0.y, q0.z, q0.w}, {q1.x, q1.y, q1.z, q1.w}});
    box.scenePath = box.dir.file("box.gltf");
    b.write(box.scenePath);
    bake(box, true);
    if (screenToo) bake(box, false);
}

// The frame SurfaceFrames renders for `lights` from `camera`, at the player's
// size, samples and seed (the cache's).
Frame renderAt(SurfaceFrames& frames, const std::vector<PunctualLight>& lights,
               const Camera& camera) {
    SurfaceView view;
    view.camera = camera;
    view.width = kWidth, view.height = kHeight, view.samplesPerPixel = 1, view.seed = kSeed;
    return frames.render(lights, view);
}

// The file's direct and indirect layers equal the frame's, bit for bit.
void expectFileIsFrame(const std::string& path, const Frame& frame) {
    const auto layers = readExr(path);
    ASSERT_EQ(layers.at("direct").width, kWidth) << path;
    EXPECT_TRUE(layers.at("direct").pixels == frame.direct.pixels) << path;
    EXPECT_TRUE(layers.at("indirect").pixels == frame.indirect.pixels) << path;
}

// A camera spec for a trajectory: eye, a target one unit ahead, up, fov.
std::string spec(const Camera& c) {
    const glm::vec3 e = c.eyeWorld, t = e - c.worldFromCamera[2], u = c.worldFromCamera[1];
    return fmt::format(
        "eye={:.9g},{:.9g},{:.9g} target={:.9g},{:.9g},{:.9g} up={:.9g},{:.9g},{:.9g} "
        "fov={:.9g}",
        e.x, e.y, e.z, t.x, t.y, t.z, u.x, u.y, u.z,
        static_cast<double>(c.yfovRad) * 180.0 / 3.14159265358979323846);
}

}  // namespace

// The keys' own animation: frame k shows the camera at key k's time on the
// light's animation (k/24 s), the very frame SurfaceFrames renders from that
// pose; the JSON trajectory of the same lights with those poses as explicit
// "camera" specs plays the same frames (to the specs' rounding); and the
// camera does move (frame 1 is not the cache's still camera).
TEST(SurfaceCameraAnimation, TheGltfCamerasAnimationDrivesTheKeysFrames) {
    AnimatedBox box;
    makeAnimatedBox(box);
    const std::string pattern = box.dir.file("a_%d.exr");
    ASSERT_EQ(test::runPlayer({box.surfaceDir, "-o", pattern, "--quiet", "--resolution", "32x24",
                               "--spp", "1"}),
              0);
    CachePlayer player(box.surfaceDir, {});
    SurfaceFrames frames(player);
    const SceneCamera camera = player.scene().sceneCamera(0);
    ASSERT_TRUE(camera.animated());
    ASSERT_EQ(player.keyLights().size(), 3u);
    nlohmann::json walk = {{"frames", nlohmann::json::array()}};
    for (size_t k = 0; k < 3; ++k) {
        const std::vector<PunctualLight> lights = {player.keyLights()[k]};
        // The key's time as relume-precompute took it (the file's float key times).
        const Camera posed = camera.at(player.scene().light().frameTimes()[k]);
        expectFileIsFrame(box.dir.file(fmt::format("a_{}.exr", k + 1)),
                          renderAt(frames, lights, posed));
        nlohmann::json frame = lightToJson(lights[0]);
        frame["camera"] = spec(posed);
        walk["frames"].push_back(frame);
    }
    const ImageRGB still =
        combinedImage(renderAt(frames, {player.keyLights()[0]}, player.camera()));
    const ImageRGB first = readExr(box.dir.file("a_1.exr")).at("");
    EXPECT_GT(test::rmseOf(first, still), 0.05 * test::meanOf(still)) << "the camera did not move";

    const std::string walkPath = box.dir.file("walk.json");
    std::ofstream(walkPath) << walk.dump();
    ASSERT_EQ(test::runPlayer({box.surfaceDir, "-o", box.dir.file("j_%d.exr"), "--quiet",
                               "--trajectory", walkPath, "--resolution", "32x24", "--spp", "1"}),
              0);
    for (int f = 1; f <= 3; ++f) {
        const ImageRGB a = readExr(box.dir.file(fmt::format("a_{}.exr", f))).at("");
        const ImageRGB j = readExr(box.dir.file(fmt::format("j_{}.exr", f))).at("");
        EXPECT_LE(test::rmseOf(a, j), 1e-3 * test::meanOf(a)) << "frame " << f;
    }
}

// Frames without times of their own (a JSON trajectory without cameras, a
// still --light) follow the camera at 24 frames/s from its first key, or
// --fps F; a JSON frame's camera wins; --camera SPEC is fixed and refuses
// --fps; a screen cache says in one line that it plays its own camera.
TEST(SurfaceCameraAnimation, FpsJsonCamerasSpecsAndScreenCaches) {
    AnimatedBox box;
    makeAnimatedBox(box, true);
    CachePlayer player(box.surfaceDir, {});
    SurfaceFrames frames(player);
    const SceneCamera camera = player.scene().sceneCamera(0);
    const PunctualLight light = parseLightSpec("pos=1,1.5,1 intensity=2");
    const Camera fixed = parseCameraSpec("eye=1,1,-2 target=1,1,1 fov=50");

    // Frame 1 carries a camera, frame 2 none: it shows the animation at 1/24 s.
    const std::string walkPath = box.dir.file("walk.json");
    nlohmann::json walk = {{"frames", {lightToJson(light), lightToJson(light)}}};
    walk["frames"][0]["camera"] = "eye=1,1,-2 target=1,1,1 fov=50";
    std::ofstream(walkPath) << walk.dump();
    ASSERT_EQ(test::runPlayer({box.surfaceDir, "-o", box.dir.file("w_%d.exr"), "--quiet",
                               "--trajectory", walkPath, "--resolution", "32x24", "--spp", "1"}),
              0);
    expectFileIsFrame(box.dir.file("w_1.exr"), renderAt(frames, {light}, fixed));
    expectFileIsFrame(box.dir.file("w_2.exr"), renderAt(frames, {light}, camera.at(1.0 / 24.0)));

    // A still light at 12 frames/s: the camera's 4/24 s make frames at 0, 1/12 and 2/12 s.
    ASSERT_EQ(test::runPlayer({box.surfaceDir, "-o", box.dir.file("l_%d.exr"), "--quiet", "--light",
                               "pos=1,1.5,1 intensity=2", "--fps", "12", "--resolution", "32x24",
                               "--spp", "1"}),
              0);
    EXPECT_FALSE(std::filesystem::exists(box.dir.file("l_4.exr")));
    expectFileIsFrame(box.dir.file("l_3.exr"), renderAt(frames, {light}, camera.at(2.0 / 12.0)));

    // --camera SPEC is a fixed camera: --fps does not apply.
    testing::internal::CaptureStderr();
    EXPECT_EQ(
        test::runPlayer({box.surfaceDir, "-o", box.dir.file("x.exr"), "--light", "pos=1,1.5,1",
                         "--camera", "eye=1,1,-2 target=1,1,1 fov=50", "--fps", "12"}),
        2);
    std::string said = testing::internal::GetCapturedStderr();
    EXPECT_NE(said.find("--fps: only applies when the frames follow an animated scene camera, "
                        "and --camera SPEC is a fixed camera"),
              std::string::npos)
        << said;

    // A screen cache plays the camera it was built for, and says so.
    test::CapturedLog log;
    ASSERT_EQ(
        test::runPlayer({box.screenDir, "-o", box.dir.file("s.exr"), "--frames", "1:1", "--quiet"}),
        0);
    EXPECT_TRUE(log.contains("camera 'Camera' is animated, but " + box.screenDir +
                             " is a screen cache: it plays the camera it was built for, still"))
        << (log.warnings().empty() ? std::string("no warning") : log.warnings().front());
}
