#include "relume/scene/scene_options.h"

#include <fmt/format.h>

#include "gltf_text.h"
#include "relume/core/error.h"
#include "relume/core/parse.h"
#include "relume/scene/error.h"
#include "relume/scene/limits.h"

namespace relume {

void declareSceneOptions(cli::Args& args, const std::string& lightHelp) {
    args.value("--camera", "SPEC|NAME",
               "camera \"eye=x,y,z target=x,y,z [up=x,y,z] fov=DEG\" (vertical fov), overriding "
               "the scene's; "
               "or the name of a scene camera");
    args.value("--light", "SPEC|NAME",
               !lightHelp.empty()
                   ? lightHelp
                   : "light \"pos=x,y,z [color=r,g,b] [intensity=W/sr] "
                     "[spot=dx,dy,dz,innerDeg,outerDeg]\", or the name of a scene light");
    args.value("--albedo", "R,G,B",
               "replace every surface's albedo (linear RGB, for untextured scenes)");
}

LoadOptions loadOptionsFromArgs(const cli::Args& args) {
    LoadOptions options;
    if (args.has("--albedo")) {
        glm::vec3 a = parseVec3(args.get("--albedo"), "--albedo");
        if (a.x < 0 || a.y < 0 || a.z < 0 || a.x > 1 || a.y > 1 || a.z > 1)
            throw UsageError("--albedo", "each channel must be in [0, 1], got '" +
                                             parse::quoted(args.get("--albedo")) + "'");
        options.albedoOverride = a;
    }
    return options;
}

Scene loadSceneFromArgs(const std::string& path, const cli::Args& args) {
    return loadGltf(path, loadOptionsFromArgs(args));
}

Camera cameraFromArgs(const Scene& scene, const cli::Args& args) {
    std::string value = args.get("--camera");
    const bool spec = !value.empty() && isCameraSpec(value);
    Camera camera = spec ? parseCameraSpec(value, "--camera") : scene.camera(value);
    const std::string outside = outsideSceneRegion(scene, camera.eyeWorld);
    if (!outside.empty()) {
        if (spec) throw UsageError("--camera eye", outside);
        throw SceneError(scene.sourcePath, "camera '" + detail::clip(camera.name) + "'",
                         "eye " + outside);
    }
    return camera;
}

PunctualLight LightTrack::at(size_t frameIndex) const {
    if (fixed) return *fixed;
    return scene->at(frameTimes[frameIndex]);
}

LightTrack lightTrackFromArgs(const Scene& scene, const cli::Args& args, double fps) {
    LightTrack track;
    std::string value = args.get("--light");
    if (!value.empty() && isLightSpec(value)) {
        track.fixed = parseLightSpec(value, "--light");
        const std::string why = unusableLight(*track.fixed, &scene);
        if (!why.empty()) throw UsageError("--light", why);
        track.frameTimes = {0.0};
        return track;
    }
    track.scene = &scene.light(value);
    track.frameTimes = track.scene->frameTimes(fps);
    for (double t : track.frameTimes) {
        const std::string why = unusableLight(track.scene->at(t), &scene);
        if (!why.empty())
            throw SceneError(scene.sourcePath,
                             fmt::format("light '{}' at {:g} s", track.scene->atRest.name, t), why);
    }
    return track;
}

std::vector<int> framesFromArgs(const cli::Args& args, size_t frameCount) {
    const long count = static_cast<long>(frameCount);
    if (args.has("--frame") && args.has("--frames"))
        throw UsageError("--frames", "give either --frame or --frames, not both");
    std::vector<int> frames;
    if (args.has("--frames")) {
        std::string v = args.get("--frames");
        long a = 1, b = count;
        if (v != "all") {
            if (v.find(':') == std::string::npos)
                throw UsageError("--frames", "expected A:B or all, got '" + parse::quoted(v) + "'");
            const parse::InclusiveRange range = parse::inclusiveRange(v, "--frames", 1, count);
            a = range.first;
            b = range.last;
        }
        for (long f = a; f <= b; ++f) frames.push_back(static_cast<int>(f));
    } else {
        frames.push_back(static_cast<int>(args.integer("--frame", 1, 1, count)));
    }
    return frames;
}

}  // namespace relume
