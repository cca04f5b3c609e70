// relume-view over a surface cache (relume-precompute --surface): its frames
// come from the camera each request carries (SurfaceFrames' frames, tone-
// mapped, byte for byte), a pick traces that camera's ray, export writes the
// lit atlas as a lightmap EXR and the lit scene as .glb, and a screen cache
// refuses all of these with one line.
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "relume/core/error.h"
#include "relume/core/image.h"
#include "relume/player/playback.h"
#include "relume/player/player.h"
#include "relume/player/surface_frames.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/camera.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/scene.h"
#include "relume/transport/keys.h"
#include "relume/transport/surface.h"
#include "relume/view/view.h"
#include "test_support.h"
#include "view_fixture.h"

using namespace relume;
using nlohmann::json;

namespace {

// Inside the box, away from the bake's camera (which stands at z = −2.85
// looking along +z): looking at the red wall (x = 2), and from above the
// short block back towards the open front.
const char* const kRedWallCamera = "eye=1.6,1,1 target=2.6,1,1 fov=50";
const char* const kFrontCamera = "eye=1.2,1.7,1.8 target=0.7,0.4,0.3 fov=65";

class SurfaceViewTest : public ::testing::Test {
  protected:
    static constexpr int kWidth = 48, kHeight = 32, kSpp = 2;

    // The bundled box with 2 keys × 6 trees on an atlas of 8 cm texels.
    static void SetUpTestSuite() {
        dir_ = new test::TempDir();
        const std::string scenePath = dir_->file("box.gltf");
        defaultCornellScene(2).write(scenePath);
        const Scene scene = loadGltf(scenePath);
        const std::vector<Key> keys =
            keysFromAnimation(scene.light(), scene.light().frameTimes(), 6);
        PrecomputeSettings s;
        s.seed = 5;
        s.quiet = true;
        s.syncToDisk = false;
        s.clampDistance = defaultClampDistance(scene);
        s.surface = true;
        s.texelSize = 0.08;
        const SurfaceTexels atlas = makeSurfaceTexels(scene, s.texelSize, 0);
        s.width = static_cast<int>(atlas.atlas.width);
        s.height = static_cast<int>(atlas.atlas.height);
        s.samplesPerPixel = 1;
        cacheDir_ = dir_->file("surface");
        runPrecompute(scene, scene.camera(), keys, s, cacheDir_,
                      recordedSettings(s, keys, scenePath), false);
        std::filesystem::create_directories(dir_->file("exports"));
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }
    void SetUp() override {
        ViewOptions options;
        options.port = 0;
        options.player.threads = 2;
        options.exportDir = dir_->file("exports");
        options.surfaceWidth = kWidth;
        options.surfaceHeight = kHeight;
        options.surfaceSpp = kSpp;
        server_ = std::make_unique<ViewServer>(cacheDir_, options);
        port_ = server_->bind();
        thread_ = std::thread([this] { server_->serve(); });
        client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
        client_->set_read_timeout(60, 0);
    }
    void TearDown() override {
        if (server_) server_->stop();
        if (thread_.joinable()) thread_.join();
    }
    httplib::Result post(const std::string& path, const json& body) {
        return client_->Post(path.c_str(), body.dump(), "application/json");
    }
    static json lights() {
        return json::array(
            {json{{"pos", {0.8, 1.6, 0.9}}, {"color", {1, 0.7, 0.4}}, {"intensity", 2}}});
    }
    // The frame SurfaceFrames makes of these lights from `camera`, as the
    // page shows it (tone-mapped at exposure 0).
    std::vector<unsigned char> expectedPixels(const std::string& camera, int spp) const {
        CachePlayer player(cacheDir_, {});
        SurfaceFrames frames(player);
        SurfaceView view;
        view.camera = camera.empty() ? player.camera() : parseCameraSpec(camera);
        view.width = kWidth;
        view.height = kHeight;
        view.samplesPerPixel = spp;
        const Frame f = frames.render(
            server_->parseFrameRequest(json{{"lights", lights()}}.dump()).lights, view);
        return tonemapSrgb8(combinedImage(f), 0.0f);
    }
    static std::vector<unsigned char> decoded(const std::string& png) {
        int w = 0, h = 0;
        std::vector<unsigned char> rgb = test::decodePngRgb8(png, &w, &h);
        EXPECT_EQ(w, kWidth);
        EXPECT_EQ(h, kHeight);
        return rgb;
    }

    static inline test::TempDir* dir_ = nullptr;
    static inline std::string cacheDir_;
    std::unique_ptr<ViewServer> server_;
    std::thread thread_;
    int port_ = 0;
    std::unique_ptr<httplib::Client> client_;
};

}  // namespace

TEST_F(SurfaceViewTest, InfoSaysAnyCameraAndTheFramesSize) {
    auto res = client_->Get("/api/info");
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200);
    const json info = json::parse(res->body);
    EXPECT_EQ(info["width"], kWidth);
    EXPECT_EQ(info["height"], kHeight);
    ASSERT_TRUE(info["surface"].is_object());
    EXPECT_GT(info["surface"]["atlasWidth"].get<int>(), 0);
    EXPECT_EQ(info["surface"]["spp"], kSpp);
    EXPECT_TRUE(server_->surface());
}

// Each request's frame is SurfaceFrames' frame from the camera it carries:
// the PNG's bytes are the tone-mapped combined layer, two cameras give two
// different images, and no camera means the cache's own.
TEST_F(SurfaceViewTest, FramesComeFromTheRequestsCamera) {
    for (const std::string& camera :
         {std::string(kRedWallCamera), std::string(kFrontCamera), std::string()}) {
        json body{{"lights", lights()}};
        if (!camera.empty()) body["camera"] = camera;
        auto res = post("/api/frame", body);
        ASSERT_TRUE(res);
        ASSERT_EQ(res->status, 200) << res->body;
        EXPECT_EQ(res->get_header_value("X-Relume-Final"), "1");
        EXPECT_EQ(decoded(res->body), expectedPixels(camera, kSpp)) << camera;
    }
    auto a = post("/api/frame", json{{"lights", lights()}, {"camera", kRedWallCamera}});
    auto b = post("/api/frame", json{{"lights", lights()}, {"camera", kFrontCamera}});
    ASSERT_TRUE(a && b);
    EXPECT_NE(decoded(a->body), decoded(b->body));
    // "spp" asks for other camera samples per pixel.
    auto one = post("/api/frame", json{{"lights", lights()}, {"camera", kFrontCamera}, {"spp", 1}});
    ASSERT_TRUE(one);
    ASSERT_EQ(one->status, 200) << one->body;
    EXPECT_EQ(decoded(one->body), expectedPixels(kFrontCamera, 1));
}

// The pick traces the request camera's ray: the red wall's point straight
// ahead, its normal facing the camera.
TEST_F(SurfaceViewTest, PickTracesTheRequestsCamera) {
    auto res = post("/api/pick",
                    json{{"x", 0.5 * kWidth}, {"y", 0.5 * kHeight}, {"camera", kRedWallCamera}});
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200) << res->body;
    const json hit = json::parse(res->body);
    ASSERT_TRUE(hit["hit"].get<bool>());
    EXPECT_NEAR(hit["pos"][0].get<double>(), 2.0, 1e-3);
    EXPECT_NEAR(hit["pos"][1].get<double>(), 1.0, 0.05);
    EXPECT_NEAR(hit["pos"][2].get<double>(), 1.0, 0.05);
    EXPECT_NEAR(hit["normal"][0].get<double>(), -1.0, 1e-4);
    EXPECT_NEAR(hit["distance"].get<double>(), 0.4, 1e-3);
    // Pixels are the view's: beyond its width is refused.
    auto out = post("/api/pick", json{{"x", kWidth + 1}, {"y", 1}, {"camera", kRedWallCamera}});
    ASSERT_TRUE(out);
    EXPECT_EQ(out->status, 400);
}

// Export: the lit atlas as the player's --lightmaps EXR (its three layers,
// the sum the other two), and the lit scene as a binary glTF.
TEST_F(SurfaceViewTest, ExportWritesTheLightmapsAndTheLitScene) {
    auto res = post("/api/export",
                    json{{"lights", lights()}, {"what", "lightmaps"}, {"name", "lit_atlas"}});
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200) << res->body;
    EXPECT_EQ(json::parse(res->body)["file"], "lit_atlas.exr");
    std::map<std::string, std::string> attributes;
    const auto layers = readExr(dir_->file("exports/lit_atlas.exr"), &attributes);
    ASSERT_EQ(layers.count(""), 1u);
    ASSERT_EQ(layers.count("direct"), 1u);
    ASSERT_EQ(layers.count("indirect"), 1u);
    CachePlayer player(cacheDir_, {});
    SurfaceFrames frames(player);
    EXPECT_EQ(layers.at("").width, frames.atlasWidth());
    EXPECT_EQ(layers.at("").height, frames.atlasHeight());
    const SurfaceFrames::LitAtlas atlas =
        frames.litAtlas(server_->parseFrameRequest(json{{"lights", lights()}}.dump()).lights);
    double lit = 0;
    for (size_t i = 0; i < atlas.sum.pixels.size(); ++i) {
        EXPECT_EQ(layers.at("direct").pixels[i], atlas.direct.pixels[i]) << i;
        EXPECT_EQ(layers.at("indirect").pixels[i], atlas.indirect.pixels[i]) << i;
        EXPECT_EQ(layers.at("").pixels[i], atlas.sum.pixels[i]) << i;
        lit += double{atlas.indirect.pixels[i].x};
    }
    EXPECT_GT(lit, 0.0);
    EXPECT_NE(attributes["relume:quantity"].find("irradiance"), std::string::npos);

    auto glb = post("/api/export", json{{"lights", lights()}, {"what", "glb"}});
    ASSERT_TRUE(glb);
    ASSERT_EQ(glb->status, 200) << glb->body;
    const std::string file = json::parse(glb->body)["file"];
    EXPECT_EQ(file.rfind("view_lit_", 0), 0u) << file;
    std::ifstream in(dir_->file("exports/" + file), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 20u);
    EXPECT_EQ(bytes.substr(0, 4), "glTF");
    EXPECT_NE(bytes.find("TEXCOORD_1"), std::string::npos);
}

TEST_F(SurfaceViewTest, BadCamerasAndSamplesAre400) {
    const std::pair<json, const char*> cases[] = {
        {json{{"lights", lights()}, {"camera", 5}}, "camera: expected a camera spec string"},
        {json{{"lights", lights()}, {"camera", "eye=0,0,0"}}, "camera: "},
        {json{{"lights", lights()}, {"camera", "eye=1,1,1 target=1,1,1 fov=40"}}, "camera: "},
        {json{{"lights", lights()}, {"camera", "eye=1e12,0,0 target=0,0,0 fov=40"}},
         "camera eye: coordinates must be within"},
        {json{{"lights", lights()}, {"spp", 0}}, "spp: 0 is outside [1, 64]"},
        {json{{"lights", lights()}, {"spp", 1.5}}, "spp: expected an integer"},
        {json{{"lights", lights()}, {"what", "pdf"}}, "what: "},
    };
    for (const auto& [body, message] : cases) {
        auto res = post("/api/frame", body);
        ASSERT_TRUE(res);
        EXPECT_EQ(res->status, 400) << body.dump();
        EXPECT_NE(res->body.find(message), std::string::npos) << res->body;
    }
    // The server goes on.
    auto res = post("/api/frame", json{{"lights", lights()}});
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200);
}

// A surface cache grows with relume-precompute --append: --grow is refused
// when the server opens it.
TEST_F(SurfaceViewTest, GrowthIsRefusedOnASurfaceCache) {
    ViewOptions options;
    options.grow = true;
    try {
        ViewServer server(cacheDir_, options);
        FAIL() << "a surface cache was opened with --grow";
    } catch (const FileError& e) {
        EXPECT_NE(std::string(e.what()).find("--grow"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("relume-precompute --append"), std::string::npos)
            << e.what();
    }
}

// A screen cache plays the camera it was built for: a camera, samples or a
// lit atlas asked of it are 400 with the reason.
class ScreenViewTest : public test::ViewFixture {};

TEST_F(ScreenViewTest, AScreenCacheRefusesACameraWithOneLine) {
    startServer(ViewOptions{});
    httplib::Client client("127.0.0.1", port_);
    const json light = json::array({json{{"pos", {0.8, 1.6, 0.9}}}});
    const std::pair<json, const char*> cases[] = {
        {json{{"lights", light}, {"camera", kRedWallCamera}}, "camera: " /* cache path */},
        {json{{"lights", light}, {"spp", 2}}, "spp: "},
        {json{{"lights", light}, {"what", "glb"}}, "what: "},
    };
    for (const auto& [body, field] : cases) {
        auto res = client.Post("/api/frame", body.dump(), "application/json");
        ASSERT_TRUE(res);
        EXPECT_EQ(res->status, 400) << body.dump();
        EXPECT_NE(res->body.find(field), std::string::npos) << res->body;
        EXPECT_NE(res->body.find("is a screen cache"), std::string::npos) << res->body;
    }
    auto pick =
        client.Post("/api/pick", json{{"x", 1}, {"y", 1}, {"camera", kRedWallCamera}}.dump(),
                    "application/json");
    ASSERT_TRUE(pick);
    EXPECT_EQ(pick->status, 400);
    EXPECT_NE(pick->body.find("is a screen cache"), std::string::npos) << pick->body;
    EXPECT_FALSE(server_->surface());
}
