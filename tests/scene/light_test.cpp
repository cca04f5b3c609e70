// Emission profiles and power, checked by numerical integration in double;
// lights in JSON.
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "relume/core/error.h"
#include "relume/scene/light.h"
#include "relume/scene/light_json.h"
#include "test_support.h"

using namespace relume;

TEST(Spot, FalloffFollowsKhrLightsPunctual) {
    PunctualLight l;
    l.type = PunctualLight::Type::Spot;
    l.innerConeRad = 0.2f;
    l.outerConeRad = 0.5f;
    EXPECT_FLOAT_EQ(l.spotAttenuation(std::cos(0.1f)), 1.0f);
    EXPECT_FLOAT_EQ(l.spotAttenuation(std::cos(0.6f)), 0.0f);
    float c = std::cos(0.35f);
    float t = (c - std::cos(0.5f)) / (std::cos(0.2f) - std::cos(0.5f));
    EXPECT_NEAR(l.spotAttenuation(c), t * t, 1e-6f);
}

TEST(Power, PointAndSpotPowerMatchNumericalIntegration) {
    for (auto cones : {std::pair<float, float>{0.0f, 0.785398f},
                       {0.3f, 0.6f},
                       {0.5f, 0.5005f},
                       {1.2f, 1.5707963f}}) {
        PunctualLight l;
        l.type = PunctualLight::Type::Spot;
        l.innerConeRad = cones.first;
        l.outerConeRad = cones.second;
        // ∫ I(ω) dω = 2π ∫_{-1}^{1} att(c) dc, midpoint rule in double.
        const int n = 2000000;
        double sum = 0.0;
        for (int i = 0; i < n; ++i) {
            double c = -1.0 + (i + 0.5) * 2.0 / n;
            sum += static_cast<double>(l.spotAttenuation(static_cast<float>(c)));
        }
        double numeric = 2.0 * 3.141592653589793 * sum * 2.0 / n;
        EXPECT_NEAR(l.totalPowerWatts().x, numeric, 1e-4 * numeric + 1e-6)
            << cones.first << " " << cones.second;
    }
    PunctualLight point;
    point.intensityWattsPerSr = glm::vec3(2.0f);
    EXPECT_NEAR(point.totalPowerWatts().x, 8.0f * 3.14159265f, 1e-5f);
}

// Lights in JSON files (key lists, trajectories) and relume-view's requests:
// a field relume does not know is refused, naming the file, the element and
// the field, never ignored (a misspelt "colour" would give a white light);
// so is one beside the file's array.
TEST(LightJson, UnknownFieldsAreRefusedNamingTheFileTheElementAndTheField) {
    auto errorOf = [](const char* text) -> std::string {
        try {
            lightFromJson(nlohmann::json::parse(text), "keys.json", "keys[0]");
        } catch (const FileError& e) {
            return e.what();
        }
        return "";
    };
    EXPECT_EQ(errorOf(R"({"pos": [1, 2, 3], "colour": [1, 0, 0]})"),
              "keys.json: keys[0]: unknown field 'colour' (known: pos, color, intensity, spot)");
    EXPECT_EQ(errorOf(R"({"pos": [1, 2, 3], "a\nb": 1})"),
              "keys.json: keys[0]: unknown field 'a\\nb' (known: pos, color, intensity, spot)");
    EXPECT_EQ(errorOf(R"({"pos": [1, 2, 3], "color": [1, 0.5, 0], "intensity": 2,
                          "spot": [0, -1, 0, 10, 30]})"),
              "");
    const PunctualLight l = lightFromJson(
        nlohmann::json::parse(R"({"pos": [1, 2, 3], "color": [1, 0.5, 0], "intensity": 2})"),
        "keys.json", "keys[0]");
    EXPECT_EQ(l.intensityWattsPerSr, glm::vec3(2.0f, 1.0f, 0.0f));

    test::TempDir dir;
    const std::string path = dir.file("keys.json");
    std::ofstream(path) << R"({"keys": [{"pos": [1, 2, 3]}], "comment": "two keys"})";
    try {
        readJsonArray(path, "keys");
        ADD_FAILURE() << "a field beside \"keys\" was ignored";
    } catch (const FileError& e) {
        EXPECT_EQ(std::string(e.what()), path + ": file: unknown field 'comment' (known: keys)");
    }
    std::ofstream(path) << R"({"keys": [{"pos": [1, 2, 3]}]})";
    EXPECT_EQ(readJsonArray(path, "keys").size(), 1u);
}
