#include "relume/transport/keys.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>

#include <nlohmann/json.hpp>

#include "relume/core/error.h"
#include "relume/scene/light_json.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {

std::vector<Key> keysFromAnimation(const SceneLight& light, const std::vector<double>& frameTimes,
                                   uint32_t treesPerKey) {
    std::vector<Key> keys;
    for (double t : frameTimes) keys.push_back({light.at(t), treesPerKey, t});
    return keys;
}

std::vector<Key> keysAlongAnimation(const SceneLight& light, size_t count, uint32_t treesPerKey) {
    const std::vector<double> keyframes = light.frameTimes();
    const double t0 = keyframes.front(), t1 = keyframes.back();
    std::vector<double> times;
    for (size_t i = 0; i < count; ++i)
        times.push_back(count == 1 ? t0
                                   : t0 + (t1 - t0) * static_cast<double>(i) /
                                              static_cast<double>(count - 1));
    return keysFromAnimation(light, times, treesPerKey);
}

std::vector<Key> keysFromBox(const glm::vec3& lo, const glm::vec3& hi, uint32_t count,
                             uint64_t seed, uint32_t treesPerKey) {
    glm::vec3 extent = glm::max(hi - lo, glm::vec3(0.0f));
    // Cells per axis in proportion to the extent (a flat box gets one layer).
    float volume =
        std::max(extent.x, 1e-6f) * std::max(extent.y, 1e-6f) * std::max(extent.z, 1e-6f);
    float cell = std::cbrt(volume / static_cast<float>(count));
    glm::ivec3 n(1);
    for (int a = 0; a < 3; ++a)
        n[a] = std::max(1, static_cast<int>(std::round(extent[a] / std::max(cell, 1e-6f))));
    while (static_cast<uint32_t>(n.x * n.y * n.z) < count) {
        int a = extent.x / static_cast<float>(n.x) >= extent.y / static_cast<float>(n.y) ? 0 : 1;
        if (extent.z / static_cast<float>(n.z) > extent[a] / static_cast<float>(n[a])) a = 2;
        ++n[a];
    }
    const uint32_t cells = static_cast<uint32_t>(n.x * n.y * n.z);
    Rng rng(seed, 0x6b657973ull);  // "keys"
    std::vector<uint32_t> order(cells);
    std::iota(order.begin(), order.end(), 0u);
    for (uint32_t i = cells; i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
    std::sort(order.begin(), order.begin() + count);  // keep a spatial order among the chosen cells
    std::vector<Key> keys;
    for (uint32_t k = 0; k < count; ++k) {
        uint32_t c = order[k];
        glm::ivec3 idx(static_cast<int>(c) % n.x, (static_cast<int>(c) / n.x) % n.y,
                       static_cast<int>(c) / (n.x * n.y));
        glm::vec3 u(rng.uniform(), rng.uniform(), rng.uniform());
        Key key;
        key.light.name = "key " + std::to_string(k + 1);
        key.light.positionWorld = lo + extent * (glm::vec3(idx) + u) / glm::vec3(n);
        key.light.intensityWattsPerSr = glm::vec3(1.0f);
        key.trees = treesPerKey;
        keys.push_back(key);
    }
    return keys;
}

std::vector<Key> keysFromJson(const std::string& path, uint32_t treesPerKey) {
    nlohmann::json list = readJsonArray(path, "keys");
    std::vector<Key> keys;
    for (size_t i = 0; i < list.size(); ++i) {
        Key key;
        key.light = lightFromJson(list[i], path, "keys[" + std::to_string(i) + "]");
        key.light.name = "key " + std::to_string(i + 1);
        key.trees = treesPerKey;
        keys.push_back(key);
    }
    return keys;
}

}  // namespace relume
