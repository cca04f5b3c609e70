// Lights in JSON files (key lists, trajectories): one object per light,
//   {"pos": [x,y,z], "color": [r,g,b], "intensity": I, "spot": [dx,dy,dz,innerDeg,outerDeg]},
// everything but "pos" optional, with the meaning and defaults of the
// command-line light syntax (intensity in W/sr, cone half-angles in degrees).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "relume/scene/light.h"

namespace relume {

// Reads a JSON file whose top level is an object with a non-empty array named
// `arrayName` and returns that array. Throws FileError naming the file and
// "file", "JSON" or the array.
nlohmann::json readJsonArray(const std::string& path, const std::string& arrayName);

// One light object. `element` names it in errors ("keys[3]"); throws
// FileError(path, element + ".field", ...).
PunctualLight lightFromJson(const nlohmann::json& object, const std::string& path,
                            const std::string& element);

}  // namespace relume
