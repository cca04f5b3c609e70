#include "relume/player/trajectory.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "relume/core/error.h"
#include "relume/core/parse.h"
#include "relume/scene/light_json.h"
#include "relume/scene/limits.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

bool endsWith(std::string s, const std::string& suffix) {
    for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s.size() >= suffix.size() &&
           s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::vector<PunctualLight> fromCsv(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw FileError(path, "file", "cannot open");
    std::vector<PunctualLight> frames;
    std::string line;
    for (int lineNumber = 1; std::getline(in, line); ++lineNumber) {
        if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
        if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
        std::vector<double> v;
        std::stringstream fields(line);
        std::string field;
        bool numeric = true;
        while (std::getline(fields, field, ',')) {
            size_t a = field.find_first_not_of(" \t\r"), b = field.find_last_not_of(" \t\r");
            field = a == std::string::npos ? "" : field.substr(a, b - a + 1);
            char* end = nullptr;
            double x = std::strtod(field.c_str(), &end);
            if (field.empty() || *end != '\0' || !std::isfinite(x)) numeric = false;
            v.push_back(x);
        }
        std::string element = "line " + std::to_string(lineNumber);
        if (!numeric) {
            if (frames.empty() && lineNumber == 1) continue;  // a header
            throw FileError(path, element, "expected numbers: x,y,z[,r,g,b][,intensity]");
        }
        if (v.size() != 3 && v.size() != 4 && v.size() != 6 && v.size() != 7)
            throw FileError(path, element,
                            "expected 3 (x,y,z), 4 (+intensity), 6 (+r,g,b) or 7 numbers, got " +
                                std::to_string(v.size()));
        PunctualLight l;
        l.name = "trajectory frame " + std::to_string(frames.size() + 1);
        l.positionWorld = glm::vec3(v[0], v[1], v[2]);
        glm::vec3 color(1.0f);
        float intensity = 1.0f;
        if (v.size() >= 6) color = glm::vec3(v[3], v[4], v[5]);
        if (v.size() == 4) intensity = static_cast<float>(v[3]);
        if (v.size() == 7) intensity = static_cast<float>(v[6]);
        if (intensity < 0 || color.x < 0 || color.y < 0 || color.z < 0)
            throw FileError(path, element, "colour and intensity must not be negative");
        l.intensityWattsPerSr = color * intensity;
        frames.push_back(l);
    }
    if (frames.empty()) throw FileError(path, "file", "no frames");
    return frames;
}

// Each frame: one light object, or {"lights": [light, ...]} (several lights).
std::vector<std::vector<PunctualLight>> fromJson(const std::string& path) {
    nlohmann::json list = readJsonArray(path, "frames");
    std::vector<std::vector<PunctualLight>> frames;
    for (size_t i = 0; i < list.size(); ++i) {
        const std::string element = "frames[" + std::to_string(i) + "]";
        const std::string name = "trajectory frame " + std::to_string(i + 1);
        std::vector<PunctualLight> lights;
        if (list[i].is_object() && list[i].contains("lights")) {
            const nlohmann::json& set = list[i]["lights"];
            if (!set.is_array() || set.empty())
                throw FileError(path, element + ".lights", "expected a non-empty array of lights");
            if (set.size() > kMaxLightsPerFrame)
                throw FileError(path, element + ".lights",
                                "at most " + std::to_string(kMaxLightsPerFrame) +
                                    " lights per frame, got " + std::to_string(set.size()));
            for (size_t j = 0; j < set.size(); ++j) {
                lights.push_back(
                    lightFromJson(set[j], path, element + ".lights[" + std::to_string(j) + "]"));
                lights.back().name = name + " light " + std::to_string(j + 1);
            }
        } else {
            lights.push_back(lightFromJson(list[i], path, element));
            lights.back().name = name;
        }
        frames.push_back(std::move(lights));
    }
    return frames;
}

std::vector<std::vector<PunctualLight>> singleLightFrames(std::vector<PunctualLight> path) {
    std::vector<std::vector<PunctualLight>> frames;
    frames.reserve(path.size());
    for (auto& l : path) frames.push_back({std::move(l)});
    return frames;
}

}  // namespace

std::vector<std::vector<PunctualLight>> loadTrajectoryFrames(const std::string& path,
                                                             const std::string& lightName) {
    if (endsWith(path, ".csv")) return singleLightFrames(fromCsv(path));
    if (endsWith(path, ".json")) return fromJson(path);
    if (endsWith(path, ".gltf") || endsWith(path, ".glb")) {
        Scene s = loadGltf(path);
        const SceneLight& l = s.light(lightName);
        std::vector<PunctualLight> frames;
        for (double t : l.frameTimes()) frames.push_back(l.at(t));
        return singleLightFrames(std::move(frames));
    }
    throw FileError(path, "file",
                    "unknown trajectory format (expected .csv, .json, .gltf or .glb)");
}

std::vector<PunctualLight> loadTrajectory(const std::string& path, const std::string& lightName) {
    std::vector<std::vector<PunctualLight>> frames = loadTrajectoryFrames(path, lightName);
    std::vector<PunctualLight> lights;
    for (size_t i = 0; i < frames.size(); ++i) {
        if (frames[i].size() != 1)
            throw FileError(
                path, "frames[" + std::to_string(i) + "]",
                "expected one light per frame, got " + std::to_string(frames[i].size()));
        lights.push_back(std::move(frames[i][0]));
    }
    return lights;
}

nlohmann::json lightToJson(const PunctualLight& light) {
    // colour × intensity: intensity the largest channel, colour in [0, 1].
    const glm::vec3 I = light.intensityWattsPerSr;
    const float peak = std::max({I.x, I.y, I.z});
    const glm::vec3 color = peak > 0.0f ? I / peak : glm::vec3(1.0f);
    nlohmann::json j = {
        {"pos", {light.positionWorld.x, light.positionWorld.y, light.positionWorld.z}},
        {"color", {color.x, color.y, color.z}},
        {"intensity", peak}};
    if (light.type == PunctualLight::Type::Spot)
        j["spot"] = {light.directionWorld.x, light.directionWorld.y, light.directionWorld.z,
                     glm::degrees(light.innerConeRad), glm::degrees(light.outerConeRad)};
    return j;
}

}  // namespace relume
