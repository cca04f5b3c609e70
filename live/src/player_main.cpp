// relume-player: plays a cache for the keys' own animation, another
// trajectory, or any set of lights, into multi-layer EXR (and PNG) frames;
// with --online it grows the cache while it plays (relume/live/growth.h).
#include <memory>
#include <sstream>

#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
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
#include "relume/scene/lit_glb.h"
#include "relume/scene/scene_options.h"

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
    if (args.has("--lightmaps")) {
        ImageRGB sum = atlas.direct;
        for (size_t i = 0; i < sum.pixels.size(); ++i) sum.pixels[i] += atlas.indirect.pixels[i];
        auto attributes = frameAttributes("relume-player --lightmaps", cacheDir, lights);
        attributes["relume:quantity"] = "irradiance on the texels' front sides, W/m^2";
        writeExr(pathOf("--lightmaps"),
                 {ExrLayer{"", &sum}, ExrLayer{"direct", &atlas.direct},
                  ExrLayer{"indirect", &atlas.indirect}},
                 attributes, playback.exr);
    }
    if (args.has("--gltf")) {
        const cache::ManifestView& m = player.reader().manifest();
        std::vector<glm::vec2> uvs;
        uvs.reserve(3 * m.atlasTriangles.size());
        for (const cache::AtlasTriangleRecord& t : m.atlasTriangles)
            for (int k = 0; k < 3; ++k) uvs.emplace_back(t.uv[k][0], t.uv[k][1]);
        writeLitGlb(pathOf("--gltf"), player.scene(), uvs,
                    encodePngPreview(atlas.radiance, playback.exposure, 6), "relume-player");
    }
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
                   "target=x,y,z [up=x,y,z] fov=DEG\" or the name of one of the scene's "
                   "(default: the cache's own)");
        args.value("--resolution", "WxH",
                   "a surface cache only: the frames' size (default 640x360)");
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
        const std::vector<std::vector<PunctualLight>> frames =
            framesToPlay(*player, args.all("--light"), args.get("--trajectory"), cacheDir);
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
            surfaceFrames = std::make_unique<SurfaceFrames>(*player);
            playback.viewDescription = fmt::format(
                "{}: a surface cache ({}x{} texels) seen from eye ({:.4g}, {:.4g}, {:.4g}), "
                "{:.3g} degrees vertical field of view, {}x{} at {} samples per pixel",
                cacheDir, surfaceFrames->atlasWidth(), surfaceFrames->atlasHeight(),
                view.camera.eyeWorld.x, view.camera.eyeWorld.y, view.camera.eyeWorld.z,
                glm::degrees(view.camera.yfovRad), view.width, view.height, view.samplesPerPixel);
            // A JSON trajectory's frames may each carry a camera (a walk-through).
            if (args.has("--trajectory"))
                frameCameras = loadTrajectoryCameras(args.get("--trajectory"), frames.size());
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
                Frame frame = surfaceFrames->render(lights, frameView);
                if (args.has("--lightmaps") || args.has("--gltf"))
                    exportLitAtlas(*surfaceFrames, *player, lights, f, args, playback, cacheDir);
                return frame;
            };
        } else {
            for (const char* flag : {"--camera", "--resolution", "--spp"})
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
