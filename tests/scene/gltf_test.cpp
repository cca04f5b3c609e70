// glTF loading: facts of real scenes, node transforms, materials, lights,
// units, and every kind of bad input.
#include <cmath>
#include <fstream>
#include <iterator>

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include "built_scene.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/scene/error.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/light.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "relume/scene/scene_options.h"
#include "test_support.h"

using namespace relume;
using relume::test::CapturedLog;
using relume::test::loadBuilt;
using relume::test::loadError;
using relume::test::TempDir;

namespace {

constexpr double kTwoPi = 6.283185307179586;

void expectNear(const glm::vec3& a, const glm::vec3& b, float tol) {
    EXPECT_NEAR(a.x, b.x, tol);
    EXPECT_NEAR(a.y, b.y, tol);
    EXPECT_NEAR(a.z, b.z, tol);
}

// A one-triangle scene; the triangle's vertices are (0,0,0), (1,0,0), (0,1,0)
// in the mesh node's local space.
GltfBuilder triangleScene(int material = -1) {
    GltfBuilder b;
    int mesh = b.addMesh("Tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, material);
    b.addRootNode(b.addNode("Tri", mesh));
    return b;
}

// The bundled Cornell box (4 keys) as dir/a.gltf and, converted by tinygltf, dir/a.glb.
void writeCornellGltfAndGlb(const TempDir& dir) {
    defaultCornellScene(4).write(dir.file("a.gltf"));
    tinygltf::TinyGLTF gltf;
    tinygltf::Model model;
    std::string err, warn;
    ASSERT_TRUE(gltf.LoadASCIIFromFile(&model, &err, &warn, dir.file("a.gltf"))) << err;
    ASSERT_TRUE(gltf.WriteGltfSceneToFile(&model, dir.file("a.glb"), true, true, false, true));
}

}  // namespace

// --- cornell-moving-light (../shared): the facts its README documents ---------

class CornellMovingLight : public ::testing::Test {
  protected:
    void SetUp() override {
        path_ = test::sharedScene("cornell-moving-light/cornell-moving-light.gltf");
        if (path_.empty()) GTEST_SKIP() << "../shared/scenes is not present";
        scene_ = loadGltf(path_);
    }
    std::string path_;
    Scene scene_;
};

TEST_F(CornellMovingLight, HasThirtyTrianglesAndThreeMaterials) {
    EXPECT_EQ(scene_.triangleCount(), 30u);
    expectNear(scene_.bounds.min, {0, 0, 0}, 1e-4f);
    expectNear(scene_.bounds.max, {5.56f, 5.488f, 5.592f}, 1e-4f);
    bool sawRed = false;
    for (const auto& m : scene_.materials)
        if (m.name == "Red") {
            sawRed = true;
            expectNear(m.baseColorFactor, {0.63f, 0.065f, 0.05f}, 1e-5f);
        }
    EXPECT_TRUE(sawRed);
}

TEST_F(CornellMovingLight, LightFollowsTheDocumentedCircle) {
    const SceneLight& light = scene_.light();
    std::vector<double> times = light.frameTimes();
    ASSERT_EQ(times.size(), 100u);
    for (int k : {1, 26, 51}) {
        double theta = kTwoPi * (k - 1) / 100.0;
        EXPECT_NEAR(times[static_cast<size_t>(k - 1)], k / 24.0, 1e-5) << "frame " << k;
        glm::vec3 expected(static_cast<float>(2.78 + 1.5 * std::cos(theta)), 4.5f,
                           static_cast<float>(2.796 + 1.5 * std::sin(theta)));
        expectNear(light.at(times[static_cast<size_t>(k - 1)]).positionWorld, expected, 1e-4f);
    }
}

TEST_F(CornellMovingLight, LightIntensityIsCandelaOver683) {
    const PunctualLight& l = scene_.light().atRest;
    EXPECT_EQ(l.type, PunctualLight::Type::Point);
    // 13587.853 cd / 683 = 19.894 W/sr = 250 W / 4π.
    expectNear(l.intensityWattsPerSr, glm::vec3(19.894f), 1e-3f);
    EXPECT_NEAR(l.totalPowerWatts().x, 250.0f, 0.05f);
}

TEST_F(CornellMovingLight, CameraLooksAlongPlusZWithDocumentedFov) {
    const Camera& c = scene_.camera();
    EXPECT_NEAR(c.yfovRad, 0.686048f, 1e-6f);
    expectNear(c.eyeWorld, {2.78f, 2.73f, -8.0f}, 1e-5f);
    expectNear(c.worldFromCamera * glm::vec3(0, 0, -1), {0, 0, 1}, 1e-5f);
    expectNear(c.worldFromCamera * glm::vec3(0, 1, 0), {0, 1, 0}, 1e-5f);
    // The centre pixel's ray goes straight ahead.
    expectNear(c.rayDirection(150, 150, 300, 300), {0, 0, 1}, 1e-5f);
}

TEST_F(CornellMovingLight, ResamplingAtAFrameRate) {
    // Keys span 1/24 .. 100/24 s: at 24 fps that is the same 100 frames.
    EXPECT_EQ(scene_.light().frameTimes(24.0).size(), 100u);
    EXPECT_EQ(scene_.light().frameTimes(48.0).size(), 199u);
}

// --- the other shared scenes ---------------------------------------------------

TEST(SharedScenes, CornellBoxMcGuireLoadsWithTransformAndWarnsAboutEmission) {
    std::string path = test::sharedScene("cornell-box-mcguire/CornellBox-Original.gltf");
    if (path.empty()) GTEST_SKIP() << "../shared/scenes is not present";
    CapturedLog log;
    Scene s = loadGltf(path);
    EXPECT_EQ(s.triangleCount(), 32u);
    // Its root node rotates Z-up data to Y-up: the floor ends at y = 0, the top near 1.99.
    EXPECT_NEAR(s.bounds.min.y, 0.0f, 1e-3f);
    EXPECT_NEAR(s.bounds.max.y, 1.99f, 0.01f);
    EXPECT_TRUE(log.contains("emissive"));
    EXPECT_THROW(s.light(), SceneError);   // no punctual light
    EXPECT_THROW(s.camera(), SceneError);  // no camera
}

TEST(SharedScenes, PandoraLoads) {
    std::string path = test::sharedScene("pandora-sauerbraten/pandora.gltf");
    if (path.empty()) GTEST_SKIP() << "../shared/scenes is not present";
    Scene s = loadGltf(path);
    EXPECT_EQ(s.triangleCount(), 60694u);
    EXPECT_NEAR(s.bounds.max.y, 22.4f, 0.05f);
    expectNear(s.albedo(0, 0.3f, 0.3f), glm::vec3(0.7f), 1e-6f);
}

TEST(SharedScenes, ChessBoardLoadsWithItsTextures) {
    std::string path = test::sharedScene("chess-board-idmental/chess-board.gltf");
    if (path.empty()) GTEST_SKIP() << "../shared/scenes is not present";
    CapturedLog log;
    Scene s = loadGltf(path);
    // 178,848 in the file, of which 3 have zero area in float and are skipped.
    EXPECT_EQ(s.triangleCount(), 178845u);
    EXPECT_TRUE(log.contains("skipped 3 zero-area triangles"));
    EXPECT_EQ(s.textures.size(), 3u);  // the three baseColor images only
    EXPECT_NEAR(s.bounds.min.x, -157.49f, 0.05f);
    EXPECT_NEAR(s.bounds.max.y, 42.25f, 0.05f);
    // Colour comes only from the textures: albedo varies over the board and
    // differs between black and white pieces.
    glm::vec3 lo(1.0f), hi(0.0f);
    for (uint32_t t = 0; t < s.triangleCount(); t += 997) {
        glm::vec3 a = s.albedo(t, 0.3f, 0.3f);
        lo = glm::min(lo, a);
        hi = glm::max(hi, a);
    }
    EXPECT_LT(lo.x, 0.1f);
    EXPECT_GT(hi.x, 0.4f);
}

// --- the bundled default scene -------------------------------------------------

TEST(DefaultScene, LoadsWithCameraLightAndAnimation) {
    TempDir dir;
    Scene s = loadBuilt(defaultCornellScene(24, 15.0f), dir);
    EXPECT_EQ(s.triangleCount(), 30u);
    EXPECT_EQ(s.light().frameTimes().size(), 24u);
    EXPECT_NEAR(s.light().atRest.totalPowerWatts().x, 15.0f, 1e-3f);
    expectNear(s.camera().worldFromCamera * glm::vec3(0, 0, -1), {0, 0, 1}, 1e-5f);
    // Every key lies inside the room.
    for (double t : s.light().frameTimes()) {
        glm::vec3 p = s.light().at(t).positionWorld;
        EXPECT_TRUE(p.x > 0 && p.x < 2 && p.y > 0 && p.y < 2 && p.z > 0 && p.z < 2);
    }
}

// --- the writer ------------------------------------------------------------------------

// What GltfBuilder is given comes back from the file bit for bit: positions,
// base colours, the camera's eye and field of view, the light's colour,
// intensity and keys. (Texture coordinates: BaseColorTextureIs... below.)
TEST(GltfWriter, ReloadsToTheBuildersInputsBitForBit) {
    GltfBuilder b;
    const glm::vec3 red(0.63f, 0.065f, 0.05f), grey(0.1f, 1.0f / 3.0f, 0.7f);
    const int m0 = b.addMaterial("Red", red), m1 = b.addMaterial("Grey", grey);
    const std::vector<glm::vec3> a = {
        {0.1f, -2.7182817f, 1.0f / 3.0f}, {1e-7f, 3.4e5f, -0.5f}, {0.2f, 0.3f, 0.4f}};
    const std::vector<glm::vec3> c = {{1, 2, 3}, {4, 5, 6.5f}, {7, 8.25f, 1.0f / 7.0f}};
    b.addRootNode(b.addNode("A", b.addMesh("A", a, m0)));
    b.addRootNode(b.addNode("C", b.addMesh("C", c, m1)));
    const glm::vec3 eye(1.0f, 1.0f, -2.85f);
    const int cam = b.addNode("Camera", -1, eye, glm::angleAxis(kPi, glm::vec3(0, 1, 0)));
    b.addCamera(cam, "Camera", 0.686f, 1.0f);
    b.addRootNode(cam);
    const glm::vec3 colour(1.0f, 0.93f, 0.85f);
    const float candela = 15.0f / (4.0f * kPi) * kLumensPerWatt;
    std::vector<float> times;
    std::vector<glm::vec4> keys;
    for (int k = 0; k < 5; ++k) {
        times.push_back(static_cast<float>(k + 1) / 24.0f);
        const float theta = 2.0f * kPi * static_cast<float>(k) / 5.0f;
        keys.emplace_back(1.0f + 0.55f * std::cos(theta), 1.45f, 1.0f + 0.55f * std::sin(theta),
                          0.0f);
    }
    const int light = b.addNode("PointLight", -1, glm::vec3(keys[0]));
    b.addPointLight(light, "PointLight", colour, candela);
    b.addRootNode(light);
    b.addAnimation("Circle", light, "translation", times, keys, "LINEAR");

    TempDir dir;
    Scene s = loadBuilt(b, dir);
    ASSERT_EQ(s.triangleCount(), 2u);
    for (size_t i = 0; i < 3; ++i) {
        EXPECT_EQ(s.positionsWorld[i], a[i]) << i;
        EXPECT_EQ(s.positionsWorld[3 + i], c[i]) << i;
    }
    EXPECT_EQ(s.materials.at(s.materialOfTriangle[0]).baseColorFactor, red);
    EXPECT_EQ(s.materials.at(s.materialOfTriangle[1]).baseColorFactor, grey);
    EXPECT_EQ(s.materials.at(s.materialOfTriangle[1]).name, "Grey");
    EXPECT_EQ(s.albedo(0, 0.2f, 0.3f), red);
    EXPECT_EQ(s.camera().eyeWorld, eye);
    EXPECT_EQ(s.camera().yfovRad, 0.686f);
    expectNear(s.camera().worldFromCamera * glm::vec3(0, 0, -1), {0, 0, 1}, 1e-6f);
    const SceneLight& l = s.light();
    EXPECT_EQ(l.atRest.name, "PointLight");
    EXPECT_EQ(l.atRest.intensityWattsPerSr,
              colour * static_cast<float>(static_cast<double>(candela) /
                                          static_cast<double>(kLumensPerWatt)));
    const std::vector<double> frameTimes = l.frameTimes();
    ASSERT_EQ(frameTimes.size(), times.size());
    for (size_t k = 0; k < times.size(); ++k) {
        EXPECT_EQ(frameTimes[k], static_cast<double>(times[k])) << k;
        EXPECT_EQ(l.at(frameTimes[k]).positionWorld, glm::vec3(keys[k])) << k;
    }
}

TEST(GltfWriter, RawJsonEditsComeLastAndCopiesAreIndependent) {
    GltfBuilder b = triangleScene();
    GltfBuilder copy = b;
    b.json()["nodes"][0]["name"] = "Edited";
    EXPECT_NE(b.toString().find("\"Edited\""), std::string::npos);
    EXPECT_THROW(b.addNode("Late"), std::logic_error);
    EXPECT_EQ(copy.toString().find("\"Edited\""), std::string::npos);
    EXPECT_NO_THROW(copy.addNode("Fine"));
    EXPECT_THROW(GltfBuilder().addAccessor(nullptr, 0, 0, 5126, "VEC5"), std::invalid_argument);
}

// --- node hierarchy ----------------------------------------------------------------

TEST(NodeTransforms, TrsAndMatrixNodesCompose) {
    GltfBuilder b;
    int mesh = b.addMesh("Tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, -1);
    // parent: translate (10,0,0), rotate 90° about Z, scale 2; child: matrix translate (0,0,5).
    int parent = b.addNode("Parent", -1, {10, 0, 0}, glm::angleAxis(1.5707963f, glm::vec3(0, 0, 1)),
                           glm::vec3(2.0f));
    int child = b.addNode("Child", mesh);
    glm::mat4 m(1.0f);
    m[3] = glm::vec4(0, 0, 5, 1);
    b.setNodeMatrix(child, m);
    b.addChild(parent, child);
    b.addRootNode(parent);
    TempDir dir;
    Scene s = loadBuilt(b, dir);
    ASSERT_EQ(s.triangleCount(), 1u);
    // p_world = T · R · S · (p + (0,0,5)): (1,0,0) → scale (2,0,10) → rot (0,2,10) → (10,2,10).
    expectNear(s.positionsWorld[0], {10, 0, 10}, 1e-5f);
    expectNear(s.positionsWorld[1], {10, 2, 10}, 1e-5f);
    expectNear(s.positionsWorld[2], {8, 0, 10}, 1e-5f);
}

TEST(NodeTransforms, InstancedMeshAppearsOncePerNode) {
    GltfBuilder b;
    int mesh = b.addMesh("Tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, -1);
    b.addRootNode(b.addNode("A", mesh));
    b.addRootNode(b.addNode("B", mesh, {0, 0, 3}));
    TempDir dir;
    Scene s = loadBuilt(b, dir);
    ASSERT_EQ(s.triangleCount(), 2u);
    EXPECT_FLOAT_EQ(s.positionsWorld[3].z, 3.0f);
}

TEST(Primitives, StripAndFanAreConvertedToTriangles) {
    GltfBuilder b = triangleScene();
    // Re-declare the primitive as a strip and as a fan over 4 vertices.
    std::vector<glm::vec3> quad = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
    int acc = b.addAccessor(quad.data(), sizeof(glm::vec3) * 4, 4, 5126, "VEC3");
    b.json()["meshes"][0]["primitives"] = {{{"attributes", {{"POSITION", acc}}}, {"mode", 5}},
                                           {{"attributes", {{"POSITION", acc}}}, {"mode", 6}}};
    TempDir dir;
    Scene s = loadBuilt(b, dir);
    EXPECT_EQ(s.triangleCount(), 4u);  // 2 from the strip, 2 from the fan
}

TEST(Primitives, GlbLoadsLikeGltf) {
    TempDir dir;
    ASSERT_NO_FATAL_FAILURE(writeCornellGltfAndGlb(dir));
    Scene a = loadGltf(dir.file("a.gltf")), g = loadGltf(dir.file("a.glb"));
    EXPECT_EQ(a.triangleCount(), g.triangleCount());
    EXPECT_EQ(g.light().frameTimes().size(), 4u);
    for (size_t i = 0; i < a.positionsWorld.size(); ++i)
        EXPECT_EQ(a.positionsWorld[i], g.positionsWorld[i]);
}

// --- materials -------------------------------------------------------------------------

TEST(Materials, DefaultMaterialIsClampedWithOneWarning) {
    CapturedLog log;
    TempDir dir;
    GltfBuilder b = triangleScene();
    b.json()["meshes"][0]["primitives"].push_back(b.json()["meshes"][0]["primitives"][0]);
    Scene s = loadBuilt(b, dir);
    expectNear(s.albedo(0, 0.2f, 0.2f), glm::vec3(kMaxAlbedo), 0.0f);
    int clampWarnings = 0;
    for (const auto& w : log.warnings()) clampWarnings += w.find("clamped") != std::string::npos;
    EXPECT_EQ(clampWarnings, 1);
}

TEST(Materials, AlbedoOverrideReplacesBaseColour) {
    TempDir dir;
    GltfBuilder b;
    int red = b.addMaterial("Red", {0.8f, 0.1f, 0.1f});
    b.addRootNode(b.addNode("Tri", b.addMesh("Tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, red)));
    b.write(dir.file("s.gltf"));
    LoadOptions o;
    o.albedoOverride = glm::vec3(0.5f, 0.4f, 0.3f);
    expectNear(loadGltf(dir.file("s.gltf"), o).albedo(0, 0.1f, 0.1f), {0.5f, 0.4f, 0.3f}, 0.0f);
    expectNear(loadGltf(dir.file("s.gltf")).albedo(0, 0.1f, 0.1f), {0.8f, 0.1f, 0.1f}, 1e-6f);
}

TEST(Materials, BaseColorTextureIsDecodedFromSrgbAndSampledWithWrapModes) {
    TempDir dir;
    // A 2×1 PNG: left texel sRGB 188 (linear ≈ 0.5029), right texel 0.
    unsigned char pixels[6] = {188, 188, 188, 0, 0, 0};
    test::writePngRgb8(dir.file("tex.png"), 2, 1, pixels);
    GltfBuilder b;
    int mat = b.addMaterial("Tex", {0.5f, 1.0f, 1.0f});
    std::vector<glm::vec2> uv = {{0.25f, 0.5f}, {1.25f, 0.5f}, {0.25f, 0.5f}};  // u beyond 1 wraps
    b.addRootNode(b.addNode("Tri", b.addMesh("Tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, mat, uv)));
    auto& j = b.json();
    j["images"] = {{{"uri", "tex.png"}}};
    j["samplers"] = {
        {{"wrapS", 10497}, {"wrapT", 33071}, {"magFilter", 9728}}};  // REPEAT, CLAMP, NEAREST
    j["textures"] = {{{"source", 0}, {"sampler", 0}}};
    j["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", 0}};
    Scene s = loadBuilt(b, dir);
    ASSERT_EQ(s.textures.size(), 1u);
    const float linear188 = std::pow((188.0f / 255.0f + 0.055f) / 1.055f, 2.4f);
    EXPECT_NEAR(s.textures[0].texel(0, 0).x, linear188, 1e-4f);
    // Vertex 0 (u = 0.25) is the left texel; vertex 1 (u = 1.25) wraps to it too.
    expectNear(s.albedo(0, 0.0f, 0.0f), glm::vec3(0.5f, 1.0f, 1.0f) * linear188, 1e-4f);
    expectNear(s.albedo(0, 1.0f, 0.0f), glm::vec3(0.5f, 1.0f, 1.0f) * linear188, 1e-4f);
    // Halfway between them (u = 0.75) lies in the right, black texel.
    expectNear(s.albedo(0, 0.5f, 0.0f), glm::vec3(0.0f), 1e-6f);
}

// --- lights ------------------------------------------------------------------------------

TEST(Lights, SpotConeColourAndDirectionFromTheNode) {
    GltfBuilder b = triangleScene();
    // Node rotated −90° about X: its −Z points down (−Y).
    int node = b.addNode("Spot", -1, {0, 2, 0}, glm::angleAxis(-1.5707963f, glm::vec3(1, 0, 0)));
    b.addSpotLight(node, "Spot", {1.0f, 0.5f, 0.25f}, 683.0f, 0.2f, 0.4f);
    b.addRootNode(node);
    TempDir dir;
    Scene s = loadBuilt(b, dir);
    const PunctualLight& l = s.light("Spot").atRest;
    EXPECT_EQ(l.type, PunctualLight::Type::Spot);
    expectNear(l.intensityWattsPerSr, {1.0f, 0.5f, 0.25f}, 1e-6f);
    expectNear(l.directionWorld, {0, -1, 0}, 1e-5f);
    expectNear(l.positionWorld, {0, 2, 0}, 1e-6f);
    EXPECT_FLOAT_EQ(l.innerConeRad, 0.2f);
    EXPECT_FLOAT_EQ(l.outerConeRad, 0.4f);
    expectNear(l.radiantIntensity({0, -1, 0}), {1.0f, 0.5f, 0.25f}, 1e-6f);
    expectNear(l.radiantIntensity(glm::normalize(glm::vec3(1, -1, 0))), glm::vec3(0.0f), 0.0f);
}

TEST(Lights, SeveralLightsNeedAName) {
    GltfBuilder b = triangleScene();
    for (const char* name : {"Key", "Fill"}) {
        int node = b.addNode(name, -1, {0, 1, 1});
        b.addPointLight(node, name, glm::vec3(1.0f), 683.0f);
        b.addRootNode(node);
    }
    TempDir dir;
    Scene s = loadBuilt(b, dir);
    try {
        s.light();
        FAIL() << "expected an ambiguity error";
    } catch (const SceneError& e) {
        EXPECT_NE(std::string(e.what()).find("'Key', 'Fill'"), std::string::npos) << e.what();
    }
    EXPECT_EQ(s.light("Fill").atRest.name, "Fill");
    EXPECT_THROW(s.light("Rim"), SceneError);
}

TEST(Lights, AnimatedParentMovesTheLight) {
    GltfBuilder b = triangleScene();
    int parent = b.addNode("Rig");
    int lamp = b.addNode("Lamp", -1, {1, 0, 0});
    b.addPointLight(lamp, "Lamp", glm::vec3(1.0f), 683.0f);
    b.addChild(parent, lamp);
    b.addRootNode(parent);
    // The rig turns 90° about Y between t = 0 and t = 1 (LINEAR slerp).
    glm::quat q0(1, 0, 0, 0), q1 = glm::angleAxis(1.5707963f, glm::vec3(0, 1, 0));
    b.addAnimation("Turn", parent, "rotation", {0.0f, 1.0f},
                   {{q0.x, q0.y, q0.z, q0.w}, {q1.x, q1.y, q1.z, q1.w}});
    TempDir dir;
    Scene s = loadBuilt(b, dir);
    const SceneLight& l = s.light();
    expectNear(l.at(0.0).positionWorld, {1, 0, 0}, 1e-6f);
    expectNear(l.at(1.0).positionWorld, {0, 0, -1}, 1e-6f);
    float h = std::sqrt(0.5f);
    expectNear(l.at(0.5).positionWorld, {h, 0, -h}, 1e-5f);
    EXPECT_EQ(l.frameTimes().size(), 2u);
    EXPECT_EQ(l.frameTimes(10.0).size(), 11u);
}

// --- bad input: one line naming the file and the element --------------------------------

struct BadCase {
    const char* file;
    const char* element;
};

class BadScene : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadScene, ThrowsSceneErrorNamingFileAndElement) {
    const BadCase& c = GetParam();
    std::string path = test::badScene(c.file);
    try {
        Scene s = loadGltf(path);
        // Some files are valid glTF but lack what a renderer needs.
        s.camera();
        s.light();
        FAIL() << "no error for " << c.file;
    } catch (const SceneError& e) {
        std::string what = e.what();
        EXPECT_EQ(e.file(), path);
        EXPECT_EQ(what.rfind(path, 0), 0u) << what;
        EXPECT_NE(what.find(c.element), std::string::npos) << what;
        EXPECT_EQ(what.find('\n'), std::string::npos) << "one line: " << what;
    }
}

INSTANTIATE_TEST_SUITE_P(
    Files, BadScene,
    ::testing::Values(BadCase{"malformed-json.gltf", "JSON"},
                      BadCase{"accessor-out-of-range.gltf",
                              "accessor 0 (POSITION of mesh 0 'Triangle' primitive 0)"},
                      BadCase{"bufferview-out-of-range.gltf", "bufferView 0"},
                      BadCase{"index-out-of-range.gltf", "accessor 1 (indices"},
                      BadCase{"unsupported-required-extension.gltf", "KHR_draco_mesh_compression"},
                      BadCase{"no-triangles.gltf", "no triangles"},
                      BadCase{"nan-position.gltf", "not finite (nan)"},
                      BadCase{"infinite-position.gltf", "not finite (inf)"},
                      BadCase{"lines-mode.gltf", "mode LINES"}, BadCase{"node-cycle.gltf", "cycle"},
                      BadCase{"no-light.gltf", "KHR_lights_punctual"},
                      BadCase{"no-camera.gltf", "cameras"},
                      // Hostile sizes: 2^64 - 8 would wrap a naive end-offset sum to 28.
                      BadCase{"accessor-offset-wraps.gltf",
                              "accessor 0 (POSITION of mesh 0 'Triangle' primitive 0): byteOffset "
                              "18446744073709551608 is beyond the end of bufferView 0"},
                      BadCase{"accessor-count-2p32.gltf",
                              "accessor 0 (POSITION of mesh 0 'Triangle' primitive 0): byteOffset "
                              "0 + (count 4294967297 - 1) × stride 12 + element size 12 exceeds"},
                      BadCase{"accessor-count-negative.gltf",
                              "accessor 0: count must be a non-negative integer, but is -3"},
                      BadCase{"accessors-not-array.gltf",
                              "accessors: must be an array, but is a string (x)"},
                      BadCase{"buffer-bytelength-mismatch.gltf",
                              "buffer 0: byteLength is 99999999999, but its data: URI holds 36 "
                              "bytes"},
                      BadCase{"position-unsigned-byte.gltf",
                              "accessor 0 (POSITION of mesh 0 'Triangle' primitive 0): must be "
                              "FLOAT VEC3, but is UNSIGNED_BYTE VEC3"},
                      BadCase{"position-vec2.gltf", "must be FLOAT VEC3, but is FLOAT VEC2"},
                      BadCase{"spot-zero-scale.gltf",
                              "node 2 'Lamp' (KHR_lights_punctual light 0 'Lamp'): its world "
                              "transform at time 0 has zero scale"},
                      BadCase{"light-zero-matrix.gltf",
                              "node 2 'Lamp': matrix's last row is 0 0 0 0, but must be 0 0 0 1"},
                      BadCase{"node-float-overflow.gltf",
                              "node 2 'Lamp': translation element 0 (1e+300) is beyond the range "
                              "of float"},
                      BadCase{"camera-animation-output-count.gltf",
                              "accessor 2 (output of animation 0 'Fly' channel 0): has 1 values, "
                              "expected 2 for 2 keys"}),
    [](const ::testing::TestParamInfo<BadCase>& p) {
        std::string n = p.param.file;
        n = n.substr(0, n.find('.'));
        for (auto& ch : n)
            if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
        return n;
    });

TEST(BadSceneFile, MissingFileIsNamed) {
    try {
        loadGltf("/nonexistent/dir/scene.gltf");
        FAIL();
    } catch (const SceneError& e) {
        EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/scene.gltf"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos);
    }
}

TEST(BadSceneFile, TruncatedGlbIsAnError) {
    TempDir dir;
    std::ofstream(dir.file("t.glb"), std::ios::binary)
        << std::string("glTF\x02\0\0\0\xff\xff\0\0", 12);
    EXPECT_THROW(loadGltf(dir.file("t.glb")), SceneError);
}

TEST(BadSceneFile, ValidFixtureLoads) {
    Scene s = loadGltf(test::sourceDir() + "/tests/data/valid-triangle.gltf");
    EXPECT_EQ(s.triangleCount(), 1u);
    EXPECT_NO_THROW(s.camera());
    EXPECT_NO_THROW(s.light());
}

// --- hostile sizes and formats ---------------------------------------------------------

namespace {

constexpr uint64_t k2p32 = uint64_t{1} << 32;
constexpr uint64_t k2p64m1 = ~uint64_t{0};

// triangleScene(): accessor 0 (POSITION, 3 × VEC3 float) in bufferView 0 (bytes
// 0..36) of buffer 0 (72 bytes, with the NORMALs of accessor 1 after it).
struct HostileSize {
    const char* name;
    const char* array;  // "accessors", "bufferViews", "buffers"
    const char* key;
    uint64_t value;
    const char* element;  // expected in what()
};

void PrintTo(const HostileSize& c, std::ostream* os) {
    *os << c.key << " = " << c.value;
}

class HostileSizes : public ::testing::TestWithParam<HostileSize> {};

// Under ASan (build-asan) these are the out-of-bounds reads of the old checks.
TEST_P(HostileSizes, AreRefusedNamingTheElementWithoutWrappedNumbers) {
    const HostileSize& c = GetParam();
    GltfBuilder b = triangleScene();
    b.json()[c.array][0][c.key] = c.value;
    TempDir dir;
    try {
        loadBuilt(b, dir);
        FAIL() << "no error for " << c.key << " = " << c.value;
    } catch (const SceneError& e) {
        std::string what = e.what();
        EXPECT_NE(what.find(c.element), std::string::npos) << what;
        EXPECT_EQ(what.find('\n'), std::string::npos) << what;
        EXPECT_NE(what.find(std::to_string(c.value)), std::string::npos)
            << "the message prints the operand: " << what;
    }
}

INSTANTIATE_TEST_SUITE_P(
    NearTwoTo32And64, HostileSizes,
    ::testing::Values(
        HostileSize{"accOffset2p32m4", "accessors", "byteOffset", k2p32 - 4,
                    "accessor 0 (POSITION"},
        HostileSize{"accOffset2p32", "accessors", "byteOffset", k2p32, "accessor 0 (POSITION"},
        HostileSize{"accOffset2p64m1", "accessors", "byteOffset", k2p64m1, "accessor 0 (POSITION"},
        HostileSize{"accOffset2p64m36", "accessors", "byteOffset", k2p64m1 - 35,
                    "accessor 0 (POSITION"},
        // The old check let byteOffsets in [2^64 - 12, 2^64) through: the sum wrapped.
        HostileSize{"accOffset2p64m12", "accessors", "byteOffset", k2p64m1 - 11,
                    "accessor 0 (POSITION"},
        HostileSize{"accOffset2p64m8", "accessors", "byteOffset", k2p64m1 - 7,
                    "accessor 0 (POSITION"},
        HostileSize{"accOffset2p63", "accessors", "byteOffset", uint64_t{1} << 63,
                    "accessor 0 (POSITION"},
        HostileSize{"count2p32m1", "accessors", "count", k2p32 - 1, "accessor 0 (POSITION"},
        HostileSize{"count2p32", "accessors", "count", k2p32, "accessor 0 (POSITION"},
        HostileSize{"count2p32p1", "accessors", "count", k2p32 + 1, "accessor 0 (POSITION"},
        // (count - 1) × 12 = 2^64 + 8: wraps to 8.
        HostileSize{"countTimesStrideWraps", "accessors", "count", 1537228672809129303u,
                    "accessor 0 (POSITION"},
        HostileSize{"count2p63", "accessors", "count", uint64_t{1} << 63, "accessor 0 (POSITION"},
        HostileSize{"count2p64m1", "accessors", "count", k2p64m1, "accessor 0 (POSITION"},
        HostileSize{"viewOffset2p32", "bufferViews", "byteOffset", k2p32, "bufferView 0"},
        HostileSize{"viewOffset2p64m1", "bufferViews", "byteOffset", k2p64m1, "bufferView 0"},
        HostileSize{"viewOffset2p64m36", "bufferViews", "byteOffset", k2p64m1 - 35, "bufferView 0"},
        HostileSize{"viewLength2p32", "bufferViews", "byteLength", k2p32, "bufferView 0"},
        HostileSize{"viewLength2p64m1", "bufferViews", "byteLength", k2p64m1, "bufferView 0"},
        HostileSize{"viewStride2p32", "bufferViews", "byteStride", k2p32, "bufferView 0"},
        HostileSize{"viewStride2p64m4", "bufferViews", "byteStride", k2p64m1 - 3, "bufferView 0"},
        HostileSize{"viewStride256", "bufferViews", "byteStride", 256, "bufferView 0"},
        HostileSize{"bufferLength2p64m1", "buffers", "byteLength", k2p64m1, "buffer 0"}),
    [](const ::testing::TestParamInfo<HostileSize>& p) { return std::string(p.param.name); });

}  // namespace

TEST(HostileInput, StrideSmallerThanTheElementOrCountWithoutABufferView) {
    GltfBuilder b = triangleScene();
    b.json()["bufferViews"][0]["byteStride"] = 8;
    EXPECT_NE(loadError(b).find("byteStride 8 is smaller than the element size 12"),
              std::string::npos);
    GltfBuilder z = triangleScene();
    z.json()["accessors"][0].erase("bufferView");
    z.json()["accessors"][0]["count"] = k2p64m1;
    EXPECT_NE(loadError(z).find("count 18446744073709551615 without a bufferView"),
              std::string::npos)
        << loadError(z);
}

TEST(HostileInput, SizesThatAreNotNonNegativeIntegersAreNamed) {
    // 2^64 and 1.5 are floats to the JSON parser; tinygltf would read them as 0.
    for (const char* literal : {"18446744073709551616", "1.5", "-4", "\"12\""}) {
        GltfBuilder b = triangleScene();
        b.json()["accessors"][0]["byteOffset"] = nlohmann::json::parse(literal);
        std::string what = loadError(b);
        EXPECT_NE(what.find("accessor 0: byteOffset must be a non-negative integer, but is"),
                  std::string::npos)
            << literal << ": " << what;
    }
}

TEST(HostileInput, IndexValuesNearTwoTo32AreRefused) {
    for (uint32_t bad : {0xFFFFFFFFu, 0x80000000u, 3u}) {
        GltfBuilder b = triangleScene();
        const uint32_t idx[3] = {0, 1, bad};
        int acc = b.addAccessor(idx, sizeof(idx), 3, 5125, "SCALAR");
        b.json()["meshes"][0]["primitives"][0]["indices"] = acc;
        std::string what = loadError(b);
        EXPECT_NE(what.find("index 2 is " + std::to_string(bad) + ", but there are only 3"),
                  std::string::npos)
            << what;
    }
}

TEST(HostileInput, AttributeFormatsAreChecked) {
    struct Case {
        const char* key;
        nlohmann::json value;
        const char* expect;
    };
    for (const Case& c :
         {Case{"componentType", 5121, "must be FLOAT VEC3, but is UNSIGNED_BYTE VEC3"},
          Case{"componentType", 5125, "must be FLOAT VEC3, but is UNSIGNED_INT VEC3"},
          Case{"componentType", 5130, "must be FLOAT VEC3, but is DOUBLE VEC3"},
          Case{"type", "VEC4", "must be FLOAT VEC3, but is FLOAT VEC4"},
          Case{"type", "SCALAR", "must be FLOAT VEC3, but is FLOAT SCALAR"}}) {
        GltfBuilder b = triangleScene();
        b.json()["accessors"][0][c.key] = c.value;
        std::string what = loadError(b);
        EXPECT_NE(what.find("accessor 0 (POSITION of mesh 0 'Tri' primitive 0): "),
                  std::string::npos)
            << what;
        EXPECT_NE(what.find(c.expect), std::string::npos) << what;
    }
    // Indices: a float index accessor is refused with the existing wording.
    GltfBuilder b = triangleScene();
    const float idx[3] = {0, 1, 2};
    int acc = b.addAccessor(idx, sizeof(idx), 3, 5126, "SCALAR");
    b.json()["meshes"][0]["primitives"][0]["indices"] = acc;
    EXPECT_NE(loadError(b).find("indices must be unsigned byte, short or int, but are FLOAT"),
              std::string::npos)
        << loadError(b);
}

namespace {

// A triangle with a baseColor texture (a 1×1 PNG) and TEXCOORD_0 given as
// `componentType` (normalized or not); u = 1/2 and v = 1/4 of the range.
GltfBuilder texturedTriangle(const TempDir& dir, int componentType, bool normalized) {
    const unsigned char white[3] = {255, 255, 255};
    test::writePngRgb8(dir.file("t.png"), 1, 1, white);
    GltfBuilder b;
    int mat = b.addMaterial("Tex", glm::vec3(0.5f));
    int mesh = b.addMesh("Tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, mat);
    b.addRootNode(b.addNode("Tri", mesh));
    int acc;
    if (componentType == 5121) {
        const uint8_t uv[8] = {128, 64, 128, 64, 128, 64, 0, 0};
        acc = b.addAccessor(uv, sizeof(uv), 3, componentType, "VEC2");
    } else {
        const uint16_t uv[6] = {32768, 16384, 32768, 16384, 32768, 16384};
        acc = b.addAccessor(uv, sizeof(uv), 3, componentType, "VEC2");
    }
    auto& j = b.json();
    j["accessors"][static_cast<size_t>(acc)]["normalized"] = normalized;
    j["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = acc;
    j["images"] = {{{"uri", "t.png"}}};
    j["textures"] = {{{"source", 0}}};
    j["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", 0}};
    return b;
}

}  // namespace

TEST(HostileInput, TexcoordMayBeNormalizedUnsignedButNotPlainIntegers) {
    for (int ct : {5121, 5123}) {
        TempDir dir;
        Scene s = loadBuilt(texturedTriangle(dir, ct, true), dir);
        const float scale = ct == 5121 ? 255.0f : 65535.0f;
        const float u = (ct == 5121 ? 128.0f : 32768.0f) / scale;
        EXPECT_FLOAT_EQ(s.texcoords[0].x, u);
        try {
            loadBuilt(texturedTriangle(dir, ct, false), dir);
            FAIL() << "non-normalized componentType " << ct;
        } catch (const SceneError& e) {
            EXPECT_NE(std::string(e.what()).find(
                          "accessor 2 (TEXCOORD_0 of mesh 0 'Tri' primitive 0): must be FLOAT or "
                          "normalized UNSIGNED_BYTE/UNSIGNED_SHORT VEC2, but is UNSIGNED_"),
                      std::string::npos)
                << e.what();
        }
    }
}

// TEXCOORD_1, the lightmap UVs a surface bake may take: per vertex when
// every primitive has them (float or normalized unsigned), none otherwise;
// a non-finite value or a count off POSITION's is an error naming the accessor.
TEST(LightmapUvs, TakenWhenEveryPrimitiveHasThem) {
    const float uv1[6] = {0.125f, 0.25f, 0.5f, 0.25f, 0.125f, 0.75f};
    {
        TempDir dir;
        GltfBuilder b = triangleScene();
        const int acc = b.addAccessor(uv1, sizeof(uv1), 3, 5126, "VEC2");
        b.json()["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = acc;
        const Scene s = loadBuilt(b, dir);
        ASSERT_EQ(s.lightmapTexcoords.size(), 3u);
        EXPECT_EQ(s.lightmapTexcoords[1], glm::vec2(0.5f, 0.25f));
        EXPECT_EQ(s.lightmapTexcoords[2], glm::vec2(0.125f, 0.75f));
        EXPECT_EQ(s.texcoords[1], glm::vec2(0.0f));  // TEXCOORD_0 is another set
    }
    {
        TempDir dir;
        EXPECT_TRUE(loadBuilt(triangleScene(), dir).lightmapTexcoords.empty());
    }
    {
        // A second mesh without them: none kept.
        TempDir dir;
        GltfBuilder b = triangleScene();
        const int other = b.addMesh("Other", {{0, 0, 1}, {1, 0, 1}, {0, 1, 1}}, -1);
        b.addRootNode(b.addNode("Other", other));
        const int acc = b.addAccessor(uv1, sizeof(uv1), 3, 5126, "VEC2");
        b.json()["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = acc;
        const Scene s = loadBuilt(b, dir);
        EXPECT_EQ(s.triangleCount(), 2u);
        EXPECT_TRUE(s.lightmapTexcoords.empty());
    }
    {
        GltfBuilder b = triangleScene();
        const float bad[6] = {0.0f, 0.0f, std::nanf(""), 0.0f, 1.0f, 1.0f};
        const int acc = b.addAccessor(bad, sizeof(bad), 3, 5126, "VEC2");
        b.json()["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = acc;
        const std::string what = loadError(b);
        EXPECT_NE(what.find("accessor " + std::to_string(acc) +
                            " (TEXCOORD_1 of mesh 0 'Tri' primitive 0): element 1 component 0 "
                            "is not finite (nan)"),
                  std::string::npos)
            << what;
    }
    {
        GltfBuilder b = triangleScene();
        const int acc = b.addAccessor(uv1, sizeof(float) * 4, 2, 5126, "VEC2");
        b.json()["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_1"] = acc;
        const std::string what = loadError(b);
        EXPECT_NE(what.find("TEXCOORD_1 count 2 differs from POSITION count 3"), std::string::npos)
            << what;
    }
}

TEST(HostileInput, KeyTimesBeyondTenThousandSecondsAreRefused) {
    GltfBuilder b = triangleScene();
    int node = b.addNode("Lamp", -1, {0, 2, 0});
    b.addPointLight(node, "Lamp", glm::vec3(1.0f), 683.0f);
    b.addRootNode(node);
    b.addAnimation("Long", node, "translation", {0.0f, 3e38f}, {{0, 2, 0, 0}, {0, 3, 0, 0}});
    EXPECT_NE(loadError(b).find("key 1 is at 3.00000001e+38 s; relume accepts key times within"),
              std::string::npos)
        << loadError(b);
}

TEST(HostileInput, SpotLightScaledToZeroByItsAnimationIsRefused) {
    GltfBuilder b = triangleScene();
    int node = b.addNode("Spot", -1, {0, 2, 0});
    b.addSpotLight(node, "Spot", glm::vec3(1.0f), 683.0f, 0.2f, 0.4f);
    b.addRootNode(node);
    b.addAnimation("Squash", node, "scale", {0.0f, 1.0f}, {{1, 1, 1, 0}, {1, 1, 0, 0}});
    std::string what = loadError(b);
    EXPECT_NE(what.find("node 1 'Spot' (KHR_lights_punctual light 0 'Spot'): its world transform "
                        "at animation key time 1 s has zero scale"),
              std::string::npos)
        << what;
}

TEST(HostileInput, ZeroScaleOfAParentIsRefusedForASpotButAPointLightKeepsItsPosition) {
    for (bool spot : {true, false}) {
        GltfBuilder b = triangleScene();
        int parent = b.addNode("Flat", -1, {0, 0, 0}, glm::quat(1, 0, 0, 0), {1, 1, 0});
        int lamp = b.addNode("Lamp", -1, {0, 2, 0});
        if (spot)
            b.addSpotLight(lamp, "Lamp", glm::vec3(1.0f), 683.0f, 0.2f, 0.4f);
        else
            b.addPointLight(lamp, "Lamp", glm::vec3(1.0f), 683.0f);
        b.addChild(parent, lamp);
        b.addRootNode(parent);
        if (spot) {
            EXPECT_NE(loadError(b).find("node 2 'Lamp' (KHR_lights_punctual light 0 'Lamp'): its "
                                        "world transform at time 0 has zero scale"),
                      std::string::npos)
                << loadError(b);
        } else {
            TempDir dir;
            expectNear(loadBuilt(b, dir).light().atRest.positionWorld, {0, 2, 0}, 0.0f);
        }
    }
}

TEST(HostileInput, NonFiniteAndOutOfFloatRangeNodeValuesNameTheNode) {
    struct Case {
        const char* key;
        const char* json;
        const char* expect;
    };
    for (const Case& c :
         {Case{"scale", "[1, 1e39, 1]", "node 0 'Tri': scale element 1 (1e+39)"},
          Case{"rotation", "[0, 0, 0, 0]", "node 0 'Tri': rotation quaternion is zero"},
          Case{"matrix", "[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,2]",
               "node 0 'Tri': matrix's last row is 0 0 0 2"},
          Case{"matrix", "[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,-3.5e38,1]",
               "node 0 'Tri': matrix element 14 (-3.5e+38) is beyond"}}) {
        GltfBuilder b = triangleScene();
        b.json()["nodes"][0][c.key] = nlohmann::json::parse(c.json);
        std::string what = loadError(b);
        EXPECT_NE(what.find(c.expect), std::string::npos) << what;
    }
    // Finite nodes whose product overflows: the camera and the light are refused.
    GltfBuilder b = triangleScene();
    int big = b.addNode("Big", -1, {0, 0, 0}, glm::quat(1, 0, 0, 0), glm::vec3(3e38f));
    int cam = b.addNode("Cam", -1, {0, 0, 3e38f});
    b.addCamera(cam, "Cam", 0.8f, 1.0f);
    b.addChild(big, cam);
    b.addRootNode(big);
    EXPECT_NE(loadError(b).find("camera 0 'Cam': its node's world transform is not finite"),
              std::string::npos)
        << loadError(b);
}

TEST(HostileInput, UserTextInMessagesIsClippedToOneShortLine) {
    // tinygltf's own message quotes the whole URI (an unknown MIME type here).
    GltfBuilder b = triangleScene();
    b.json()["buffers"][0]["uri"] = "data:application/x-relume;base64," + std::string(40000, 'A');
    b.json()["buffers"][0]["byteLength"] = 30000;
    std::string what = loadError(b);
    EXPECT_NE(what.find("JSON: "), std::string::npos) << what.substr(0, 300);
    EXPECT_NE(what.find("…"), std::string::npos) << what.substr(0, 300);
    EXPECT_LT(what.size(), 400u) << what.substr(0, 300);
    // A byteLength that does not match the data: URI is relume's own message.
    b.json()["buffers"][0]["byteLength"] = 99999;
    EXPECT_NE(
        loadError(b).find("buffer 0: byteLength is 99999, but its data: URI holds 30000 bytes"),
        std::string::npos);
    // Names: clipped, and a newline in one cannot break the line.
    GltfBuilder n = triangleScene();
    n.json()["meshes"][0]["name"] = "two\nlines" + std::string(500, 'x');
    n.json()["accessors"][0]["componentType"] = 5121;
    what = loadError(n);
    EXPECT_NE(what.find("mesh 0 'two?lines" + std::string(71, 'x') + "…'"), std::string::npos)
        << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
}

TEST(HostileInput, WrongTypedTopLevelPropertiesAreNamed) {
    for (const char* key : {"accessors", "nodes", "meshes", "bufferViews", "buffers"}) {
        GltfBuilder b = triangleScene();
        b.json()[key] = "x";
        EXPECT_NE(loadError(b).find(std::string(key) + ": must be an array, but is a string (x)"),
                  std::string::npos)
            << loadError(b);
    }
    GltfBuilder b = triangleScene();
    b.json()["accessors"][0] = 7;
    EXPECT_NE(loadError(b).find("accessor 0: must be an object, but is 7"), std::string::npos);
    GltfBuilder l = triangleScene();
    l.json()["extensions"]["KHR_lights_punctual"]["lights"] = "x";
    EXPECT_NE(loadError(l).find("KHR_lights_punctual lights: must be an array, but is a string"),
              std::string::npos)
        << loadError(l);
    GltfBuilder d = triangleScene();
    d.json()["scene"] = -1;
    EXPECT_NE(loadError(d).find("scene: must be a non-negative integer, but is -1"),
              std::string::npos);
    GltfBuilder m = triangleScene();
    m.json()["bufferViews"][0].erase("byteLength");
    EXPECT_NE(loadError(m).find("bufferView 0: byteLength is missing"), std::string::npos);
}

TEST(LoadFromMemory, LoadsGltfAndGlbBytesAndNamesTheGivenFile) {
    TempDir dir;
    ASSERT_NO_FATAL_FAILURE(writeCornellGltfAndGlb(dir));
    for (const char* name : {"a.gltf", "a.glb"}) {
        std::ifstream in(dir.file(name), std::ios::binary);
        std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        Scene s = loadGltfFromMemory(bytes.data(), bytes.size(), "memory/" + std::string(name));
        EXPECT_EQ(s.triangleCount(), 30u) << name;
        EXPECT_EQ(s.light().frameTimes().size(), 4u) << name;
    }
    try {
        loadGltfFromMemory("{", 1, "bytes.gltf");
        FAIL();
    } catch (const SceneError& e) {
        EXPECT_EQ(std::string(e.what()).rfind("bytes.gltf: JSON: ", 0), 0u) << e.what();
    }
    EXPECT_THROW(loadGltfFromMemory(nullptr, 0, "empty.gltf"), SceneError);
}

// A scene camera whose eye lies far outside the scene is refused in one
// line that names it clipped (80 characters, no control character), however
// long and odd the file's name for it.
TEST(SceneOptions, ACameraOutsideTheSceneIsNamedClippedInOneLine) {
    GltfBuilder b = defaultCornellScene(4);
    const std::string name = std::string(300, 'c') + "\nsecond line";
    const int node = b.addNode(name, -1, glm::vec3(1e4f, 1.0f, 1.0f));
    b.addCamera(node, name, 0.8f, 1.0f);
    b.addRootNode(node);
    test::TempDir dir;
    const Scene scene = test::loadBuilt(b, dir);
    cli::Args args("relume-test", "");
    declareSceneOptions(args);
    std::vector<const char*> argv = {"relume-test", "--camera", name.c_str()};
    ASSERT_TRUE(args.parse(static_cast<int>(argv.size()), argv.data()));
    try {
        cameraFromArgs(scene, args);
        FAIL() << "a camera 1e4 m out was accepted";
    } catch (const SceneError& e) {
        const std::string what = e.what();
        EXPECT_EQ(what.find('\n'), std::string::npos) << what;
        EXPECT_NE(what.find("lies outside the scene's region"), std::string::npos) << what;
        EXPECT_LT(what.size(), 400u) << what;
    }
}
