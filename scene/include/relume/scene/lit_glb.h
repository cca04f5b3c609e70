// A scene lit by a baked lightmap, as one binary glTF file (.glb) that any
// glTF viewer shows relit without lighting of its own: Blender, three.js, a
// game engine's importer.
#pragma once

#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

class Scene;

// Writes `scene`'s triangles (world space, one mesh, flat normals of their
// front side) with `lightmapUvs` (3 per triangle, glTF UV space within
// [0, 1]) as TEXCOORD_1, and TEXCOORD_0 the same for viewers that read one
// set only; one double-sided material, unlit (KHR_materials_unlit), whose base
// colour is the image `png` (an sRGB PNG of the atlas' outgoing radiance,
// tone-mapped) read through TEXCOORD_1, linearly filtered, clamped at the
// edges. The buffer and the image lie in the file's binary chunk. Written
// to a temporary file and renamed; throws IoError naming the file, and
// std::invalid_argument when the sizes disagree.
void writeLitGlb(const std::string& path, const Scene& scene,
                 const std::vector<glm::vec2>& lightmapUvs, const std::vector<unsigned char>& png,
                 const std::string& generator);
// The same file's bytes, in memory (std::invalid_argument as above).
std::string litGlbBytes(const Scene& scene, const std::vector<glm::vec2>& lightmapUvs,
                        const std::vector<unsigned char>& png, const std::string& generator);

}  // namespace relume
