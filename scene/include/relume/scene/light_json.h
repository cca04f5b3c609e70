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
// `arrayName` and nothing else, and returns that array. The file is sized
// before it is parsed (readTextFile, relume/core/memory.h). Throws FileError
// naming the file and "file", "JSON" or the array.
nlohmann::json readJsonArray(const std::string& path, const std::string& arrayName);

// FileError(path, element, "unknown field 'colour' (known: pos, ...)") for the
// first member of `object` whose name is not in `known`: a misspelt field is
// refused, never ignored.
void requireKnownFields(const nlohmann::json& object, const std::vector<std::string>& known,
                        const std::string& path, const std::string& element);

// One light object: "pos", and optionally "color", "intensity" and "spot",
// nothing else. `element` names it in errors ("keys[3]"); throws
// FileError(path, element + ".field", ...), or FileError(path, element, ...)
// for an unknown field.
PunctualLight lightFromJson(const nlohmann::json& object, const std::string& path,
                            const std::string& element);

}  // namespace relume
