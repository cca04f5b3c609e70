// relume-view's server (ViewServer) over loopback: its frames are the
// player's frames (the PNG decodes to the player's tone-mapped image, byte for
// byte), its progressive passes end in the exact frame, export writes the
// player's layers into the export directory only, and every malformed request
// is a 4xx with a JSON error while the server goes on serving.
#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "box_cache.h"
#include "relume/cache_format/reader.h"
#include "relume/core/error.h"
#include "relume/core/image.h"
#include "relume/player/player.h"
#include "relume/scene/light.h"
#include "relume/view/view.h"
#include "test_support.h"
#include "view_fixture.h"

#if defined(__SANITIZE_THREAD__)
#include <tbb/global_control.h>
#endif

using namespace relume;
using nlohmann::json;

#if defined(__SANITIZE_THREAD__)
// Debian's libtbb is not instrumented: ThreadSanitizer cannot see its task
// hand-offs and would report each one as a race. Under TSan every TBB loop of
// this process (the player's pool, Embree's BVH builds) runs on the thread
// that calls it, so every thread TSan watches is the server's own (HTTP
// workers, growth) or the test's clients, and every access between them is
// checked.
static tbb::global_control gTbbOnCallingThread(tbb::global_control::max_allowed_parallelism, 1);
#endif

namespace {

// Decodes a PNG in memory to 8-bit RGB; {} when it is not a PNG.
std::vector<unsigned char> decodePng(const std::string& png, int* width, int* height) {
    try {
        return test::decodePngRgb8(png, width, height);
    } catch (const std::runtime_error&) {
        return {};
    }
}

class ViewTest : public test::ViewFixture {
  protected:
    // Starts a server (export into DIR/exports; "-": no export directory).
    void start(ViewOptions options = {}) {
        options.exportDir = options.exportDir == "-" ? std::string() : exportDir();
        startServer(options);
        client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
        client_->set_read_timeout(60, 0);
    }
    httplib::Result post(const std::string& path, const std::string& body) {
        return client_->Post(path.c_str(), body, "application/json");
    }
    static std::string lightsBody(const std::string& extra = "") {
        return R"({"lights": [{"pos": [0.8, 1.6, 0.9], "color": [1, 0.7, 0.4], "intensity": 2},
                              {"pos": [1.3, 1.5, 1.2], "spot": [0, -1, 0, 25, 60]}])" +
               extra + "}";
    }
    std::vector<PunctualLight> lights() const {
        return server_->parseFrameRequest(lightsBody()).lights;
    }

    std::unique_ptr<httplib::Client> client_;
};

// The records of a /api/passes answer: each pass's JSON; the last PNG into
// *lastPng. A truncated record fails the case.
std::vector<json> passRecords(const std::string& b, std::string* lastPng) {
    auto u32 = [&](size_t at) {
        uint32_t v = 0;
        for (int i = 0; i < 4; ++i)
            v |= static_cast<uint32_t>(static_cast<unsigned char>(b[at + i])) << (8 * i);
        return v;
    };
    std::vector<json> metas;
    size_t at = 0;
    while (at < b.size()) {
        const uint32_t m = at + 4 <= b.size() ? u32(at) : 0;
        const uint32_t p = at + 8 + m <= b.size() ? u32(at + 4 + m) : 0;
        if (at + 8 + m + p > b.size() || m == 0) {
            ADD_FAILURE() << "a truncated record at byte " << at << " of " << b.size();
            break;
        }
        metas.push_back(json::parse(b.substr(at + 4, m)));
        *lastPng = b.substr(at + 8 + m, p);
        at += 8 + m + p;
    }
    return metas;
}

ImageRGB sum(const Frame& f) {
    ImageRGB c(f.direct.width, f.direct.height);
    for (size_t i = 0; i < c.pixels.size(); ++i)
        c.pixels[i] = f.direct.pixels[i] + f.indirect.pixels[i];
    return c;
}

TEST_F(ViewTest, InfoDescribesTheCache) {
    start();
    auto res = client_->Get("/api/info");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200);
    json info = json::parse(res->body);
    EXPECT_EQ(info["width"], 40);
    EXPECT_EQ(info["height"], 36);
    EXPECT_EQ(info["trees"], 144u);
    EXPECT_EQ(info["keys"].size(), 6u);
    EXPECT_EQ(info["layers"], json::array({"combined", "direct", "indirect"}));
    EXPECT_EQ(info["export"], true);
    EXPECT_EQ(info["compact"], "absent");
    EXPECT_EQ(info["camera"]["worldFromCamera"].size(), 9u);
    // The page: served from the library itself.
    auto page = client_->Get("/");
    ASSERT_TRUE(page);
    EXPECT_EQ(page->status, 200);
    EXPECT_NE(page->body.find("relume-view"), std::string::npos);
    auto js = client_->Get("/view.js");
    ASSERT_TRUE(js);
    EXPECT_EQ(js->status, 200);
    EXPECT_NE(js->get_header_value("Content-Type").find("javascript"), std::string::npos);
}

TEST_F(ViewTest, FramesAreThePlayersFramesToneMapped) {
    start();
    const Frame reference = server_->player()->render(lights());
    struct Case {
        std::string extra;
        ImageRGB image;
        float exposure;
    };
    const std::vector<Case> cases = {
        {"", sum(reference), 0.0f},
        {R"(, "layer": "direct", "exposure": 1.5)", reference.direct, 1.5f},
        {R"(, "layer": "indirect", "exposure": -0.5)", reference.indirect, -0.5f},
    };
    for (const Case& c : cases) {
        auto res = post("/api/frame", lightsBody(c.extra));
        ASSERT_TRUE(res);
        ASSERT_EQ(res->status, 200) << res->body;
        EXPECT_EQ(res->get_header_value("Content-Type"), "image/png");
        EXPECT_EQ(res->get_header_value("X-Relume-Final"), "1");
        EXPECT_EQ(res->get_header_value("X-Relume-Coverage").find(','), 8u)
            << "one coverage per light: " << res->get_header_value("X-Relume-Coverage");
        int w = 0, h = 0;
        std::vector<unsigned char> rgb = decodePng(res->body, &w, &h);
        ASSERT_EQ(w, 40);
        ASSERT_EQ(h, 36);
        EXPECT_EQ(rgb, tonemapSrgb8(c.image, c.exposure)) << c.extra;
    }
}

TEST_F(ViewTest, PassesStreamEndsInTheExactFrame) {
    start();
    auto res = post("/api/passes", lightsBody());
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200) << res->body;
    EXPECT_EQ(res->get_header_value("Content-Type"), "application/x-relume-passes");
    std::string lastPng;
    const std::vector<json> metas = passRecords(res->body, &lastPng);
    ASSERT_GE(metas.size(), 2u) << "144 trees: pass 0 reads a sample, later passes the rest";
    for (size_t i = 0; i < metas.size(); ++i) {
        EXPECT_EQ(metas[i]["pass"], i);
        EXPECT_EQ(metas[i]["final"], i + 1 == metas.size());
        if (i > 0) {
            EXPECT_GE(metas[i]["weightFraction"].get<double>(),
                      metas[i - 1]["weightFraction"].get<double>());
        }
    }
    EXPECT_DOUBLE_EQ(metas.back()["weightFraction"].get<double>(), 1.0);
    // The final pass is the full combine to float rounding: its 8-bit image is
    // the exact frame's but for pixels a rounding apart.
    int w = 0, h = 0;
    std::vector<unsigned char> rgb = decodePng(lastPng, &w, &h);
    std::vector<unsigned char> exact = tonemapSrgb8(sum(server_->player()->render(lights())), 0.0f);
    ASSERT_EQ(rgb.size(), exact.size());
    for (size_t i = 0; i < rgb.size(); ++i) EXPECT_LE(std::abs(rgb[i] - exact[i]), 1) << i;
}

TEST_F(ViewTest, ExportWritesThePlayersLayersIntoTheExportDirectory) {
    start();
    auto res = post("/api/export", lightsBody(R"(, "name": "alt_1")"));
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200) << res->body;
    EXPECT_EQ(json::parse(res->body)["file"], "alt_1.exr");
    const std::string path = dir_->file("exports/alt_1.exr");
    std::map<std::string, std::string> attributes;
    auto layers = readExr(path, &attributes);
    const Frame reference = server_->player()->render(lights());
    ASSERT_EQ(layers.count(""), 1u);
    EXPECT_EQ(layers[""].pixels, sum(reference).pixels);
    EXPECT_EQ(layers["direct"].pixels, reference.direct.pixels);
    EXPECT_EQ(layers["indirect"].pixels, reference.indirect.pixels);
    EXPECT_EQ(attributes["relume:renderer"], "relume-view");
    // The light set recorded is the request's, as trajectory JSON.
    json recorded = json::parse(attributes["relume:lights"]);
    ASSERT_EQ(recorded.size(), 2u);
    EXPECT_NEAR(recorded[1]["spot"][4].get<double>(), 60.0, 1e-4);
    // Names are names, never paths.
    for (const char* name : {"../evil", "/tmp/evil", "a/b", "..", ".hidden", ""}) {
        auto bad = post("/api/export", lightsBody(std::string(R"(, "name": ")") + name + "\""));
        ASSERT_TRUE(bad);
        EXPECT_EQ(bad->status, 400) << name;
    }
    EXPECT_FALSE(std::filesystem::exists(dir_->file("evil.exr")));
}

TEST_F(ViewTest, ExportIsRefusedWithoutAnExportDirectory) {
    ViewOptions o;
    o.exportDir = "-";
    start(o);
    auto res = post("/api/export", lightsBody());
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 403);
    EXPECT_NE(json::parse(res->body)["error"].get<std::string>().find("--export-dir"),
              std::string::npos);
    EXPECT_THROW(ViewServer(cacheDir_,
                            [] {
                                ViewOptions x;
                                x.exportDir = "/nonexistent/relume-exports";
                                return x;
                            }()),
                 std::exception);
}

TEST_F(ViewTest, BadRequestsGet4xxWithAJsonErrorAndTheServerGoesOn) {
    ViewOptions o;
    o.maxBodyBytes = 4096;
    start(o);
    struct Case {
        std::string method, path, body;
        int status;
        std::string message;  // a part of the error
    };
    const std::string big(8192, ' ');
    std::string many = R"({"lights": [)";
    for (int i = 0; i < 65; ++i) many += std::string(i ? "," : "") + R"({"pos": [1, 1.5, 1]})";
    many += "]}";
    const std::vector<Case> cases = {
        {"POST", "/api/frame", "{", 400, "malformed JSON"},
        {"POST", "/api/frame", "[1, 2]", 400, "expected a JSON object"},
        {"POST", "/api/frame", "{}", 400, "lights: expected a non-empty array"},
        {"POST", "/api/frame", R"({"lights": []})", 400, "lights: expected a non-empty array"},
        {"POST", "/api/frame", R"({"lights": [{"pos": "up"}]})", 400, "lights[0].pos"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5]}]})", 400, "lights[0].pos"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1e400, 1, 1]}]})", 400, "malformed JSON"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [NaN, 1, 1]}]})", 400, "malformed JSON"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1], "intensity": -1}]})", 400,
         "lights[0]"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1], "intensity": 1e12}]})", 400,
         "lights[0]"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1e8, 1.5, 1]}]})", 400,
         "outside the scene's region"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1], "spot": [0, -1, 0, 50, 40]}]})",
         400, "lights[0]"},
        {"POST", "/api/frame", many, 400, "at most 64 lights, got 65"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1]}], "exposure": 1000})", 400,
         "exposure"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1]}], "exposure": "bright"})", 400,
         "exposure: expected a number"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1]}], "layer": "ambient"})", 400,
         "layer"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1]}], "colour": [1, 0, 0]})", 400,
         "unknown field 'colour'"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1], "colour": [1, 0, 0]}]})", 400,
         "lights[0]: unknown field 'colour' (known: pos, color, intensity, spot)"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1]}], "progressive": 1})", 400,
         "progressive"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1]}], "seed": 1.5})", 400,
         "seed: expected an integer"},
        {"POST", "/api/passes", R"({"lights": 3})", 400, "lights"},
        {"POST", "/api/frame", R"({"lights": [{"pos": [1, 1.5, 1]}], "pad": ")" + big + "\"}", 413,
         "too large"},
        {"POST", "/api/pick", R"({"x": 500, "y": 1})", 400, "x:"},
        {"POST", "/api/pick", R"({"x": 5})", 400, "required"},
        {"GET", "/api/frame", "", 405, "method not allowed"},
        {"DELETE", "/api/info", "", 405, "method not allowed"},
        {"GET", "/api/nothing", "", 404, "no such resource"},
        {"GET", "/../../etc/passwd", "", 404, ""},
        {"GET", "/secret.txt", "", 404, ""},
    };
    for (const Case& c : cases) {
        httplib::Request req;
        req.method = c.method;
        req.path = c.path;
        req.body = c.body;
        if (!c.body.empty()) req.set_header("Content-Type", "application/json");
        auto res = client_->send(req);
        ASSERT_TRUE(res) << c.method << " " << c.path << " " << c.body.substr(0, 80);
        EXPECT_EQ(res->status, c.status)
            << c.method << " " << c.path << " " << c.body.substr(0, 80) << " → " << res->body;
        json error = json::parse(res->body, nullptr, false);
        ASSERT_TRUE(error.is_object() && error.contains("error")) << res->body;
        EXPECT_NE(error["error"].get<std::string>().find(c.message), std::string::npos)
            << c.body.substr(0, 80) << " → " << res->body;
    }
    auto ok = post("/api/frame", lightsBody());
    ASSERT_TRUE(ok);
    EXPECT_EQ(ok->status, 200);
}

TEST_F(ViewTest, ConcurrentClientsEachGetTheirOwnFrame) {
    start();
    // Four clients, each with its own light, five frames each, all at once.
    const int clients = 4, frames = 5;
    std::vector<std::vector<unsigned char>> expected(clients);
    std::vector<std::string> bodies(clients);
    for (int c = 0; c < clients; ++c) {
        bodies[c] = R"({"lights": [{"pos": [)" + std::to_string(0.7 + 0.2 * c) +
                    R"(, 1.55, 1.0], "intensity": 1.5}], "session": "c)" + std::to_string(c) +
                    "\"}";
        expected[c] = tonemapSrgb8(
            sum(server_->player()->render(server_->parseFrameRequest(bodies[c]).lights)), 0.0f);
    }
    std::atomic<int> good{0}, bad{0};
    std::vector<std::thread> threads;
    for (int c = 0; c < clients; ++c)
        threads.emplace_back([&, c] {
            httplib::Client cl("127.0.0.1", port_);
            cl.set_read_timeout(60, 0);
            for (int f = 0; f < frames; ++f) {
                auto res = cl.Post("/api/frame", bodies[c], "application/json");
                int w = 0, h = 0;
                if (res && res->status == 200 && decodePng(res->body, &w, &h) == expected[c])
                    ++good;
                else
                    ++bad;
            }
        });
    for (auto& t : threads) t.join();
    EXPECT_EQ(good.load(), clients * frames);
    EXPECT_EQ(bad.load(), 0);
}

TEST_F(ViewTest, PickFindsTheSurfaceSeenThroughAPixel) {
    start();
    auto res = post("/api/pick", R"({"x": 20.5, "y": 18.5})");
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200) << res->body;
    json hit = json::parse(res->body);
    ASSERT_TRUE(hit["hit"].get<bool>());
    const Camera& cam = server_->player()->camera();
    glm::vec3 p(hit["pos"][0].get<float>(), hit["pos"][1].get<float>(), hit["pos"][2].get<float>());
    glm::vec3 n(hit["normal"][0].get<float>(), hit["normal"][1].get<float>(),
                hit["normal"][2].get<float>());
    const glm::vec3 dir = cam.rayDirection(20.5f, 18.5f, 40, 36);
    // On the pixel's ray, at the reported distance, the normal facing the camera.
    EXPECT_NEAR(glm::length(p - (cam.eyeWorld + hit["distance"].get<float>() * dir)), 0.0f, 1e-4f);
    EXPECT_NEAR(glm::length(glm::cross(glm::normalize(p - cam.eyeWorld), dir)), 0.0f, 1e-4f);
    EXPECT_LT(glm::dot(n, dir), 0.0f);
    EXPECT_NEAR(glm::length(n), 1.0f, 1e-4f);
}

// A --grow server on a free loopback port that grows `treesPerKey` trees per
// position with `threads` threads. Grow-mode frames do not converge (no trees
// shot at still lights): the cases count the trees their growth adds.
ViewOptions growOptions(uint32_t treesPerKey, int threads) {
    ViewOptions o;
    o.port = 0;
    o.grow = true;
    o.growth.treesPerKey = treesPerKey;
    o.growth.threads = threads;
    o.player.threads = 2;
    o.convergeTrees = 0;
    return o;
}

// --grow: a frame whose light is poorly covered asks for trees from that
// light (shot and gathered in the server, beside the frames); once they are
// added the server plays them, which covers the light, and writes them to
// the cache behind: a complete cache of two layers.
TEST(ViewGrowth, APoorlyCoveredLightGrowsTheCacheUntilItIsCovered) {
    test::TempDir dir;
    const std::string cache = test::buildBoxCache(dir, 40, 36, 13);
    ViewServer server(cache, growOptions(16, 2));
    const int port = server.bind();
    std::thread serving([&] { server.serve(); });
    httplib::Client client("127.0.0.1", port);
    client.set_read_timeout(60, 0);
    // Low under the keys, beside the box: most of its light falls where no key shot.
    const std::string body = R"({"lights": [{"pos": [1.32, 1.1, 1.35]}]})";
    auto first = client.Post("/api/frame", body, "application/json");
    ASSERT_TRUE(first);
    ASSERT_EQ(first->status, 200) << first->body;
    const double before = std::stod(first->get_header_value("X-Relume-Coverage"));
    ASSERT_LT(before, 0.99) << "the test needs a poorly covered light";
    // The frame asked for growth; wait for it (bounded).
    json grow;
    for (int i = 0; i < 600; ++i) {
        grow = json::parse(client.Get("/api/info")->body)["grow"];
        if (grow["grown"].get<int>() > 0 || !grow["lastError"].get<std::string>().empty()) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_EQ(grow["lastError"], "") << grow.dump();
    ASSERT_EQ(grow["grown"], 1) << grow.dump();
    for (int i = 0; i < 600 && grow["treesWritten"].get<int>() < 16; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        grow = json::parse(client.Get("/api/info")->body)["grow"];
    }
    EXPECT_EQ(grow["treesWritten"], 16) << grow.dump();
    EXPECT_EQ(grow["layers"], 2);
    json info = json::parse(client.Get("/api/info")->body);
    EXPECT_EQ(info["trees"], 144u + 16u);
    EXPECT_EQ(info["keys"].size(), 7u);
    auto after = client.Post("/api/frame", body, "application/json");
    ASSERT_TRUE(after);
    ASSERT_EQ(after->status, 200);
    const double grown = std::stod(after->get_header_value("X-Relume-Coverage"));
    EXPECT_GE(grown, 0.99) << "coverage " << before << " before growth";
    // The grown cache is a complete, valid cache of two layers.
    cache::CacheReader reader(cache);
    EXPECT_TRUE(reader.isComplete());
    EXPECT_EQ(reader.layers().size(), 2u);
    server.stop();
    serving.join();
}

// Everything at once, as a designer's page and a script would do it: clients
// rendering frames, a progressive stream cancelled by a newer frame of its
// session, info, pick and export, while a growth shoots trees, adds them to
// the player between frames and writes them behind. Every request succeeds,
// the growth commits, and a frame after it is the grown player's frame. Under ThreadSanitizer
// (scripts/check.sh) this is the server's race test.
TEST(ViewConcurrency, FramesPassesExportsAndGrowthAtOnce) {
    test::TempDir dir;
    const std::string cache = test::buildBoxCache(dir, 40, 36, 17);
    std::filesystem::create_directories(dir.file("exports"));
    ViewOptions o = growOptions(8, 1);
    o.exportDir = dir.file("exports");
    ViewServer server(cache, o);
    const int port = server.bind();
    std::thread serving([&] { server.serve(); });

    std::atomic<bool> grown{false};
    std::atomic<int> requests{0}, failures{0};
    std::mutex failureMutex;
    std::string firstFailure;
    auto fail = [&](const std::string& what) {
        ++failures;
        std::lock_guard<std::mutex> lock(failureMutex);
        if (firstFailure.empty()) firstFailure = what;
    };
    // Each worker repeats its request until the growth has committed and it
    // has made at least `minimum` requests (bounded: 240 s in all).
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(240);
    auto repeat = [&](int minimum, const std::function<void(httplib::Client&)>& once) {
        httplib::Client cl("127.0.0.1", port);
        cl.set_read_timeout(120, 0);
        for (int n = 0; (n < minimum || !grown) && std::chrono::steady_clock::now() < deadline;
             ++n) {
            once(cl);
            ++requests;
        }
    };
    auto expect200 = [&](const char* what, const httplib::Result& res) {
        if (!res)
            fail(std::string(what) + ": no response");
        else if (res->status != 200)
            fail(std::string(what) + ": " + std::to_string(res->status) + " " + res->body);
    };
    // Low under the keys, beside the box: poorly covered, so its frames grow the cache.
    const std::string poor = R"({"lights": [{"pos": [1.32, 1.1, 1.35]}]})";
    const std::string covered =
        R"({"lights": [{"pos": [1.0, 1.55, 1.0], "color": [1, 0.8, 0.6], "intensity": 2}]})";
    std::vector<std::thread> workers;
    workers.emplace_back([&] {
        repeat(4, [&](httplib::Client& cl) {
            expect200("frame (poor)", cl.Post("/api/frame", poor, "application/json"));
        });
    });
    workers.emplace_back([&] {
        repeat(4, [&](httplib::Client& cl) {
            expect200("frame", cl.Post("/api/frame", covered, "application/json"));
        });
    });
    // A progressive stream and, from another connection, a newer frame of the
    // same session, which cancels the stream's remaining passes.
    workers.emplace_back([&] {
        const std::string a = R"({"lights": [{"pos": [0.9, 1.5, 1.1]}], "session": "drag"})";
        const std::string b = R"({"lights": [{"pos": [1.1, 1.5, 0.9]}], "session": "drag"})";
        repeat(3, [&](httplib::Client& cl) {
            std::thread newer([&] {
                httplib::Client other("127.0.0.1", port);
                other.set_read_timeout(120, 0);
                expect200("frame (newer)", other.Post("/api/frame", b, "application/json"));
            });
            expect200("passes", cl.Post("/api/passes", a, "application/json"));
            newer.join();
        });
    });
    workers.emplace_back([&] {
        repeat(8, [&](httplib::Client& cl) {
            expect200("info", cl.Get("/api/info"));
            expect200("pick",
                      cl.Post("/api/pick", R"({"x": 12.5, "y": 20.5})", "application/json"));
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        });
    });
    workers.emplace_back([&] {
        int n = 0;
        repeat(2, [&](httplib::Client& cl) {
            const std::string body = R"({"name": "concurrent-)" + std::to_string(n++) +
                                     R"(", "lights": [{"pos": [1.0, 1.5, 1.0]}]})";
            expect200("export", cl.Post("/api/export", body, "application/json"));
        });
    });
    // The growth's progress, from /api/info: done when one layer has committed.
    json grow;
    {
        httplib::Client cl("127.0.0.1", port);
        while (std::chrono::steady_clock::now() < deadline) {
            auto res = cl.Get("/api/info");
            if (res && res->status == 200) {
                grow = json::parse(res->body)["grow"];
                if (grow["grown"].get<int>() > 0 || !grow["lastError"].get<std::string>().empty())
                    break;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
    }
    grown = true;
    for (auto& t : workers) t.join();
    EXPECT_EQ(failures.load(), 0) << firstFailure;
    EXPECT_GT(requests.load(), 20);
    ASSERT_EQ(grow["lastError"], "") << grow.dump();
    ASSERT_GE(grow["grown"].get<int>(), 1) << grow.dump();
    // After the growth the server plays the grown cache: its frame is that
    // player's frame, byte for byte.
    httplib::Client cl("127.0.0.1", port);
    cl.set_read_timeout(120, 0);
    auto res = cl.Post("/api/frame", covered, "application/json");
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200) << res->body;
    const std::shared_ptr<CachePlayer> grownPlayer = server.player();
    EXPECT_GT(grownPlayer->treeCount(), 144u);
    int w = 0, h = 0;
    EXPECT_EQ(
        decodePng(res->body, &w, &h),
        tonemapSrgb8(sum(grownPlayer->render(server.parseFrameRequest(covered).lights)), 0.0f));
    server.stop();
    serving.join();
    cache::CacheReader reader(cache);
    EXPECT_TRUE(reader.isComplete());
}

// A server of `cache` with `options`, serving from a thread of its own until
// destroyed, and a client of it.
struct ServedCache {
    ServedCache(const std::string& cache, const ViewOptions& options)
        : server(cache, options),
          port(server.bind()),
          serving([this] { server.serve(); }),
          client("127.0.0.1", port) {
        client.set_read_timeout(120, 0);
    }
    ~ServedCache() {
        server.stop();
        serving.join();
    }
    ViewServer server;
    int port;
    std::thread serving;
    httplib::Client client;
};

// The online (paper) mode: frames at moving positions, then at a still one.
// The growth thread shoots keys of one tree at the latest lights; an online
// frame weights the last `window` shots and, while the light stays, every key
// shot there, so its trees grow past the window until the cap, every frame
// with an error estimate. Meanwhile another client plays the whole cache
// (view mode) and reads /api/info: every request succeeds. Which frames see
// how many trees depends on the machine's timing, and this box's images are
// heavy-tailed (seen 0.56 at 4 trees, 0.21 at 18, 0.25 at 138, 0.13 at 341),
// so the estimate's fall with the trees is not asked here: the error
// estimate's own cases check it on fixed trees
// (ErrorEstimate.MatchesTheActualErrorAndFallsAsOneOverRootN).
TEST(ViewGrowth, OnlineModeShootsAtTheLightAndAStillLightConverges) {
    test::TempDir dir;
    const std::string cache = test::buildBoxCache(dir, 40, 36, 19);
    ViewOptions o = growOptions(8, 1);
    o.window = 6;
    // Under ThreadSanitizer a smaller cap: its stage checks the threads, not
    // the convergence, and each shot costs about ten times as much there.
#if defined(__SANITIZE_THREAD__)
    constexpr int kStillCap = 48;
#else
    constexpr int kStillCap = 160;
#endif
    o.convergeTrees = kStillCap;
    ServedCache served(cache, o);
    ViewServer& server = served.server;
    httplib::Client& client = served.client;
    const int port = served.port;
    auto online = [](float x) {
        return fmt::format(R"({{"lights": [{{"pos": [{}, 1.45, 1.0]}}], "mode": "online"}})", x);
    };
    std::atomic<bool> done{false};
    std::atomic<int> failures{0};
    std::thread viewer([&] {
        httplib::Client cl("127.0.0.1", port);
        cl.set_read_timeout(120, 0);
        while (!done) {
            auto f =
                cl.Post("/api/frame", R"({"lights": [{"pos": [1.0, 1.5, 1.0]}], "mode": "view"})",
                        "application/json");
            if (!f || f->status != 200 || f->get_header_value("X-Relume-Mode") != "view")
                ++failures;
            auto i = cl.Get("/api/info");
            if (!i || i->status != 200) ++failures;
            std::this_thread::sleep_for(std::chrono::milliseconds(30));
        }
    });
    // Joined however the case ends (a failed ASSERT returns early).
    struct Joiner {
        std::atomic<bool>& done;
        std::thread& thread;
        ~Joiner() {
            done = true;
            if (thread.joinable()) thread.join();
        }
    } joiner{done, viewer};
    // Moving: a new position per frame.
    for (int i = 0; i < 8; ++i) {
        auto res = client.Post("/api/frame", online(0.8f + 0.05f * i), "application/json");
        ASSERT_TRUE(res);
        ASSERT_EQ(res->status, 200) << res->body;
        EXPECT_EQ(res->get_header_value("X-Relume-Mode"), "online");
        EXPECT_EQ(res->get_header_value("X-Relume-Converging"), "1");
        std::this_thread::sleep_for(std::chrono::milliseconds(40));
    }
    // Still: frames at one position until the server stops shooting (bounded).
    const std::string still = online(1.2f);
    int trees = 0, firstTrees = 0;
    double first = -1, last = -1;
    bool converging = true;
    for (int i = 0; i < 3000 && converging; ++i) {
        auto res = client.Post("/api/frame", still, "application/json");
        ASSERT_TRUE(res);
        ASSERT_EQ(res->status, 200) << res->body;
        trees = std::stoi(res->get_header_value("X-Relume-Trees"));
        converging = res->get_header_value("X-Relume-Converging") == "1";
        const std::string e = res->get_header_value("X-Relume-Error");
        if (e != "unknown" && trees >= 4) {
            if (first < 0) first = std::stod(e), firstTrees = trees;
            last = std::stod(e);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    done = true;
    viewer.join();
    EXPECT_EQ(failures.load(), 0);
    EXPECT_FALSE(converging) << "the still light's shooting did not end at its cap";
    // The window: the still light's kStillCap keys and what remains of the
    // last 6 moving shots; nearly all of their trees weighted.
    EXPECT_GE(trees, kStillCap * 3 / 4);
    EXPECT_LE(trees, kStillCap + 6);
    ASSERT_GT(first, 0.0);
    EXPECT_LE(firstTrees, 24);
    EXPECT_GT(last, 0.0) << "from " << firstTrees << " to " << trees << " trees";
    EXPECT_LT(last, 1.0) << "the estimate at the cap, from " << first << " at " << firstTrees;
    const json live = json::parse(client.Get("/api/info")->body)["grow"]["live"];
    EXPECT_EQ(live["mode"], "online");
    EXPECT_EQ(live["stillTrees"], kStillCap);
    EXPECT_GE(live["windowKeys"].get<int>(), kStillCap);
    EXPECT_LE(live["windowKeys"].get<int>(), kStillCap + 6);
    EXPECT_GE(live["onlineShots"].get<int>(), kStillCap + 1);
    // Every shot joined the cache's player: a view frame plays them all.
    EXPECT_EQ(server.player()->treeCount(), 144u + live["onlineShots"].get<size_t>());
    // With --grow an unknown mode is still a 400 naming the field.
    auto bad = client.Post("/api/frame", R"({"lights": [{"pos": [1, 1.5, 1]}], "mode": "paper"})",
                           "application/json");
    ASSERT_TRUE(bad);
    EXPECT_EQ(bad->status, 400);
    EXPECT_NE(json::parse(bad->body)["error"].get<std::string>().find("mode: expected"),
              std::string::npos);
}

// Grow mode (the default with --grow): a covered light moved and then held
// still 0.3 s converges: keys of one tree shot at it join the cache, up to the
// cap, while its frames say so and estimate their error. The light as first
// shown is left alone.
TEST(ViewGrowth, AGrowModeLightThatStaysConvergesUpToTheCap) {
    test::TempDir dir;
    const std::string cache = test::buildBoxCache(dir, 40, 36, 23);
    ViewOptions o = growOptions(8, 1);
    o.convergeTrees = 24;
    ServedCache served(cache, o);
    ViewServer& server = served.server;
    httplib::Client& client = served.client;
    // A light as the page first shows it is not one the user stopped: nothing is shot.
    const std::string first = R"({"lights": [{"pos": [0.9, 1.55, 1.0], "intensity": 2}]})";
    for (int i = 0; i < 25; ++i) {
        auto res = client.Post("/api/frame", first, "application/json");
        ASSERT_TRUE(res);
        EXPECT_EQ(res->get_header_value("X-Relume-Converging"), "0");
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    EXPECT_EQ(server.player()->treeCount(), 144u);
    // Moved, then held still: it converges.
    const std::string body = R"({"lights": [{"pos": [1.0, 1.55, 1.0], "intensity": 2}]})";
    bool converging = true;
    std::string mode, error;
    for (int i = 0; i < 3000 && converging; ++i) {
        auto res = client.Post("/api/frame", body, "application/json");
        ASSERT_TRUE(res);
        ASSERT_EQ(res->status, 200) << res->body;
        ASSERT_GE(std::stod(res->get_header_value("X-Relume-Coverage")), 0.99);
        mode = res->get_header_value("X-Relume-Mode");
        error = res->get_header_value("X-Relume-Error");
        converging = res->get_header_value("X-Relume-Converging") == "1";
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    EXPECT_FALSE(converging);
    EXPECT_EQ(mode, "grow");
    EXPECT_NE(error, "unknown");
    EXPECT_EQ(server.player()->treeCount(), 144u + 24u);
    const json grow = json::parse(client.Get("/api/info")->body)["grow"];
    EXPECT_EQ(grow["live"]["mode"], "grow");
    EXPECT_EQ(grow["live"]["stillTrees"], 24);
    EXPECT_EQ(grow["grown"], 0) << "a covered light asks for no coverage growth";
    // Its progressive passes say the mode; the last estimates the error.
    auto passes = client.Post("/api/passes", body, "application/json");
    ASSERT_TRUE(passes);
    ASSERT_EQ(passes->status, 200);
    std::string png;
    const std::vector<json> metas = passRecords(passes->body, &png);
    ASSERT_GE(metas.size(), 2u);
    for (const json& m : metas) EXPECT_EQ(m["mode"], "grow");
    EXPECT_TRUE(metas.back()["error"].is_number());
    EXPECT_TRUE(metas.front()["error"].is_null());
}

TEST_F(ViewTest, LiveModesAreRefusedWithoutGrowAndAnUnknownModeIs400) {
    start();
    for (const char* mode : {"online", "grow"}) {
        auto res = post("/api/frame", lightsBody(fmt::format(R"(, "mode": "{}")", mode)));
        ASSERT_TRUE(res);
        EXPECT_EQ(res->status, 403) << mode;
        EXPECT_EQ(json::parse(res->body)["error"],
                  fmt::format("mode: \"{}\" needs growth: start relume-view with --grow", mode));
    }
    for (const char* mode : {R"("paper")", "3", "null"}) {
        auto res = post("/api/frame", lightsBody(fmt::format(R"(, "mode": {})", mode)));
        ASSERT_TRUE(res);
        EXPECT_EQ(res->status, 400) << mode;
        EXPECT_EQ(json::parse(res->body)["error"].get<std::string>().rfind("mode: expected", 0), 0u)
            << res->body;
    }
    auto view = post("/api/frame", lightsBody(R"(, "mode": "view")"));
    ASSERT_TRUE(view);
    EXPECT_EQ(view->status, 200);
    EXPECT_EQ(view->get_header_value("X-Relume-Mode"), "view");
    EXPECT_EQ(view->get_header_value("X-Relume-Error"), "unknown");
    const int trees = std::stoi(view->get_header_value("X-Relume-Trees"));
    EXPECT_GT(trees, 0);
    EXPECT_LE(trees, 144);
}

TEST_F(ViewTest, GrowthIsRefusedWithoutGrow) {
    start();
    auto res = post("/api/grow", lightsBody());
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 403);
    EXPECT_EQ(json::parse(client_->Get("/api/info")->body)["grow"]["enabled"], false);
}

}  // namespace
