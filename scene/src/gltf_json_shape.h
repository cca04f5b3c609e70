// The structure of a glTF file's JSON, checked before tinygltf reads it:
// tinygltf treats a top-level property of the wrong type as absent
// ("accessors": "x" is then "0 accessors"), an optional size that is not a
// non-negative integer as 0, and names no element in its errors. This check
// names the element.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace relume::detail {

// Throws SceneError(path, element, message) at the first property of `root`
// (the file's parsed JSON) whose type or size glTF 2.0 forbids (a buffer's
// byteLength against its data: URI among them). Pure, thread-safe.
void checkGltfJsonShape(const nlohmann::json& root, const std::string& path);

}  // namespace relume::detail
