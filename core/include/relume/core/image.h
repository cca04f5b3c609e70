// Linear RGB images and their files: multi-layer OpenEXR (32-bit float) and
// tone-mapped sRGB PNG previews.
#pragma once

#include <map>
#include <string>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

struct ImageRGB {
    int width = 0;
    int height = 0;
    std::vector<glm::vec3> pixels;  // row-major, row 0 at the top; linear radiance W/(sr·m²)

    ImageRGB() = default;
    ImageRGB(int w, int h)
        : width(w), height(h), pixels(static_cast<size_t>(w) * h, glm::vec3(0.0f)) {}
    glm::vec3& at(int x, int y) { return pixels[static_cast<size_t>(y) * width + x]; }
    const glm::vec3& at(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
};

// One named layer of a multi-layer EXR. The layer named "" is written as the
// plain R, G, B channels (what viewers show first); others as NAME.R etc.
struct ExrLayer {
    std::string name;
    const ImageRGB* image;
};

// Writes float32 channels, ZIP-compressed, with `attributes` as string
// attributes in the header. Writes to PATH.tmp and renames, so a reader never
// sees a half-written file. Throws IoError naming the file.
void writeExr(const std::string& path, const std::vector<ExrLayer>& layers,
              const std::map<std::string, std::string>& attributes = {});

// Reads every RGB layer of an EXR ("" for the plain R, G, B). Throws IoError.
std::map<std::string, ImageRGB> readExr(const std::string& path,
                                        std::map<std::string, std::string>* attributes = nullptr);

// Tone-maps (scale by 2^exposure, clamp, sRGB encode) and writes an 8-bit PNG
// with OpenImageIO. Throws IoError.
void writePngPreview(const std::string& path, const ImageRGB& image, float exposureStops = 0.0f);

}  // namespace relume
