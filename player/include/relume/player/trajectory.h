// Light trajectories for playback: per-frame lights from a CSV, a JSON or the
// light animation of a glTF file.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "relume/scene/camera.h"
#include "relume/scene/light.h"

namespace relume {

// CSV: one frame per line, "x,y,z" optionally followed by ",r,g,b" and
// ",intensity" (W/sr); '#' starts a comment; a first line that is not numeric
// is a header. JSON: {"frames": [FRAME, ...]}, each FRAME one light object
// {"pos": [x,y,z], "color": [r,g,b], "intensity": I, "spot": [dx,dy,dz,
// innerDeg,outerDeg]} or several, {"lights": [light, ...]} (at most
// kMaxLightsPerFrame). glTF/GLB: the (only, or `lightName`) light's animation
// at its keyframes. Throws FileError naming the file and the line or frame.
std::vector<std::vector<PunctualLight>> loadTrajectoryFrames(const std::string& path,
                                                             const std::string& lightName = "");

// The camera of each frame of a JSON trajectory, where the frame carries one:
// "camera": "eye=x,y,z target=x,y,z [up=x,y,z] fov=DEG" beside its light
// fields or its "lights" (a surface cache plays it: relume-player). Frames
// without one, and CSV and glTF trajectories (`frameCount` frames), give
// nullopt. Throws FileError naming the file and "frames[i].camera".
std::vector<std::optional<Camera>> loadTrajectoryCameras(const std::string& path,
                                                         size_t frameCount);

// The time of each frame of a trajectory, in seconds on its glTF's timeline,
// where the file gives one: a glTF/GLB's frames are its (only, or
// `lightName`) light's key times, as loadTrajectoryFrames plays them (the file
// is loaded again). CSV and JSON frames have no time: empty. Throws as
// loadTrajectoryFrames.
std::vector<double> loadTrajectoryTimes(const std::string& path, const std::string& lightName = "");

// The same for trajectories of one light per frame (FileError naming the
// first frame with several).
std::vector<PunctualLight> loadTrajectory(const std::string& path,
                                          const std::string& lightName = "");

// One light as a trajectory's (or a viewer request's) light object: "color"
// scaled so that its largest channel is 1, "intensity" that channel's W/sr;
// "spot" for spots. lightFromJson(lightToJson(l)) gives l back (to float rounding).
nlohmann::json lightToJson(const PunctualLight& light);

}  // namespace relume
