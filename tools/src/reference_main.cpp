// relume-reference: renders frames of a scene's light animation with the
// reference path tracer into multi-layer EXR files (and PNG previews).
#include <filesystem>
#include <optional>

#include <fmt/format.h>
#include <tbb/task_arena.h>

#include "relume/core/error.h"
#include "relume/core/frame_path.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/core/memory.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene_options.h"
#include "relume/tools/reference.h"

namespace relume {

int referenceMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-reference", [&] {
        cli::Args args(
            "relume-reference",
            "Renders frames of the light animation of a glTF scene with an unbiased path tracer\n"
            "(the ground truth for relume's transport). Writes linear EXR with layers direct,\n"
            "indirect and the combined RGB.");
        args.positional("SCENE", "a .gltf or .glb file");
        args.value("-o", "OUT.exr",
                   "output EXR; with several frames a pattern such as out/frame_%04d.exr");
        args.value("--frame", "K", "frame to render, 1-based (default 1)");
        args.value("--frames", "A:B|all", "a range of frames (1-based, inclusive)");
        args.value("--fps", "F",
                   "resample the light animation at F frames/s (default: its keyframes)");
        args.value("--spp", "N", "samples per pixel, stratified (default 64)");
        args.value("--resolution", "WxH", "image size in pixels (default 300x300)");
        args.value("--seed", "S", "random seed (default 1)");
        args.value("--threads", "T", "worker threads (default: all cores)");
        args.flag("--png", "also write a tone-mapped sRGB PNG preview next to each EXR");
        args.value("--exposure", "STOPS", "exposure of the PNG preview in stops (default 0)");
        args.flag("--quiet", "no progress output");
        declareSceneOptions(args);
        if (!args.parse(argc, argv)) return 0;
        if (!args.has("-o")) throw UsageError("-o", "an output file is required");

        ReferenceSettings settings;
        if (args.has("--resolution"))
            parseResolution(args.get("--resolution"), settings.width, settings.height);
        settings.samplesPerPixel = static_cast<int>(args.integer("--spp", 64, 1, 1 << 20));
        settings.seed =
            static_cast<uint64_t>(args.integer("--seed", 1, 0, std::numeric_limits<long>::max()));
        settings.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        settings.quiet = args.has("--quiet");
        double fps = args.number("--fps", 0.0);
        if (args.has("--fps") && !(fps > 0 && fps <= 10000))
            throw UsageError("--fps", "must be in (0, 10000]");
        float exposure = static_cast<float>(args.number("--exposure", 0.0, -64.0, 64.0));
        if (settings.quiet) log::setVerbose(false);
        // Direct, indirect and combined float RGB images, plus the EXR being written.
        requireMemory(static_cast<uint64_t>(settings.width) *
                          static_cast<uint64_t>(settings.height) * sizeof(float) * 3 * 4,
                      "--resolution",
                      fmt::format("a {}x{} image", settings.width, settings.height));

        Scene scene = loadSceneFromArgs(args.positionals()[0], args);
        Camera camera = cameraFromArgs(scene, args);
        // A scene camera (named, or the first) with an animation is followed:
        // frame f sees from its pose at the frame's time, as relume-player
        // plays a surface cache.
        std::optional<SceneCamera> followed;
        if (!(args.has("--camera") && isCameraSpec(args.get("--camera"))) &&
            !scene.cameras.empty()) {
            SceneCamera c = scene.sceneCamera(scene.cameraIndex(args.get("--camera")));
            if (c.animated()) followed = std::move(c);
        }
        LightTrack lights = lightTrackFromArgs(scene, args, fps);
        std::vector<int> frames = framesFromArgs(args, lights.frameTimes.size());
        const std::string output = args.get("-o");
        if (frames.size() > 1 && !hasFrameField(output))
            throw UsageError(
                "-o", "several frames need a pattern with one %d field, e.g. out/frame_%04d.exr");
        createParentDirectory(hasFrameField(output) ? formatFramePath(output, 0) : output);

        if (followed)
            log::info("following camera '" + followed->atRest.name +
                      "''s animation: each frame from its pose at the frame's time");
        RayTracer tracer(scene);
        log::info("scene " + scene.sourcePath + ": " + std::to_string(scene.triangleCount()) +
                  " triangles, " + std::to_string(lights.frameTimes.size()) +
                  " frames; rendering " + std::to_string(frames.size()) + " at " +
                  std::to_string(settings.width) + "x" + std::to_string(settings.height) + ", " +
                  std::to_string(settings.samplesPerPixel) + " spp, " +
                  std::to_string(settings.threads > 0 ? settings.threads
                                                      : tbb::this_task_arena::max_concurrency()) +
                  " threads");
        double seconds = 0.0;
        uint64_t rays = 0, samples = 0;
        for (int frame : frames) {
            PunctualLight light = lights.at(static_cast<size_t>(frame - 1));
            const double time = lights.frameTimes[static_cast<size_t>(frame - 1)];
            const Camera frameCamera = followed ? followed->at(time) : camera;
            ReferenceImage image = renderReference(scene, tracer, frameCamera, light, settings);
            seconds += image.seconds;
            rays += image.raysTraced;
            samples += image.cameraRays;
            std::string path = hasFrameField(output) ? formatFramePath(output, frame) : output;
            const std::string pos = fmt::format("{:.6g},{:.6g},{:.6g}", light.positionWorld.x,
                                                light.positionWorld.y, light.positionWorld.z);
            writeExr(
                path,
                {{"", &image.combined}, {"direct", &image.direct}, {"indirect", &image.indirect}},
                {{"relume:renderer", "relume-reference (path tracer)"},
                 {"relume:scene", scene.sourcePath},
                 {"relume:frame", std::to_string(frame)},
                 {"relume:time", std::to_string(time)},
                 {"relume:light", light.name + " pos=" + pos},
                 {"relume:spp", std::to_string(settings.samplesPerPixel)},
                 {"relume:seed", std::to_string(settings.seed)}});
            if (args.has("--png"))
                writePngPreview(withExtension(path, ".png"), image.combined, exposure);
            log::info("frame " + std::to_string(frame) + " -> " + path +
                      (args.has("--png") ? " (+ .png)" : "") + ", " +
                      std::to_string(image.seconds).substr(0, 5) + " s");
        }
        std::string first =
            hasFrameField(output) ? formatFramePath(output, frames.front()) : output;
        std::string last = hasFrameField(output) ? formatFramePath(output, frames.back()) : output;
        log::info("wrote " + std::to_string(frames.size()) + " frame(s): " + first +
                  (frames.size() > 1 ? " ... " + last : "") +
                  (args.has("--png") ? " (and .png previews)" : ""));
        log::info(
            fmt::format("done: {} frame(s) in {:.2f} s; {:.1f} M rays, {:.2f} Mrays/s, {:.1f} ns "
                        "per sample per "
                        "pixel",
                        frames.size(), seconds, static_cast<double>(rays) * 1e-6,
                        seconds > 0 ? static_cast<double>(rays) * 1e-6 / seconds : 0.0,
                        samples ? seconds * 1e9 / static_cast<double>(samples) : 0.0));
        return 0;
    });
}

}  // namespace relume
