#include "relume/precompute/keys.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>

#include <nlohmann/json.hpp>

#include "relume/scene/error.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {

std::vector<Key> keysFromAnimation(const SceneLight& light, const std::vector<double>& frameTimes,
                                   uint32_t treesPerKey) {
    std::vector<Key> keys;
    for (double t : frameTimes) keys.push_back({light.at(t), treesPerKey, t});
    return keys;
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
    std::ifstream in(path);
    if (!in) throw SceneError(path, "file", "cannot open");
    nlohmann::json j;
    try {
        in >> j;
    } catch (const std::exception& e) {
        throw SceneError(path, "JSON", e.what());
    }
    if (!j.is_object() || !j.contains("keys") || !j["keys"].is_array() || j["keys"].empty())
        throw SceneError(path, "keys",
                         "expected {\"keys\": [ {\"pos\": [x,y,z]}, ... ]} with at least one key");
    auto vec3 = [&](const nlohmann::json& v, const std::string& element) {
        if (!v.is_array() || v.size() != 3) throw SceneError(path, element, "expected [x, y, z]");
        glm::vec3 r;
        for (int i = 0; i < 3; ++i) {
            if (!v[static_cast<size_t>(i)].is_number())
                throw SceneError(path, element, "expected numbers");
            r[i] = v[static_cast<size_t>(i)].get<float>();
            if (!std::isfinite(r[i])) throw SceneError(path, element, "not finite");
        }
        return r;
    };
    std::vector<Key> keys;
    for (size_t i = 0; i < j["keys"].size(); ++i) {
        const auto& k = j["keys"][i];
        std::string element = "keys[" + std::to_string(i) + "]";
        if (!k.is_object() || !k.contains("pos"))
            throw SceneError(path, element, "needs \"pos\": [x, y, z]");
        Key key;
        key.trees = treesPerKey;
        key.light.name = "key " + std::to_string(i + 1);
        key.light.positionWorld = vec3(k["pos"], element + ".pos");
        glm::vec3 color =
            k.contains("color") ? vec3(k["color"], element + ".color") : glm::vec3(1.0f);
        float intensity = 1.0f;
        if (k.contains("intensity")) {
            if (!k["intensity"].is_number() || !(k["intensity"].get<float>() >= 0))
                throw SceneError(path, element + ".intensity",
                                 "expected a non-negative number (W/sr)");
            intensity = k["intensity"].get<float>();
        }
        if (color.x < 0 || color.y < 0 || color.z < 0)
            throw SceneError(path, element + ".color", "must not be negative");
        key.light.intensityWattsPerSr = color * intensity;
        if (k.contains("spot")) {
            const auto& s = k["spot"];
            if (!s.is_array() || s.size() != 5)
                throw SceneError(path, element + ".spot",
                                 "expected [dx, dy, dz, innerDeg, outerDeg]");
            glm::vec3 dir = vec3(nlohmann::json{s[0], s[1], s[2]}, element + ".spot");
            double inner = s[3].get<double>(), outer = s[4].get<double>();
            if (glm::length(dir) <= 0 || !(inner >= 0 && inner < outer && outer <= 90))
                throw SceneError(path, element + ".spot",
                                 "needs a non-zero axis and 0 <= inner < outer <= 90 degrees");
            key.light.type = PunctualLight::Type::Spot;
            key.light.directionWorld = glm::normalize(dir);
            key.light.innerConeRad = static_cast<float>(inner * 3.14159265358979323846 / 180.0);
            key.light.outerConeRad = static_cast<float>(outer * 3.14159265358979323846 / 180.0);
        }
        keys.push_back(key);
    }
    return keys;
}

}  // namespace relume
