// The ranges every number that enters relume must lie in: flags, key lists,
// trajectories, cache records (docs/scenes.md, "Limits"). Values outside them
// are refused with the one-line error of their source, never clamped.
#pragma once

#include <cstddef>
#include <string>

#include <glm/glm.hpp>

namespace relume {

class Scene;
struct PunctualLight;

// Any coordinate (light, key, camera) in scene units: far inside float range
// and far below Embree's own limit (its rays are invalid from about 1.8e19).
inline constexpr double kMaxCoordinate = 1e9;
// Radiant intensity of one light, W/sr per channel (colour × intensity).
// Bounded so that weights and pixel values stay finite in float.
inline constexpr double kMaxIntensity = 1e9;
// Lights, keys and the camera must lie within the scene's bounding box grown
// by this many bounding-box diagonals on every side.
inline constexpr float kSceneRegionGrowth = 10.0f;
// Lights in one frame (--light flags, a trajectory frame, a viewer request):
// each costs a visibility ray per tree and a shadow ray per G-buffer sample.
inline constexpr size_t kMaxLightsPerFrame = 64;

// The message for a point outside the scene's region ("" when inside):
// "(x, y, z) lies outside the scene's region (lo)..(hi), its bounds grown by
// 10 diagonals". Callers throw it with their own source (flag, file, element).
std::string outsideSceneRegion(const Scene& scene, const glm::vec3& p);

// Why `light` cannot be used, or "" when it can: a coordinate beyond
// ±kMaxCoordinate (or outside `scene`'s region when one is given), a colour ×
// intensity that is negative, not finite or above kMaxIntensity, a spot whose
// axis is not a unit vector or whose cones break 0 ≤ inner < outer ≤ 90°.
// Every source of lights (flags, key lists, trajectories, glTF animation,
// cache records) passes its lights through this one check.
std::string unusableLight(const PunctualLight& light, const Scene* scene = nullptr);

}  // namespace relume
