// Albedo textures: linear RGB texels decoded from sRGB images, sampled with
// the glTF sampler's wrap modes and filter.
#pragma once

#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

enum class Wrap { Repeat, ClampToEdge, MirroredRepeat };

struct Texture {
    std::string name;
    int width = 0;
    int height = 0;
    std::vector<glm::vec3> texelsLinear;  // row-major, row 0 at the top (glTF v = 0)
    Wrap wrapS = Wrap::Repeat;
    Wrap wrapT = Wrap::Repeat;
    bool nearest = false;  // glTF magFilter NEAREST; otherwise bilinear

    // Linear RGB at texture coordinate uv (glTF: u right, v down). No mipmaps:
    // a pixel sample is a point sample of the texture (pixel supersampling
    // does the filtering).
    glm::vec3 sample(const glm::vec2& uv) const;
    const glm::vec3& texel(int x, int y) const {
        return texelsLinear[static_cast<size_t>(y) * width + x];
    }
};

// Maps integer texel coordinate i (any int) into [0, size) under `wrap`.
int wrapTexelIndex(int i, int size, Wrap wrap);

}  // namespace relume
