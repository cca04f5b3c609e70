// relume-player: plays a cache for the keys' own animation, another
// trajectory, or any set of lights, into multi-layer EXR (and PNG) frames;
// with --online it grows the cache while it plays (relume/live/growth.h).
#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <sstream>

#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/core/frame_path.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/core/memory.h"
#include "relume/core/parse.h"
#include "relume/estimator/build_settings.h"
#include "relume/live/growth.h"
#include "relume/live/online_playback.h"
#include "relume/live/player_main.h"
#include "relume/player/playback.h"
#include "relume/player/player.h"
#include "relume/player/surface_frames.h"
#include "relume/player/trajectory.h"
#include "relume/scene/camera.h"
#include "relume/scene/error.h"
#include "relume/scene/limits.h"
#include "relume/scene/scene.h"
#include "relume/scene/scene_options.h"
#include "relume/transport/keys.h"

#include <fmt/format.h>
#include <glm/gtc/constants.hpp>

namespace relume {

namespace {

// --lightmaps and --gltf for frame f (1-based) of a surface cache.
void exportLitAtlas(SurfaceFrames& frames, const CachePlayer& player,
                    const std::vector<PunctualLight>& lights, size_t f, const cli::Args& args,
                    const PlaybackOptions& playback, const std::string& cacheDir) {
    auto pathOf = [&](const char* flag) {
        const std::string pattern = args.get(flag);
        return hasFrameField(pattern) ? formatFramePath(pattern, static_cast<int>(f)) : pattern;
    };
    SurfaceFrames::LitAtlas atlas = frames.litAtlas(lights);
    if (args.has("--lightmaps"))
        writeExr(pathOf("--lightmaps"), lightmapLayers(atlas),
                 lightmapAttributes("relume-player --lightmaps", cacheDir, lights), playback.exr);
    if (args.has("--gltf"))
        writeFileAtomically(pathOf("--gltf"),
                            litAtlasGlb(player, atlas, playback.exposure, "relume-player"));
}

}  // namespace

namespace {

// The most frames a followed camera's animation makes at --fps (with
// --light): far more than any film, far less than memory.
constexpr size_t kMaxCameraFrames = 1000000;

// A scene's name (a camera's, a light's) for a one-line message: control
// characters as '?', at most 80 characters (parse::quoted).
std::string nameForMessage(const std::string& name) {
    std::string out = parse::quoted(name);
    for (char& c : out)
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7F) c = '?';
    return out;
}

// Whether two cameras have the same pose and field of view to float rounding:
// a cache keeps the floats of the camera it was built for.
bool sameCamera(const Camera& a, const Camera& b) {
    if (glm::length(a.eyeWorld - b.eyeWorld) > 1e-5f * (1.0f + glm::length(a.eyeWorld)))
        return false;
    for (int i = 0; i < 3; ++i)
        if (glm::length(a.worldFromCamera[i] - b.worldFromCamera[i]) > 1e-5f) return false;
    return std::abs(a.yfovRad - b.yfovRad) <= 1e-6f;
}

// The scene camera the cache was built for: the first whose rest pose is the
// cache's own camera (relume-precompute's default, or its --camera NAME).
std::optional<size_t> sceneCameraOfCache(const CachePlayer& player) {
    const Scene& scene = player.scene();
    for (size_t i = 0; i < scene.cameras.size(); ++i)
        if (sameCamera(scene.cameras[i], player.camera())) return i;
    return std::nullopt;
}

// The times (seconds) of the cache's keys on the scene light's animation when
// relume-precompute took them along it (its default: the light's key times,
// or --frames N evenly spaced), found by posing the light at either choice's
// times and comparing with the key table; empty when the keys are not all
// such keys (a box, a list, an --append of others). Names the light in `light`.
std::vector<double> keyTimesOnTheLightAnimation(const CachePlayer& player,
                                                const std::string& cacheDir, std::string& light) {
    const BuildSettings built =
        buildSettingsFromJson(player.reader().manifest().layerSettings(0), cacheDir);
    const std::vector<Key>& keys = player.keys();
    if (built.keys.kind != KeySource::Kind::Animation || keys.empty()) return {};
    const Scene& scene = player.scene();
    const auto named =
        std::find_if(scene.lights.begin(), scene.lights.end(),
                     [&](const SceneLight& l) { return l.atRest.name == built.keys.name; });
    if (named == scene.lights.end()) return {};
    light = nameForMessage(named->atRest.name);
    // The key table holds floats of the same poses: a thousandth of a
    // millimetre in a room of metres.
    const float tolerance = 1e-5f * (1.0f + scene.bounds.diagonal());
    for (const std::vector<Key>& candidate : {keysFromAnimation(*named, named->frameTimes(), 1),
                                              keysAlongAnimation(*named, keys.size(), 1)}) {
        if (candidate.size() != keys.size()) continue;
        bool same = true;
        for (size_t k = 0; k < keys.size() && same; ++k)
            same = glm::length(candidate[k].light.positionWorld - keys[k].light.positionWorld) <=
                       tolerance &&
                   glm::length(candidate[k].light.directionWorld - keys[k].light.directionWorld) <=
                       1e-5f;
        if (!same) continue;
        std::vector<double> times;
        for (const Key& k : candidate) times.push_back(k.timeSeconds);
        return times;
    }
    return {};
}

// A surface cache's frames following an animated scene camera.
struct FollowedCamera {
    SceneCamera camera;
    std::vector<double> frameTimes;  // seconds on the scene's timeline, one per frame
    std::string timing;              // where the times come from, for the log
};

// The animated scene camera whose animation a surface cache's frames follow
// (docs/player.md, "Any camera"): --camera NAME's, or without --camera the
// scene camera the cache was built for; none for --camera SPEC (a fixed
// camera), for a static camera, and for a screen cache (which refuses
// --fps itself). Frame f's time: with --fps F, the camera's first key time +
// (f − 1)/F; else the frame's own time where it has one (a glTF trajectory's
// key times, the keys' times on the light's animation); else as with F = 24.
// With --light (one still set of lights) `frames` becomes one frame per
// camera frame at F frames/s, first key to last. Throws UsageError for --fps
// where no animated camera is followed.
std::optional<FollowedCamera> followedCamera(const CachePlayer& player, const cli::Args& args,
                                             const std::string& cacheDir,
                                             std::vector<std::vector<PunctualLight>>& frames) {
    if (!player.reader().manifest().surface()) return std::nullopt;
    const Scene& scene = player.scene();
    const std::string value = args.get("--camera");
    std::string why;
    std::optional<size_t> index;
    if (!args.has("--camera")) {
        index = sceneCameraOfCache(player);
        if (!index) why = "the cache's camera is none of the scene's";
    } else if (isCameraSpec(value)) {
        why = "--camera SPEC is a fixed camera";
    } else {
        index = scene.cameraIndex(value);
    }
    std::optional<FollowedCamera> followed;
    if (index) {
        SceneCamera camera = scene.sceneCamera(*index);
        if (camera.animated())
            followed = FollowedCamera{std::move(camera), {}, ""};
        else
            why = "camera '" + nameForMessage(camera.atRest.name) + "' is not animated";
    }
    if (!followed) {
        if (args.has("--fps"))
            throw UsageError(
                "--fps",
                "only applies when the frames follow an animated scene camera, and " + why);
        return std::nullopt;
    }
    const double fps = args.number("--fps", 24.0, 1e-3, 1e4);
    const std::vector<double> keys = followed->camera.animation.keyTimesSeconds();
    const double t0 = keys.front();
    if (args.has("--light")) {
        const double count = std::floor((keys.back() - t0) * fps + 1e-3) + 1.0;
        if (count > static_cast<double>(kMaxCameraFrames))
            throw UsageError("--fps", fmt::format("{:g} frames/s over camera '{}''s {:g} s make "
                                                  "{:g} frames, more than the {} relume plays",
                                                  fps, nameForMessage(followed->camera.atRest.name),
                                                  keys.back() - t0, count, kMaxCameraFrames));
        followed->frameTimes = followed->camera.frameTimes(fps);
        followed->timing = fmt::format("its animation at {:g} frames/s, under a still light", fps);
        const std::vector<PunctualLight> still = frames.front();  // assign() must not alias
        frames.assign(followed->frameTimes.size(), still);
        return followed;
    }
    if (!args.has("--fps")) {
        std::string light;
        std::vector<double> own = args.has("--trajectory")
                                      ? loadTrajectoryTimes(args.get("--trajectory"))
                                      : keyTimesOnTheLightAnimation(player, cacheDir, light);
        if (!own.empty() && own.size() == frames.size()) {
            followed->frameTimes = std::move(own);
            followed->timing = args.has("--trajectory")
                                   ? "the trajectory's light animation's key times"
                                   : "the keys' times on light '" + light + "''s animation";
            return followed;
        }
    }
    for (size_t f = 0; f < frames.size(); ++f)
        followed->frameTimes.push_back(t0 + static_cast<double>(f) / fps);
    followed->timing = fmt::format("{:g} frames/s from its first key at {:g} s", fps, t0);
    return followed;
}

// Why `camera` cannot be played, or "" when it can: its eye outside the
// scene's region, or its axes not finite unit vectors (a zero scale).
std::string unusableCamera(const Camera& camera, const Scene& scene) {
    for (int i = 0; i < 3; ++i) {
        const float length = glm::length(camera.worldFromCamera[i]);
        if (!(std::abs(length - 1.0f) < 1e-3f))
            return "its world transform is singular (a zero scale) or not finite";
    }
    if (!std::isfinite(camera.eyeWorld.x) || !std::isfinite(camera.eyeWorld.y) ||
        !std::isfinite(camera.eyeWorld.z))
        return "its eye is not finite";
    const std::string outside = outsideSceneRegion(scene, camera.eyeWorld);
    return outside.empty() ? "" : "eye " + outside;
}

}  // namespace

int playerMain(int argc, const char* const* argv) {
    // Frames are made and dropped every frame: keep their pages (memory.h).
    reuseFreedBuffersUpTo(size_t{64} << 20);
    return cli::guardedMain("relume-player", [&]() -> int {
        cli::Args args(
            "relume-player",
            "Plays a relume cache: the keys' own animation (default), another trajectory, or one "
            "frame lit by\n"
            "any set of lights, combining the cached tree images with balance-heuristic weights.");
        args.positional("CACHE", "a cache directory written by relume-precompute");
        args.value("-o", "OUT",
                   "output EXR, a pattern such as out/frame_%04d.exr for several frames");
        args.value("--scene", "FILE",
                   "the scene the cache was built from (default: the path the cache records)");
        args.value("--trajectory", "FILE",
                   "play another path: CSV (x,y,z[,r,g,b][,I]), JSON {\"frames\": [...]} or a "
                   "glTF's light animation");
        args.value("--light", "SPEC",
                   "one frame lit by this light \"pos=x,y,z [color=r,g,b] [intensity=W/sr] "
                   "[spot=dx,dy,dz,inner,outer]\"",
                   true);
        args.value("--frames", "A:B", "only frames A..B (1-based, inclusive)");
        args.flag("--png", "also write tone-mapped sRGB PNG previews");
        args.value("--exposure", "STOPS", "PNG exposure in stops (default 0)");
        args.value("--layers", "LIST",
                   "layers summed into the combined image: direct,indirect (default both)");
        args.flag("--no-reuse",
                  "the paper's baseline at key frames: each frame uses only its own key's trees");
        args.value("--threads", "T", "worker threads (default: all cores)");
        args.value("--coverage-probes", "N",
                   "probe rays per light for the coverage estimate (default 256)");
        args.value("--direct-spp", "N",
                   "camera samples per pixel of the direct layer, traced when the cache opens "
                   "(antialiased edges; default: the cache's recorded choice, else the G-buffer's "
                   "samples; 0: the G-buffer's)");
        args.value("--budget-ms", "B",
                   "progressive combine: per frame, stop refining once B milliseconds are spent "
                   "(0.001 to 3600000; the first pass is always shown) and report the weight "
                   "fraction read");
        args.flag("--exact",
                  "the full combine of every tree's image even where the cache has a compact part "
                  "(compact.rlc, built by relume-compact)");
        args.flag("--no-verify", "skip chunk checksum verification (benchmarks)");
        args.flag("--half", "16-bit half channels (finite values beyond ±65504 are clamped to it)");
        args.value("--exr-compression", "NAME",
                   "none, rle, zips, zip, piz (lossless), pxr24, b44, b44a, dwaa, dwab (lossy); "
                   "default none: compressing float frames costs more than rendering them, "
                   "docs/player.md");
        args.value("--exr-threads", "T",
                   "OpenEXR's threads compressing each file (default 0: the writer thread alone)");
        args.value("--write-queue", "N",
                   "frames waiting to be written while the next renders (default 2 with "
                   "compression, 0 without; 0 writes each frame before rendering the next)");
        args.flag("--online",
                  "grow the cache while playing (the paper's online mode): a frame whose light is "
                  "covered under --grow-coverage gets trees shot from that light's position "
                  "(in this process; written to the cache behind the frames), and is rendered "
                  "again with them");
        declareGrowthFlags(args, "--online", "--threads");
        args.value("--window", "N",
                   "with --online: the paper's sliding window; every frame's light position is a "
                   "key (shot when new) and frames weight only the trees of the last N positions' "
                   "keys, balanced over those keys alone (1: no reuse)");
        args.value("--camera", "SPEC",
                   "a surface cache (relume-precompute --surface) only: the camera, \"eye=x,y,z "
                   "target=x,y,z [up=x,y,z] fov=DEG\" (fixed) or the name of one of the scene's "
                   "(default: the cache's own); a scene camera whose glTF node is animated "
                   "moves: frame f shows it at the frame's time (--fps), a JSON trajectory "
                   "frame's \"camera\" winning");
        args.value("--resolution", "WxH",
                   "a surface cache only: the frames' size (default 640x360)");
        args.value("--fps", "F",
                   "a surface cache following an animated scene camera: frame f shows the camera "
                   "at its first key time + (f-1)/F s (default: the frames' own times, a glTF "
                   "trajectory's or the keys' on the light's animation, else F = 24); with "
                   "--light, one frame per 1/F s of the camera's animation");
        args.value("--spp", "N",
                   "a surface cache only: camera samples per pixel, stratified (antialiased "
                   "edges; default: the cache's recorded --direct-spp, else 1)");
        args.value("--lightmaps", "OUT",
                   "a surface cache only: also each frame's lit atlas, EXR (pattern such as "
                   "lm_%04d.exr for several frames): the irradiance on the texels in W/m^2, "
                   "layers direct and indirect, what an engine's lightmap holds");
        args.value(
            "--gltf", "OUT.glb",
            "a surface cache only: also each frame's scene as a binary glTF lit by its "
            "atlas (unlit material, the atlas' radiance as a TEXCOORD_1 texture, tone-mapped "
            "with --exposure), for Blender, three.js or a game engine");
        args.flag("--quiet", "no per-frame lines or progress bar");
        if (!args.parse(argc, argv)) return 0;
        if (!args.has("-o")) throw UsageError("-o", "an output file or pattern is required");
        if (args.has("--light") && args.has("--trajectory"))
            throw UsageError("--light", "give --light (one frame) or --trajectory, not both");
        if (args.has("--no-reuse") && (args.has("--light") || args.has("--trajectory")))
            throw UsageError("--no-reuse", "only applies to the cache's own key frames");
        PlaybackOptions playback;
        playback.noReuse = args.has("--no-reuse");
        playback.png = args.has("--png");
        if (args.has("--layers")) {
            playback.useDirect = playback.useIndirect = false;
            std::stringstream list(args.get("--layers"));
            std::string item;
            while (std::getline(list, item, ',')) {
                if (item == "direct")
                    playback.useDirect = true;
                else if (item == "indirect")
                    playback.useIndirect = true;
                else
                    throw UsageError("--layers",
                                     "unknown layer '" + item + "' (expected direct, indirect)");
            }
        }
        PlayerOptions options;
        options.scenePath = args.get("--scene");
        options.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        options.verifyChecksums = !args.has("--no-verify");
        // The progressive combine refines towards the exact frame: it reads the images.
        options.useCompact = !args.has("--exact") && !args.has("--budget-ms");
        options.coverageProbes =
            static_cast<int>(args.integer("--coverage-probes", 256, 1, 1 << 20));
        if (args.has("--direct-spp"))
            options.directSamplesPerPixel = static_cast<int>(args.integer(
                "--direct-spp", 0, 0, static_cast<long>(cache::ReaderLimits{}.maxSamplesPerPixel)));
        playback.exposure = static_cast<float>(args.number("--exposure", 0.0, -64.0, 64.0));
        playback.progressive = args.has("--budget-ms");
        if (playback.progressive && playback.noReuse)
            throw UsageError("--budget-ms", "the progressive combine does not apply to --no-reuse");
        playback.budgetMs = args.number("--budget-ms", 0.0, 1e-3, 3.6e6);
        playback.exr.half = args.has("--half");
        playback.exr.compression =
            parseExrCompression(args.get("--exr-compression", "none"), "--exr-compression");
        playback.exrThreads = static_cast<int>(args.integer("--exr-threads", 0, 0, 256));
        // Uncompressed writing is a copy into the page cache: overlapping it with
        // rendering only takes a thread from the render (docs/benchmarks.md).
        const bool uncompressed = playback.exr.compression == ExrCompression::None;
        playback.queueDepth =
            static_cast<size_t>(args.integer("--write-queue", uncompressed ? 0 : 2, 0, 64));
        const bool online = growthAsked(args);
        GrowthOptions growthOptions = growthOptionsFromArgs(args, online, "--online");
        if (args.has("--window") && !online)
            throw UsageError("--window", "only applies with --online");
        if (online && (args.has("--no-reuse") || args.has("--budget-ms")))
            throw UsageError("--online",
                             std::string("cannot be combined with ") +
                                 (args.has("--no-reuse") ? "--no-reuse" : "--budget-ms"));
        const auto window = static_cast<size_t>(args.integer("--window", 0, 1, 1 << 20));
        // The growth runs with the player's threads unless told otherwise.
        if (!args.has("--grow-threads")) growthOptions.threads = options.threads;
        const std::string cacheDir = args.positionals()[0];
        const bool quiet = args.has("--quiet");
        if (quiet) log::setVerbose(false);

        auto player = std::make_shared<CachePlayer>(cacheDir, options);
        std::unique_ptr<OnlinePlayback> onlinePlayback;
        if (online) {
            LiveOptions live;
            live.threads = growthOptions.threads;
            live.program = "relume-player";
            onlinePlayback = std::make_unique<OnlinePlayback>(cacheDir, options, growthOptions,
                                                              live, window, player);
        }
        std::vector<std::vector<PunctualLight>> frames =
            framesToPlay(*player, args.all("--light"), args.get("--trajectory"), cacheDir);
        // A surface cache's frames may follow an animated scene camera (with
        // --light, it makes the frames).
        const std::optional<FollowedCamera> followed =
            followedCamera(*player, args, cacheDir, frames);
        playback.cacheDir = cacheDir;
        playback.output = args.get("-o");
        playback.last = frames.size();
        if (args.has("--frames")) {
            const parse::InclusiveRange range = parse::inclusiveRange(
                args.get("--frames"), "--frames", 1, static_cast<long>(frames.size()));
            playback.first = static_cast<size_t>(range.first);
            playback.last = static_cast<size_t>(range.last);
        }
        playback.quiet = quiet;
        FrameRenderer render;
        std::unique_ptr<SurfaceFrames> surfaceFrames;
        SurfaceView view;
        std::vector<std::optional<Camera>> frameCameras;
        if (player->reader().manifest().surface()) {
            for (const char* flag : {"--online", "--no-reuse", "--budget-ms", "--direct-spp"})
                if (args.has(flag))
                    throw UsageError(flag,
                                     "does not apply to a surface cache (" + cacheDir + ") yet");
            view.camera =
                args.has("--camera") ? cameraFromArgs(player->scene(), args) : player->camera();
            if (args.has("--resolution"))
                parseResolution(args.get("--resolution"), view.width, view.height);
            const BuildSettings built =
                buildSettingsFromJson(player->reader().manifest().layerSettings(0), cacheDir);
            view.samplesPerPixel = static_cast<int>(
                args.integer("--spp", std::max(1, built.directSamplesPerPixel), 1,
                             static_cast<long>(cache::ReaderLimits{}.maxSamplesPerPixel)));
            view.seed = built.seed;
            // A JSON trajectory's frames may each carry a camera (a walk-through).
            if (args.has("--trajectory"))
                frameCameras = loadTrajectoryCameras(args.get("--trajectory"), frames.size());
            // The followed camera's pose at every frame played that no trajectory
            // camera replaces: checked as a --camera's before the first frame.
            if (followed)
                for (size_t f = playback.first; f <= playback.last; ++f) {
                    if (f - 1 < frameCameras.size() && frameCameras[f - 1]) continue;
                    const double t = followed->frameTimes[f - 1];
                    const std::string why = unusableCamera(followed->camera.at(t), player->scene());
                    if (!why.empty())
                        throw SceneError(
                            player->scene().sourcePath,
                            fmt::format("camera '{}' at {:g} s (frame {})",
                                        nameForMessage(followed->camera.atRest.name), t, f),
                            why);
                }
            surfaceFrames = std::make_unique<SurfaceFrames>(*player);
            const std::string seenFrom =
                followed
                    ? fmt::format(
                          "seen from camera '{}' along its animation (frame {} at "
                          "{:.4g} s to frame {} at {:.4g} s: {})",
                          nameForMessage(followed->camera.atRest.name), playback.first,
                          followed->frameTimes[playback.first - 1], playback.last,
                          followed->frameTimes[playback.last - 1], followed->timing)
                    : fmt::format("seen from eye ({:.4g}, {:.4g}, {:.4g})", view.camera.eyeWorld.x,
                                  view.camera.eyeWorld.y, view.camera.eyeWorld.z);
            playback.viewDescription = fmt::format(
                "{}: a surface cache ({}x{} texels) {}, {:.3g} degrees vertical field of view, "
                "{}x{} at {} samples per pixel",
                cacheDir, surfaceFrames->atlasWidth(), surfaceFrames->atlasHeight(), seenFrom,
                glm::degrees(view.camera.yfovRad), view.width, view.height, view.samplesPerPixel);
            const size_t playing = playback.last - playback.first + 1;
            for (const char* flag : {"--lightmaps", "--gltf"})
                if (args.has(flag) && playing > 1 && !hasFrameField(args.get(flag)))
                    throw UsageError(flag, "several frames need a pattern such as out_%04d");
            const std::string gltf = args.get("--gltf");
            if (args.has("--gltf") &&
                (gltf.size() < 4 || gltf.compare(gltf.size() - 4, 4, ".glb") != 0))
                throw UsageError("--gltf", "writes binary glTF: the name ends in .glb");
            if (args.has("--lightmaps")) createParentDirectory(args.get("--lightmaps"));
            if (args.has("--gltf")) createParentDirectory(args.get("--gltf"));
            render = [&](size_t f, const std::vector<PunctualLight>& lights) {
                SurfaceView frameView = view;
                if (f - 1 < frameCameras.size() && frameCameras[f - 1])
                    frameView.camera = *frameCameras[f - 1];
                else if (followed)
                    frameView.camera = followed->camera.at(followed->frameTimes[f - 1]);
                Frame frame = surfaceFrames->render(lights, frameView);
                if (args.has("--lightmaps") || args.has("--gltf"))
                    exportLitAtlas(*surfaceFrames, *player, lights, f, args, playback, cacheDir);
                return frame;
            };
        } else {
            for (const char* flag : {"--camera", "--resolution", "--spp", "--fps"})
                if (args.has(flag))
                    throw UsageError(flag, cacheDir +
                                               " is a screen cache: it plays the camera and "
                                               "image it was built for (a cache for any camera "
                                               "is built with relume-precompute --surface)");
            if (args.has("--trajectory")) {
                const auto cameras = loadTrajectoryCameras(args.get("--trajectory"), frames.size());
                for (size_t i = 0; i < cameras.size(); ++i)
                    if (cameras[i])
                        throw FileError(args.get("--trajectory"),
                                        "frames[" + std::to_string(i) + "].camera",
                                        cacheDir +
                                            " is a screen cache: it plays the camera it was "
                                            "built for (a cache for any camera is built with "
                                            "relume-precompute --surface)");
            }
            // The scene camera it was built for may be animated: say that it stays still.
            if (const std::optional<size_t> i = sceneCameraOfCache(*player);
                i && player->scene().sceneCamera(*i).animated())
                log::warn(fmt::format(
                    "{}: camera '{}' is animated, but {} is a screen cache: it plays the camera "
                    "it was built for, still (a cache for any camera is built with "
                    "relume-precompute --surface)",
                    player->scene().sourcePath, nameForMessage(player->scene().cameras[*i].name),
                    cacheDir));
        }
        if (onlinePlayback)
            render = [&](size_t f, const std::vector<PunctualLight>& lights) {
                return onlinePlayback->render(f, lights);
            };
        playFrames([&]() -> CachePlayer& { return *player; }, frames, playback, render);
        return 0;
    });
}

}  // namespace relume
