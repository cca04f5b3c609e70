#include "relume/scene/texture.h"
#include "relume/core/color.h"

#include <algorithm>
#include <cmath>

namespace relume {

int wrapTexelIndex(int i, int size, Wrap wrap) {
    switch (wrap) {
        case Wrap::ClampToEdge:
            return std::clamp(i, 0, size - 1);
        case Wrap::MirroredRepeat: {
            int period = 2 * size;
            int m = ((i % period) + period) % period;
            return m < size ? m : period - 1 - m;
        }
        case Wrap::Repeat:
        default:
            return ((i % size) + size) % size;
    }
}

glm::vec3 Texture::sample(const glm::vec2& uv) const {
    // Texel centres sit at (i + 0.5) / size.
    float x = uv.x * static_cast<float>(width) - 0.5f;
    float y = uv.y * static_cast<float>(height) - 0.5f;
    if (!std::isfinite(x) || !std::isfinite(y)) return texel(0, 0);
    // Keep the floor in a range where int conversion is exact.
    x = std::clamp(x, -1e7f, 1e7f);
    y = std::clamp(y, -1e7f, 1e7f);
    if (nearest) {
        int ix = wrapTexelIndex(static_cast<int>(std::floor(x + 0.5f)), width, wrapS);
        int iy = wrapTexelIndex(static_cast<int>(std::floor(y + 0.5f)), height, wrapT);
        return texel(ix, iy);
    }
    float fx = std::floor(x), fy = std::floor(y);
    float tx = x - fx, ty = y - fy;
    int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
    int xa = wrapTexelIndex(x0, width, wrapS), xb = wrapTexelIndex(x0 + 1, width, wrapS);
    int ya = wrapTexelIndex(y0, height, wrapT), yb = wrapTexelIndex(y0 + 1, height, wrapT);
    glm::vec3 top = (1.0f - tx) * texel(xa, ya) + tx * texel(xb, ya);
    glm::vec3 bottom = (1.0f - tx) * texel(xa, yb) + tx * texel(xb, yb);
    return (1.0f - ty) * top + ty * bottom;
}

}  // namespace relume
