#include "relume/player/trajectory.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "relume/core/error.h"
#include "relume/core/memory.h"
#include "relume/core/parse.h"
#include "relume/scene/camera.h"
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

// A line's fields: x,y,z[,intensity] or x,y,z,r,g,b[,intensity], each a
// finite decimal number as on the command line (parse::number: no
// hexadecimal, inf or nan), re-expressed in the --light syntax so that the
// ranges are the command line's too (parseLightSpec).
std::vector<PunctualLight> fromCsv(const std::string& path) {
    std::istringstream in(readTextFile(path, kCsvBytesPerByte, "CSV"));
    std::vector<PunctualLight> frames;
    std::string line;
    for (int lineNumber = 1; std::getline(in, line); ++lineNumber) {
        if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
        if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
        std::vector<std::string> fields;
        std::stringstream split(line);
        std::string field;
        while (std::getline(split, field, ',')) {
            size_t a = field.find_first_not_of(" \t\r"), b = field.find_last_not_of(" \t\r");
            fields.push_back(a == std::string::npos ? "" : field.substr(a, b - a + 1));
        }
        if (!line.empty() && line.back() == ',') fields.emplace_back();  // "1,2,3,": 4 fields
        const std::string element = "line " + std::to_string(lineNumber);
        size_t numbers = 0, firstBad = fields.size();
        std::string why;
        for (size_t k = 0; k < fields.size(); ++k) {
            try {
                parse::number(fields[k], "");
                ++numbers;
            } catch (const UsageError& e) {
                if (firstBad == fields.size()) firstBad = k, why = e.what() + 2;  // after ": "
            }
        }
        // The first line may be a header: names, not one of them a number.
        if (numbers == 0 && lineNumber == 1) continue;
        if (firstBad < fields.size())
            throw FileError(path, element,
                            "field " + std::to_string(firstBad + 1) + ": " + why +
                                " (a line is x,y,z[,r,g,b][,intensity])");
        if (fields.size() != 3 && fields.size() != 4 && fields.size() != 6 && fields.size() != 7)
            throw FileError(path, element,
                            "expected 3 (x,y,z), 4 (+intensity), 6 (+r,g,b) or 7 numbers, got " +
                                std::to_string(fields.size()));
        std::string spec = "pos=" + fields[0] + "," + fields[1] + "," + fields[2];
        if (fields.size() >= 6) spec += " color=" + fields[3] + "," + fields[4] + "," + fields[5];
        if (fields.size() == 4 || fields.size() == 7) spec += " intensity=" + fields.back();
        PunctualLight l;
        try {
            l = parseLightSpec(spec, element);
        } catch (const UsageError& e) {
            // "line 3 intensity: message", as the file error's element and message.
            const std::string what = e.what();
            throw FileError(path, e.option(),
                            what.substr(std::min(what.size(), e.option().size() + 2)));
        }
        l.name = "trajectory frame " + std::to_string(frames.size() + 1);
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
        // A frame's camera (loadTrajectoryCameras) is not a light's field.
        nlohmann::json frame = list[i];
        if (frame.is_object()) frame.erase("camera");
        if (frame.is_object() && frame.contains("lights")) {
            requireKnownFields(frame, {"lights"}, path, element);
            const nlohmann::json& set = frame["lights"];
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
            lights.push_back(lightFromJson(frame, path, element));
            lights.back().name = name;
        }
        frames.push_back(std::move(lights));
    }
    return frames;
}

std::vector<std::optional<Camera>> camerasFromJson(const std::string& path) {
    const nlohmann::json list = readJsonArray(path, "frames");
    std::vector<std::optional<Camera>> cameras(list.size());
    for (size_t i = 0; i < list.size(); ++i) {
        if (!list[i].is_object() || !list[i].contains("camera")) continue;
        const std::string element = "frames[" + std::to_string(i) + "].camera";
        const nlohmann::json& spec = list[i]["camera"];
        if (!spec.is_string())
            throw FileError(path, element,
                            "expected a camera spec string \"eye=x,y,z target=x,y,z [up=x,y,z] "
                            "fov=DEG\"");
        try {
            cameras[i] = parseCameraSpec(spec.get<std::string>(), element);
        } catch (const UsageError& e) {
            const std::string what = e.what();
            throw FileError(path, e.option(),
                            what.substr(std::min(what.size(), e.option().size() + 2)));
        }
    }
    return cameras;
}

std::vector<std::vector<PunctualLight>> singleLightFrames(std::vector<PunctualLight> path) {
    std::vector<std::vector<PunctualLight>> frames;
    frames.reserve(path.size());
    for (auto& l : path) frames.push_back({std::move(l)});
    return frames;
}

}  // namespace

std::vector<std::optional<Camera>> loadTrajectoryCameras(const std::string& path,
                                                         size_t frameCount) {
    if (endsWith(path, ".json")) return camerasFromJson(path);
    return std::vector<std::optional<Camera>>(frameCount);
}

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

std::vector<double> loadTrajectoryTimes(const std::string& path, const std::string& lightName) {
    if (!endsWith(path, ".gltf") && !endsWith(path, ".glb")) return {};
    return loadGltf(path).light(lightName).frameTimes();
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
