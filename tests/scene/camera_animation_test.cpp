// A glTF camera's animation (SceneCamera): the camera posed at any time by its
// node chain's channels, against poses worked out by hand from glTF's rules
// (local = T·R·S, world = the ancestors' product, LINEAR slerped rotations,
// STEP, CUBICSPLINE, clamping outside the keys), and bad animation data named
// in one line.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "built_scene.h"
#include "relume/scene/error.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;
using relume::test::loadBuilt;
using relume::test::loadError;
using relume::test::TempDir;

namespace {

void expectNear(const glm::vec3& a, const glm::vec3& b, float tol, const std::string& what) {
    EXPECT_NEAR(a.x, b.x, tol) << what;
    EXPECT_NEAR(a.y, b.y, tol) << what;
    EXPECT_NEAR(a.z, b.z, tol) << what;
}

// A one-triangle scene (vertices (0,0,0), (1,0,0), (0,1,0)) with a light, for
// a camera to be added.
GltfBuilder triangleScene() {
    GltfBuilder b;
    const int mesh = b.addMesh("Tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, -1);
    b.addRootNode(b.addNode("Tri", mesh));
    const int lamp = b.addNode("Lamp", -1, {0.3f, 0.3f, 1.0f});
    b.addPointLight(lamp, "Lamp", glm::vec3(1.0f), 683.0f);
    b.addRootNode(lamp);
    return b;
}

glm::vec4 xyzw(const glm::quat& q) {
    return {q.x, q.y, q.z, q.w};
}

// The camera's −Z, +X and +Y in world space.
glm::vec3 forward(const Camera& c) {
    return c.worldFromCamera * glm::vec3(0, 0, -1);
}
glm::vec3 right(const Camera& c) {
    return c.worldFromCamera * glm::vec3(1, 0, 0);
}
glm::vec3 up(const Camera& c) {
    return c.worldFromCamera * glm::vec3(0, 1, 0);
}

}  // namespace

// A rig at (1, 0, 0), scaled 2, turns 0° → 90° about +Y over t ∈ [0, 2] s
// (LINEAR: slerp); its child, the camera, slides from (0, 0, 2) to (0, 2, 2)
// in the rig's frame over the same keys. At t = 1: the rig at 45°, the child
// at (0, 1, 2), so the eye is (1, 0, 0) + R_y(45°)·2·(0, 1, 2)
// = (1 + 2√2, 2, 2√2), with R_y(θ)(x, y, z) = (x cos θ + z sin θ, y,
// −x sin θ + z cos θ); the camera looks along R_y(45°)(0, 0, −1) = (−h, 0, −h),
// right (h, 0, −h), up +Y (h = √½): the rig's scale moves the eye, not the axes.
TEST(CameraAnimation, AParentsAnimationAndScaleMoveTheCameraAsGltfSays) {
    GltfBuilder b = triangleScene();
    const int rig = b.addNode("Rig", -1, {1, 0, 0}, glm::quat(1, 0, 0, 0), glm::vec3(2.0f));
    const int cam = b.addNode("CamNode", -1, {0, 0, 2});
    b.addCamera(cam, "Cam", 0.8f, 1.0f);
    b.addChild(rig, cam);
    b.addRootNode(rig);
    const glm::quat q0(1, 0, 0, 0), q1 = glm::angleAxis(1.5707963267948966f, glm::vec3(0, 1, 0));
    b.addAnimation("Turn", rig, "rotation", {0.0f, 2.0f}, {xyzw(q0), xyzw(q1)});
    b.addAnimation("Rise", cam, "translation", {0.0f, 2.0f}, {{0, 0, 2, 0}, {0, 2, 2, 0}});
    TempDir dir;
    const Scene s = loadBuilt(b, dir);
    ASSERT_EQ(s.cameras.size(), 1u);
    ASSERT_EQ(s.cameraAnimations.size(), 1u);
    const SceneCamera c = s.sceneCamera(s.cameraIndex("Cam"));
    EXPECT_TRUE(c.animated());
    EXPECT_EQ(c.frameTimes(), (std::vector<double>{0.0, 2.0}));
    EXPECT_EQ(c.frameTimes(2.0), (std::vector<double>{0.0, 0.5, 1.0, 1.5, 2.0}));
    const float h = std::sqrt(0.5f), r2 = std::sqrt(2.0f);

    const Camera mid = c.at(1.0);
    EXPECT_EQ(mid.name, "Cam");
    EXPECT_EQ(mid.yfovRad, 0.8f);
    expectNear(mid.eyeWorld, {1 + 2 * r2, 2, 2 * r2}, 1e-5f, "eye at 1 s");
    expectNear(forward(mid), {-h, 0, -h}, 1e-6f, "forward at 1 s");
    expectNear(right(mid), {h, 0, -h}, 1e-6f, "right at 1 s");
    expectNear(up(mid), {0, 1, 0}, 1e-6f, "up at 1 s");
    // Scene::cameraAt is the same pose.
    expectNear(s.cameraAt("Cam", 1.0).eyeWorld, mid.eyeWorld, 0.0f, "cameraAt");

    // At the last key: 90°, the child at (0, 2, 2): eye (1, 0, 0) + 2·(2, 2, 0).
    const Camera end = c.at(2.0);
    expectNear(end.eyeWorld, {5, 4, 0}, 1e-5f, "eye at 2 s");
    expectNear(forward(end), {-1, 0, 0}, 1e-6f, "forward at 2 s");
    // Outside the keys the first and last key hold.
    expectNear(c.at(-3.0).eyeWorld, {1, 0, 4}, 1e-6f, "eye before the keys");
    expectNear(c.at(7.0).eyeWorld, end.eyeWorld, 0.0f, "eye after the keys");
    // A quarter of the way: 22.5°, the child at (0, 0.5, 2).
    const float a = 0.39269908f;
    expectNear(c.at(0.5).eyeWorld, {1 + 4 * std::sin(a), 1, 4 * std::cos(a)}, 1e-5f,
               "eye at 0.5 s");
    expectNear(forward(c.at(0.5)), {-std::sin(a), 0, -std::cos(a)}, 1e-6f, "forward at 0.5 s");
}

// STEP holds the earlier key up to the next; CUBICSPLINE is glTF's Hermite
// with tangents scaled by the key interval: keys at 0 and 2 s, values 0 and 1
// along x, out-tangent of the first 1, in-tangent of the second 0, so at
// u = ½: (u³ − 2u² + u)·2·1 + (−2u³ + 3u²)·1 = 0.25 + 0.5 = 0.75.
TEST(CameraAnimation, StepAndCubicSplineKeysAsGltfSays) {
    for (const std::string interpolation : {"STEP", "CUBICSPLINE"}) {
        GltfBuilder b = triangleScene();
        const int cam = b.addNode("Cam", -1, {0, 0, 2});
        b.addCamera(cam, "Cam", 0.8f, 1.0f);
        b.addRootNode(cam);
        if (interpolation == "STEP")
            b.addAnimation("Hop", cam, "translation", {0.0f, 1.0f, 2.0f},
                           {{0, 0, 2, 0}, {1, 0, 2, 0}, {2, 0, 2, 0}}, "STEP");
        else
            b.addAnimation("Glide", cam, "translation", {0.0f, 2.0f},
                           {{9, 9, 9, 0},
                            {0, 0, 2, 0},
                            {1, 0, 0, 0},
                            {0, 0, 0, 0},
                            {1, 0, 2, 0},
                            {9, 9, 9, 0}},
                           "CUBICSPLINE");
        TempDir dir;
        const SceneCamera c = loadBuilt(b, dir).sceneCamera(0);
        if (interpolation == "STEP") {
            EXPECT_EQ(c.at(0.99).eyeWorld.x, 0.0f);
            EXPECT_EQ(c.at(1.0).eyeWorld.x, 1.0f);
            EXPECT_EQ(c.at(1.5).eyeWorld.x, 1.0f);
            EXPECT_EQ(c.at(2.5).eyeWorld.x, 2.0f);
        } else {
            EXPECT_NEAR(c.at(1.0).eyeWorld.x, 0.75f, 1e-6f);
            EXPECT_EQ(c.at(2.0).eyeWorld.x, 1.0f);  // the value, not a tangent
            EXPECT_EQ(c.at(2.0).eyeWorld.z, 2.0f);
        }
    }
}

// A camera without animation is constant (its rest pose at every time, one
// frame); an animated camera's rest pose, the one Scene::camera() and the
// scene's hash use, stays its node's own transform, whatever the keys say.
TEST(CameraAnimation, AStaticCameraIsConstantAndAnAnimatedOneKeepsItsNodesRestPose) {
    GltfBuilder b = triangleScene();
    const int still = b.addNode("Still", -1, {0.5f, 0.5f, 3.0f});
    b.addCamera(still, "Still", 0.7f, 1.0f);
    b.addRootNode(still);
    const int moving = b.addNode("Moving", -1, {0, 0, 3});
    b.addCamera(moving, "Moving", 0.7f, 1.0f);
    b.addRootNode(moving);
    b.addAnimation("Dolly", moving, "translation", {1.0f, 2.0f}, {{0, 0, 2, 0}, {0, 0, 1, 0}});
    TempDir dir;
    const Scene s = loadBuilt(b, dir);
    const SceneCamera a = s.sceneCamera(s.cameraIndex("Still"));
    EXPECT_FALSE(a.animated());
    EXPECT_EQ(a.frameTimes(), (std::vector<double>{0.0}));
    EXPECT_EQ(a.frameTimes(24.0), (std::vector<double>{0.0}));
    for (double t : {-1.0, 0.0, 0.4, 100.0}) {
        EXPECT_EQ(a.at(t).eyeWorld, s.camera("Still").eyeWorld) << t;
        EXPECT_EQ(a.at(t).worldFromCamera, s.camera("Still").worldFromCamera) << t;
    }
    const SceneCamera m = s.sceneCamera(s.cameraIndex("Moving"));
    EXPECT_TRUE(m.animated());
    EXPECT_EQ(s.camera("Moving").eyeWorld, glm::vec3(0, 0, 3));  // the node's translation
    EXPECT_EQ(m.at(0.0).eyeWorld, glm::vec3(0, 0, 2));           // the first key holds
    EXPECT_EQ(m.at(1.5).eyeWorld, glm::vec3(0, 0, 1.5f));
    EXPECT_EQ(m.frameTimes(2.0), (std::vector<double>{1.0, 1.5, 2.0}));
    // A scene made in code, without animations: every camera is static.
    Scene made = s;
    made.cameraAnimations.clear();
    EXPECT_FALSE(made.sceneCamera(1).animated());
    EXPECT_EQ(made.cameraAt("Moving", 1.5).eyeWorld, glm::vec3(0, 0, 3));
    EXPECT_THROW(made.cameraIndex("Nobody"), SceneError);
}

// Bad animation data on the camera's chain: one line naming the file and
// the element, as for a light.
TEST(CameraAnimation, BadAnimationDataIsNamedInOneLine) {
    {
        // A zero scale at a key: the camera would have no axes.
        GltfBuilder b = triangleScene();
        const int cam = b.addNode("Cam", -1, {0, 0, 2});
        b.addCamera(cam, "Cam", 0.8f, 1.0f);
        b.addRootNode(cam);
        b.addAnimation("Squash", cam, "scale", {0.0f, 1.0f}, {{1, 1, 1, 0}, {1, 0, 1, 0}});
        const std::string what = loadError(b);
        EXPECT_NE(what.find("scene.gltf: node 2 'Cam' (camera 0 'Cam'): its world transform at "
                            "animation key time 1 s is singular"),
                  std::string::npos)
            << what;
        EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
    {
        // A parent's zero rotation quaternion.
        GltfBuilder b = triangleScene();
        const int rig = b.addNode("Rig");
        const int cam = b.addNode("Cam", -1, {0, 0, 2});
        b.addCamera(cam, "Cam", 0.8f, 1.0f);
        b.addChild(rig, cam);
        b.addRootNode(rig);
        b.addAnimation("Spin", rig, "rotation", {0.0f, 1.0f}, {{0, 0, 0, 1}, {0, 0, 0, 0}});
        const std::string what = loadError(b);
        EXPECT_NE(what.find("(output of animation 0 'Spin' channel 0): rotation value 1 is a zero "
                            "quaternion"),
                  std::string::npos)
            << what;
    }
    {
        // Key times that do not increase.
        GltfBuilder b = triangleScene();
        const int cam = b.addNode("Cam", -1, {0, 0, 2});
        b.addCamera(cam, "Cam", 0.8f, 1.0f);
        b.addRootNode(cam);
        b.addAnimation("Back", cam, "translation", {1.0f, 0.5f}, {{0, 0, 2, 0}, {0, 0, 1, 0}});
        const std::string what = loadError(b);
        EXPECT_NE(what.find("(input of animation 0 'Back' channel 0): key times must increase "
                            "strictly"),
                  std::string::npos)
            << what;
    }
}
