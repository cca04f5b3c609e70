// glTF loading: facts of real scenes, node transforms, materials, lights,
// units, and every kind of bad input.
#include <cmath>
#include <fstream>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include "relume/core/error.h"
#include "relume/scene/error.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/light.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;
using relume::test::CapturedLog;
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

Scene loadBuilt(const GltfBuilder& b, const TempDir& dir, const std::string& name = "scene.gltf") {
    b.write(dir.file(name));
    return loadGltf(dir.file(name));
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
    defaultCornellScene(4).write(dir.file("a.gltf"));
    tinygltf::TinyGLTF gltf;
    tinygltf::Model model;
    std::string err, warn;
    ASSERT_TRUE(gltf.LoadASCIIFromFile(&model, &err, &warn, dir.file("a.gltf"))) << err;
    ASSERT_TRUE(gltf.WriteGltfSceneToFile(&model, dir.file("a.glb"), true, true, false, true));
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
    {
        auto out = OIIO::ImageOutput::create(dir.file("tex.png"));
        ASSERT_TRUE(out);
        OIIO::ImageSpec spec(2, 1, 3, OIIO::TypeDesc::UINT8);
        ASSERT_TRUE(out->open(dir.file("tex.png"), spec));
        ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, pixels));
        out->close();
    }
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
                      BadCase{"no-camera.gltf", "cameras"}),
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
