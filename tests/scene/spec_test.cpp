// Command-line values of the scene: light and camera specs, resolutions.
#include <gtest/gtest.h>

#include <cstring>
#include <utility>
#include <vector>

#include "relume/core/error.h"
#include "relume/scene/camera.h"
#include "relume/scene/light.h"

using namespace relume;

TEST(LightSpec, FullSpecParses) {
    PunctualLight l = parseLightSpec("pos=1,2,3 color=1,0.5,0 intensity=4 spot=0,-1,0,10,20");
    EXPECT_EQ(l.positionWorld, glm::vec3(1, 2, 3));
    EXPECT_EQ(l.intensityWattsPerSr, glm::vec3(4, 2, 0));
    EXPECT_EQ(l.type, PunctualLight::Type::Spot);
    EXPECT_EQ(l.directionWorld, glm::vec3(0, -1, 0));
    EXPECT_NEAR(l.innerConeRad, 10.0 * 3.14159265 / 180.0, 1e-6);
    EXPECT_NEAR(l.outerConeRad, 20.0 * 3.14159265 / 180.0, 1e-6);
}

TEST(LightSpec, DefaultsToAOneWattPerSteradianWhitePoint) {
    PunctualLight l = parseLightSpec("pos=0,0,0");
    EXPECT_EQ(l.type, PunctualLight::Type::Point);
    EXPECT_EQ(l.intensityWattsPerSr, glm::vec3(1.0f));
    EXPECT_TRUE(isLightSpec("pos=0,0,0"));
    EXPECT_FALSE(isLightSpec("KeyLight"));
}

TEST(LightSpec, BadValuesNameTheField) {
    auto message = [](const std::string& spec) {
        try {
            parseLightSpec(spec);
        } catch (const UsageError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_NE(message("color=1,1,1").find("missing pos"), std::string::npos);
    EXPECT_NE(message("pos=1,2").find("--light pos"), std::string::npos);
    EXPECT_NE(message("pos=1,2,nan").find("finite"), std::string::npos);
    EXPECT_NE(message("pos=1,2,3 intensity=-1").find("negative"), std::string::npos);
    EXPECT_NE(message("pos=1,2,3 spot=0,0,0,10,20").find("zero"), std::string::npos);
    EXPECT_NE(message("pos=1,2,3 spot=0,-1,0,30,20").find("inner < outer"), std::string::npos);
    EXPECT_NE(message("pos=1,2,3 size=4").find("unknown key 'size'"), std::string::npos);
    EXPECT_NE(message("pos=1,2,3 pos=1,2,3").find("twice"), std::string::npos);
}

TEST(CameraSpec, LooksAtTheTarget) {
    Camera c = parseCameraSpec("eye=0,1,3.5 target=0,1,0 fov=45");
    EXPECT_NEAR(c.yfovRad, 0.785398f, 1e-6f);
    glm::vec3 d = c.rayDirection(50, 50, 100, 100);
    EXPECT_NEAR(d.z, -1.0f, 1e-6f);
    // The top edge of the image is fov/2 above the axis.
    glm::vec3 top = c.rayDirection(50, 0, 100, 100);
    EXPECT_NEAR(std::atan2(top.y, -top.z), 0.392699f, 1e-5f);
    // Aspect from the resolution: the right edge of a 2:1 image.
    glm::vec3 right = c.rayDirection(200, 50, 200, 100);
    EXPECT_NEAR(right.x / -right.z, 2.0f * std::tan(0.392699f), 1e-5f);
}

// CameraRays::directions, eight a step with AVX2 and in its portable tail,
// against direction() one position at a time: the same directions bit for
// bit, for cameras turned every way, odd sizes, a count that is not a
// multiple of eight, and positions on pixel edges, corners and the image's
// far border.
TEST(CameraRays, DirectionsInBulkAreDirectionOneByOne) {
    std::vector<glm::vec2> positions;
    uint32_t state = 12345u;  // a fixed LCG: the same positions every run
    auto next = [&] {
        state = state * 1664525u + 1013904223u;
        return static_cast<float>(state >> 8) / 16777216.0f;
    };
    for (int i = 0; i < 1001; ++i) positions.emplace_back(next() * 1279.0f, next() * 719.0f);
    for (const glm::vec2 p : {glm::vec2(0, 0), glm::vec2(1280, 720), glm::vec2(640, 360),
                              glm::vec2(0.5f, 719.999f), glm::vec2(17, 3)})
        positions.push_back(p);
    for (const char* spec :
         {"eye=0,1,3.5 target=0,1,0 fov=45", "eye=1.3,-2,0.7 target=-4,3,2.5 up=0.2,1,0.1 fov=100",
          "eye=14,16,-12.5 target=14.5,15.5,0 fov=75", "eye=0,0,0 target=0,-1,0.001 fov=10"})
        for (const auto& [w, h] : {std::pair{1280, 720}, std::pair{97, 61}}) {
            const CameraRays rays(parseCameraSpec(spec), w, h);
            for (const SimdLimit limit : {SimdLimit::Scalar, SimdLimit::Avx2}) {
                std::vector<glm::vec3> bulk(positions.size());
                rays.directions(positions.data(), positions.size(), bulk.data(), limit);
                size_t differ = 0;
                for (size_t i = 0; i < positions.size(); ++i) {
                    const glm::vec3 one = rays.direction(positions[i].x, positions[i].y);
                    differ += std::memcmp(&one, &bulk[i], sizeof one) != 0;
                }
                EXPECT_EQ(differ, 0u)
                    << spec << " at " << w << "x" << h << ", limit " << static_cast<int>(limit);
            }
        }
}

TEST(CameraSpec, BadValuesAreUsageErrors) {
    EXPECT_THROW(parseCameraSpec("eye=0,0,0 target=0,0,0 fov=40"), UsageError);
    EXPECT_THROW(parseCameraSpec("eye=0,0,0 target=0,1,0 fov=40"), UsageError);  // up ∥ view
    EXPECT_THROW(parseCameraSpec("eye=0,0,0 target=0,0,1 fov=180"), UsageError);
    EXPECT_THROW(parseCameraSpec("eye=0,0,0 target=0,0,1"), UsageError);
}

TEST(Resolution, ParsesAndRejects) {
    int w = 0, h = 0;
    parseResolution("300x200", w, h);
    EXPECT_EQ(w, 300);
    EXPECT_EQ(h, 200);
    EXPECT_THROW(parseResolution("300", w, h), UsageError);
    EXPECT_THROW(parseResolution("0x10", w, h), UsageError);
    EXPECT_THROW(parseResolution("10x-1", w, h), UsageError);
    EXPECT_THROW(parseResolution("99999999x1", w, h), UsageError);
    EXPECT_THROW(parseResolution("12ax3", w, h), UsageError);
}
