// What the player's surface tests measure of frames, and relume-player run
// in-process.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "relume/core/image.h"
#include "relume/live/player_main.h"

namespace relume::test {

// The mean over every channel of every pixel.
inline double meanOf(const ImageRGB& image) {
    double sum = 0.0;
    for (const glm::vec3& p : image.pixels) sum += double{p.x} + double{p.y} + double{p.z};
    return sum / (3.0 * static_cast<double>(image.pixels.size()));
}

// The root mean square difference over every channel (same sizes).
inline double rmseOf(const ImageRGB& a, const ImageRGB& b) {
    double sum = 0.0;
    for (size_t i = 0; i < a.pixels.size(); ++i) {
        const glm::dvec3 d = glm::dvec3(a.pixels[i]) - glm::dvec3(b.pixels[i]);
        sum += glm::dot(d, d);
    }
    return std::sqrt(sum / (3.0 * static_cast<double>(a.pixels.size())));
}

// relume-player's main with `args` (without the program name); its exit code.
inline int runPlayer(const std::vector<std::string>& args) {
    std::vector<const char*> argv = {"relume-player"};
    for (const std::string& a : args) argv.push_back(a.c_str());
    return playerMain(static_cast<int>(argv.size()), argv.data());
}

}  // namespace relume::test
