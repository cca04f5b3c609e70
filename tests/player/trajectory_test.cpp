// Light trajectories (relume/player/trajectory.h): JSON frames of several
// lights, lightToJson's round trip, and strict numbers and fields.
#include <algorithm>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "relume/core/error.h"
#include "relume/player/trajectory.h"
#include "relume/scene/light.h"
#include "test_support.h"

namespace relume {
namespace {

using nlohmann::json;

TEST(Trajectory, JsonFramesMayHoldSeveralLightsAndLightToJsonRoundTrips) {
    test::TempDir dir;
    const std::string path = dir.file("set.json");
    std::ofstream(path) << R"({"frames": [{"pos": [1, 1.5, 1]},
        {"lights": [{"pos": [1, 1.5, 1], "color": [1, 0.5, 0.25], "intensity": 4},
                    {"pos": [0.5, 1.5, 1], "spot": [0, -1, 0, 20, 40]}]}]})";
    auto frames = loadTrajectoryFrames(path);
    ASSERT_EQ(frames.size(), 2u);
    ASSERT_EQ(frames[0].size(), 1u);
    ASSERT_EQ(frames[1].size(), 2u);
    EXPECT_EQ(frames[1][0].intensityWattsPerSr, glm::vec3(4.0f, 2.0f, 1.0f));
    EXPECT_EQ(frames[1][1].type, PunctualLight::Type::Spot);
    // One light per frame is what loadTrajectory promises: named refusal.
    try {
        loadTrajectory(path);
        FAIL() << "a two-light frame accepted as one light";
    } catch (const std::exception& e) {
        EXPECT_NE(std::string(e.what()).find("frames[1]"), std::string::npos) << e.what();
    }
    for (const PunctualLight& l : frames[1]) {
        const json j = lightToJson(l);
        const std::string again = dir.file("again.json");
        std::ofstream(again) << json{{"frames", json::array({j})}}.dump();
        const PunctualLight back = loadTrajectory(again).at(0);
        EXPECT_NEAR(glm::length(back.positionWorld - l.positionWorld), 0.0f, 1e-6f);
        EXPECT_NEAR(glm::length(back.intensityWattsPerSr - l.intensityWattsPerSr), 0.0f, 1e-5f);
        EXPECT_EQ(back.type, l.type);
        EXPECT_NEAR(back.outerConeRad, l.outerConeRad, 1e-6f);
    }
    // Too many lights in a frame: the frame named.
    std::string many = R"({"frames": [{"lights": [)";
    for (int i = 0; i < 65; ++i) many += std::string(i ? "," : "") + R"({"pos": [1, 1.5, 1]})";
    std::ofstream(dir.file("many.json")) << many << "]}]}";
    EXPECT_THROW(loadTrajectoryFrames(dir.file("many.json")), std::exception);
}

// Trajectory files are read as strictly as flags: a CSV number is the whole
// field, finite and decimal (parse::number: "0x10" is refused, never 16), its
// ranges the --light syntax's; a JSON field relume does not know is refused.
// Each refusal names the file, the line or element, and the field.
TEST(Trajectory, NumbersAreStrictAndUnknownFieldsRefused) {
    test::TempDir dir;
    auto errorOf = [&](const std::string& name, const std::string& text) -> std::string {
        const std::string path = dir.file(name);
        std::ofstream(path) << text;
        try {
            loadTrajectoryFrames(path);
        } catch (const FileError& e) {
            const std::string what = e.what();
            return what.substr(std::min(what.size(), dir.file("").size()));
        }
        return "";
    };
    EXPECT_EQ(errorOf("ok.csv", "x, y, z, intensity\n1, 1.5, 1, 2\n# a comment\n1.2,1.5,1\n"), "");
    EXPECT_EQ(loadTrajectory(dir.file("ok.csv")).at(0).intensityWattsPerSr, glm::vec3(2.0f));
    EXPECT_EQ(errorOf("hex.csv", "0x10,1.5,1\n"),
              "hex.csv: line 1: field 1: expected a finite number, got '0x10' (a line is "
              "x,y,z[,r,g,b][,intensity])");
    EXPECT_EQ(errorOf("suffix.csv", "1,1.5,1\n1,1.5,1m\n"),
              "suffix.csv: line 2: field 3: expected a finite number, got '1m' (a line is "
              "x,y,z[,r,g,b][,intensity])");
    EXPECT_EQ(errorOf("inf.csv", "1,1.5,1\n1,inf,1\n"),
              "inf.csv: line 2: field 2: expected a finite number, got 'inf' (a line is "
              "x,y,z[,r,g,b][,intensity])");
    EXPECT_EQ(errorOf("comma.csv", "1,1.5,1,\n"),
              "comma.csv: line 1: field 4: expected a number, got an empty value (a line is "
              "x,y,z[,r,g,b][,intensity])");
    EXPECT_EQ(errorOf("negative.csv", "1,1.5,1,-2\n"),
              "negative.csv: line 1 intensity: must not be negative (W/sr), got -2");
    EXPECT_EQ(
        errorOf("colour.json", R"({"frames": [{"pos": [1, 1.5, 1], "colour": [1, 0, 0]}]})"),
        "colour.json: frames[0]: unknown field 'colour' (known: pos, color, intensity, spot)");
    EXPECT_EQ(errorOf("set.json", R"({"frames": [{"lights": [{"pos": [1, 1.5, 1]}], "t": 0}]})"),
              "set.json: frames[0]: unknown field 't' (known: lights)");
    EXPECT_EQ(errorOf("in-set.json",
                      R"({"frames": [{"lights": [{"pos": [1, 1.5, 1], "intensty": 2}]}]})"),
              "in-set.json: frames[0].lights[0]: unknown field 'intensty' (known: pos, color, "
              "intensity, spot)");
    EXPECT_EQ(errorOf("top.json", R"({"frames": [{"pos": [1, 1.5, 1]}], "fps": 24})"),
              "top.json: file: unknown field 'fps' (known: frames)");
}

}  // namespace
// A JSON frame may carry a camera beside its light or its lights (a surface
// cache's walk-through); frames without one, and CSV trajectories, have none;
// a bad camera is refused naming the file and the frame's camera.
TEST(Trajectory, JsonFramesMayCarryACamera) {
    test::TempDir dir;
    const std::string path = dir.file("walk.json");
    std::ofstream(path) << R"({"frames": [
        {"pos": [1, 1.5, 1], "camera": "eye=1,1,-2 target=1,1,1 fov=50"},
        {"lights": [{"pos": [1, 1.5, 1]}], "camera": "eye=0,1,-2 target=1,1,1 up=0,1,0 fov=40"},
        {"pos": [1, 1.4, 1]}]})";
    const auto frames = loadTrajectoryFrames(path);
    ASSERT_EQ(frames.size(), 3u);
    EXPECT_EQ(frames[1][0].positionWorld, glm::vec3(1.0f, 1.5f, 1.0f));
    const auto cameras = loadTrajectoryCameras(path, frames.size());
    ASSERT_EQ(cameras.size(), 3u);
    ASSERT_TRUE(cameras[0] && cameras[1]);
    EXPECT_FALSE(cameras[2]);
    EXPECT_EQ(cameras[0]->eyeWorld, glm::vec3(1.0f, 1.0f, -2.0f));
    EXPECT_NEAR(cameras[1]->yfovRad, 40.0 * 3.14159265358979 / 180.0, 1e-6);
    // It looks along −Z of its axes: towards the target.
    EXPECT_NEAR(cameras[0]->worldFromCamera[2].z, -1.0f, 1e-6f);
    const std::string csv = dir.file("path.csv");
    std::ofstream(csv) << "1,1.5,1\n1,1.4,1\n";
    EXPECT_EQ(loadTrajectoryCameras(csv, 2).size(), 2u);
    EXPECT_FALSE(loadTrajectoryCameras(csv, 2)[1]);
    for (const char* bad :
         {R"("camera": "eye=1,1 target=1,1,1 fov=50")", R"("camera": {"eye": [1, 1, -2]})"}) {
        const std::string badPath = dir.file("bad.json");
        std::ofstream(badPath) << R"({"frames": [{"pos": [1, 1.5, 1]}, {"pos": [1, 1.5, 1], )" +
                                      std::string(bad) + "}]}";
        try {
            loadTrajectoryCameras(badPath, 2);
            ADD_FAILURE() << "accepted " << bad;
        } catch (const FileError& e) {
            EXPECT_NE(std::string(e.what()).find("bad.json: frames[1].camera"), std::string::npos)
                << e.what();
        }
    }
}

}  // namespace relume
