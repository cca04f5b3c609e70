// Scene, camera and light set-up from the command-line options that the
// programs reading a glTF scene share: --camera, --light, --albedo, --frame(s).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "relume/core/cli.h"
#include "relume/scene/camera.h"
#include "relume/scene/light.h"
#include "relume/scene/scene.h"

namespace relume {

// Declares --camera, --light, --albedo on `args`; `lightHelp` replaces the
// default help of --light (relume-precompute's light gives the keys).
void declareSceneOptions(cli::Args& args, const std::string& lightHelp = "");

// The load options the flags ask for: --albedo (each channel in [0, 1], else
// a UsageError).
LoadOptions loadOptionsFromArgs(const cli::Args& args);

// Loads the scene with --albedo applied (each channel in [0, 1], else a
// UsageError).
Scene loadSceneFromArgs(const std::string& path, const cli::Args& args);

// --camera SPEC overrides, --camera NAME selects, otherwise the scene's first.
Camera cameraFromArgs(const Scene& scene, const cli::Args& args);

// The light animation to render: --light SPEC gives a static light, --light
// NAME selects a scene light, otherwise the scene's only light.
struct LightTrack {
    std::optional<PunctualLight> fixed;  // from the command line
    const SceneLight* scene = nullptr;   // from the file
    std::vector<double> frameTimes;      // seconds, one per frame
    PunctualLight at(size_t frameIndex) const;
};
LightTrack lightTrackFromArgs(const Scene& scene, const cli::Args& args, double fps);

// Parses --frame K / --frames A:B|all into 1-based frame numbers within
// 1..frameCount. Default: frame 1.
std::vector<int> framesFromArgs(const cli::Args& args, size_t frameCount);

}  // namespace relume
