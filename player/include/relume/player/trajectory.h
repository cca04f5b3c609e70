// Light trajectories for playback: per-frame lights from a CSV, a JSON or the
// light animation of a glTF file.
#pragma once

#include <string>
#include <vector>

#include "relume/scene/light.h"

namespace relume {

// CSV: one frame per line, "x,y,z" optionally followed by ",r,g,b" and
// ",intensity" (W/sr); '#' starts a comment; a first line that is not numeric
// is a header. JSON: {"frames": [{"pos": [x,y,z], "color": [r,g,b],
// "intensity": I, "spot": [dx,dy,dz,innerDeg,outerDeg]}, ...]}. glTF/GLB: the
// (only, or `lightName`) light's animation at its keyframes. Throws FileError
// naming the file and the line or frame.
std::vector<PunctualLight> loadTrajectory(const std::string& path,
                                          const std::string& lightName = "");

}  // namespace relume
