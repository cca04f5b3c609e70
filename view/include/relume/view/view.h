// relume-view: an HTTP server that lights a cache live in the browser
// (docs/view.md). It serves the single-page viewer (view/web, embedded at
// build time) and a JSON scripting API over one CachePlayer:
//   GET  /api/info    the cache: resolution, keys, trees, bounds, camera, layers;
//   POST /api/frame   lights → PNG (headers: frame time, coverage, passes;
//                     the mode, its trees and the estimated error);
//   POST /api/passes  the same, every progressive pass as it is combined;
//   POST /api/pick    a pixel → the surface point and normal seen there;
//   POST /api/export  the frame as the player's multi-layer EXR (or, from a
//                     surface cache, the lit lightmap atlas as EXR or the lit
//                     scene as .glb), written into the directory given at
//                     start-up, never one from a request;
//   POST /api/grow    (--grow) trees from these lights' positions, appended to
//                     the cache in the background (relume/live/growth.h);
//   GET  /api/stream  upgraded to a WebSocket (the page's frame stream): light
//                     states in, frames out as soon as rendered, JPEG while the
//                     lights move and the still frame's passes until final
//                     (view/src/frame_stream.h).
// A frame request's "mode" says what it asks of the live engine (--grow):
// "view" plays the cache; "grow" (the default with --grow) also grows it where
// a light is poorly covered and, once a light has stayed still, shoots trees at
// it until the frame converges; "online" is the paper's online mode, a frame of
// the trees shot at the lights' latest positions (ViewOptions::window).
// A surface cache (relume-precompute --surface) is seen from any camera: a
// frame request, a stream state and a pick may carry "camera" (the spec
// string of relume-player --camera, "eye=x,y,z target=x,y,z [up=x,y,z]
// fov=DEG"; default the cache's camera), its frames are
// ViewOptions::surfaceWidth × surfaceHeight (SurfaceFrames). A screen cache
// refuses a camera (400): it plays the one it was built for.
// Every malformed request is answered 4xx with {"error": "..."}; the server
// goes on. Frames are rendered one at a time (the player's own pool makes each
// one parallel); a newer frame request cancels the progressive passes of an
// older one between passes.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "relume/live/growth.h"
#include "relume/live/live_engine.h"
#include "relume/player/player.h"
#include "relume/scene/camera.h"

namespace relume {

struct StreamState;
struct StreamPass;
class SurfaceFrames;

struct ViewOptions {
    std::string bindAddress = "127.0.0.1";  // loopback only unless asked
    int port = 8080;                        // 0: any free port (tests)
    // Where POST /api/export writes; empty: export is refused (403).
    std::string exportDir;
    PlayerOptions player;
    // Request bodies beyond this many bytes are refused (413).
    size_t maxBodyBytes = 1 << 20;
    // HTTP worker threads (concurrent connections served); frames still
    // render one at a time.
    int httpThreads = 8;
    // Slow and idle clients (view/src/http_front.h): a connection is closed
    // after idleSeconds without a request byte, a request whose headers take
    // longer than headerSeconds or whose body takes longer than bodySeconds
    // gets 408; beyond maxConnections open, the longest-waiting one is closed.
    // A client that sends nothing never holds an HTTP thread.
    double idleSeconds = 5.0;
    double headerSeconds = 10.0;
    double bodySeconds = 30.0;
    size_t maxConnections = 512;
    // The frame stream (GET /api/stream): sockets open at once, the JPEG
    // quality of moving frames (1-100), and how long the newest state stays
    // unchanged before its frame refines (a state sent with "still" refines
    // at once).
    size_t maxStreams = 16;
    int jpegQuality = 85;
    double streamStillSeconds = 0.12;
    // The moving frame's budget in milliseconds (its render and encode) for
    // dynamic resolution: when a moving frame took longer, the next ones
    // render at half the resolution on each axis (CachePlayer::renderPreview
    // with a factor, down to a quarter), the page scaling them up; when one
    // took under a third of it, the resolution doubles again. The still
    // passes are always at full resolution. 0: moving frames at full
    // resolution, one direct sample per pixel.
    double movingBudgetMs = 0.0;
    // Online growth (--grow): where a frame's light is covered under
    // growth.coverage, or on POST /api/grow, the live engine shoots
    // growth.treesPerKey trees from the light's position beside the frames,
    // adds them to the player between two frames (every D grown) and writes
    // them to the cache behind (a layer per commit).
    bool grow = false;
    GrowthOptions growth;
    // The live modes (with grow). Online: a growth thread shoots keys of one
    // tree each at the lights of the latest online frame request; an online
    // frame weights the keys of the last `window` online shots and, while the
    // lights stay where they are, every key shot there since they stopped.
    // At most convergeTrees trees are shot at one still position (grow mode
    // shoots none when 0; online mode then one per position), none once the
    // latest frame there estimates its error under kConvergedError, and none
    // when no live frame request came for liveIdleSeconds. Grow mode shoots
    // at a light once it has stayed stillSeconds.
    size_t window = 256;
    uint32_t convergeTrees = 1024;
    double stillSeconds = 0.3;
    double liveIdleSeconds = 3.0;
    // A surface cache's frames: their size, and the camera samples per pixel
    // of a still frame (stratified, antialiased; a moving camera's stream
    // frames take one).
    int surfaceWidth = 640, surfaceHeight = 360;
    int surfaceSpp = 4;
};

// A still light's frame counts as converged under this estimated relative
// RMS error of its indirect layer (relume/live/error_estimate.h).
inline constexpr double kConvergedError = 0.005;

// The state of online growth, as GET /api/info reports it.
struct GrowthStatus {
    bool enabled = false;
    bool running = false;
    uint32_t layers = 0, keys = 0;
    uint64_t trees = 0;
    uint32_t grown = 0;            // positions grown since start-up
    double lastSeconds = 0;        // the last growth's time (shoot, gather, add)
    std::string lastError;         // the last failure ("" if none)
    uint64_t treesWritten = 0;     // of the grown trees, those committed to the cache
    uint64_t writeQueue = 0;       // batches waiting for the disk
    uint64_t keysNotWritten = 0;   // grown keys the disk could not keep (write_behind.h)
    std::vector<glm::vec3> queue;  // positions waiting (the running one first)
    // The live target: the mode of the latest live frame request ("" when
    // none), whether the growth thread shoots at it now, the trees shot at its
    // still position, the online shots in all and those in the window.
    std::string liveMode;
    bool liveShooting = false;
    uint64_t liveStillTrees = 0, liveShots = 0, liveWindowKeys = 0;
};

// A request the API refuses: the HTTP status (4xx) and a one-line reason.
struct RequestError : std::runtime_error {
    RequestError(int statusCode, const std::string& text)
        : std::runtime_error(text), status(statusCode), message(text) {}
    int status = 400;
    std::string message;
};

// What POST /api/frame (and /api/passes, /api/export) asks for, parsed and
// checked against the cache's scene (ViewServer::parseFrameRequest).
struct FrameRequest {
    std::vector<PunctualLight> lights;  // 1..kMaxLightsPerFrame
    float exposure = 0.0f;              // stops, [-40, 40]
    enum class Layer { Combined, Direct, Indirect } layer = Layer::Combined;
    // /api/passes: the progressive combine's options; /api/frame ignores
    // them unless "progressive" is true (then the last pass is answered).
    bool progressive = false;
    double budgetMs = 0.0;  // 0: every pass
    uint64_t seed = 1;
    std::string session;  // a newer request of the same session stops this one's passes
    std::string name;     // /api/export: the file's name, [A-Za-z0-9_.-]{1,64} without ".."
    // "mode": View without --grow; Grow by default with it.
    enum class Mode { View, Grow, Online } mode = Mode::View;
    // "camera" (a surface cache only; none: the cache's camera).
    std::optional<Camera> camera;
    std::string cameraSpec;  // its spec, as sent
    // /api/export's "what": the frame's layers (EXR), or from a surface cache
    // the lit atlas (EXR, relume-player --lightmaps) or the lit scene (.glb,
    // relume-player --gltf).
    enum class Export { Frame, Lightmaps, Glb } exportWhat = Export::Frame;
    // "spp" (a surface cache only): camera samples per pixel, 1..64
    // (default ViewOptions::surfaceSpp).
    int samplesPerPixel = 0;
};

// "view", "grow" or "online".
const char* modeName(FrameRequest::Mode mode);

class ViewServer {
  public:
    // Opens the cache (CachePlayer's errors) and checks the export directory
    // (FileError when it is given and is not a writable directory).
    ViewServer(const std::string& cacheDir, const ViewOptions& options);
    ~ViewServer();
    ViewServer(const ViewServer&) = delete;
    ViewServer& operator=(const ViewServer&) = delete;

    // Binds the address and port; throws std::runtime_error naming them when
    // it cannot. Returns the port bound (the free one when options.port is 0).
    int bind();
    // Serves until stop() (from any thread, or a signal handler's thread).
    // bind() first.
    void serve();
    void stop();

    // The JSON of GET /api/info.
    nlohmann::json info() const;
    // Parses a request body; throws RequestError (400) naming the field.
    FrameRequest parseFrameRequest(const std::string& body) const;
    // The layer the request asks for, rendered (thread-safe: one frame at a
    // time). `cancel`, when given, is polled between progressive passes.
    struct Rendered {
        Frame frame;
        ImageRGB image;  // the requested layer
        double seconds = 0;
        FrameRequest::Mode mode = FrameRequest::Mode::View;
        // The live modes: the estimated relative RMS error of the indirect
        // layer (NaN when not estimated), and whether the growth thread goes on
        // shooting at these lights (the frame will improve).
        double error = std::numeric_limits<double>::quiet_NaN();
        bool converging = false;
    };
    Rendered render(const FrameRequest& request, const std::atomic<bool>* cancel = nullptr,
                    const std::function<bool(const Rendered&)>& onPass = {});

    // Whether the cache is a surface cache, and the camera and size of a
    // request's frames: its own camera or the cache's; a surface cache's
    // frames are ViewOptions::surfaceWidth × surfaceHeight, a screen cache's
    // its own resolution.
    bool surface() const { return surface_ != nullptr; }
    Camera cameraOf(const FrameRequest& request) const;
    int frameWidth() const;
    int frameHeight() const;

    // The player of the cache as it is now (a new one after each growth).
    // The shared pointer keeps it alive while the caller uses it.
    std::shared_ptr<CachePlayer> player() const;
    // Queues growth at these positions (no-op for a position within 1 % of
    // the scene's diagonal of a key or of a queued one, or when --grow is off).
    // Returns how many were queued.
    size_t requestGrowth(const std::vector<glm::vec3>& positionsWorld);
    GrowthStatus growthStatus() const;

  private:
    struct Http;
    struct Growth;
    // The frame stream's side of the server (view/src/view_stream.cpp): a
    // socket's text message → a state (RequestError naming the field), and a
    // state → its passes (StreamHandlers::render).
    StreamState parseStreamState(const std::string& text) const;
    void renderStreamPasses(const StreamState& state, uint64_t frameNumber, bool refine,
                            const std::function<bool(StreamPass&&)>& emit);
    // A body's "camera" (none when absent); RequestError 400 naming it, and
    // for any camera of a screen cache.
    std::optional<Camera> parseCameraField(const nlohmann::json& body) const;
    // The frame lock, taken through the gate as render() takes it.
    std::unique_lock<std::mutex> lockFrame();
    void growthLoop();
    // A live frame request's lights become the live target (online, grow).
    void noteLiveRequest(const FrameRequest& request);
    // Shoots a key of one tree at `at` for the live target of `generation`
    // (Growth::Live) and adds it between two frames.
    void shootAtLiveTarget(const glm::vec3& at, uint64_t generation, FrameRequest::Mode mode);
    // A live frame's estimated error (Rendered::error) and whether its target improves.
    void estimateLiveError(const FrameRequest& request, const CachePlayer& player, Rendered& out);
    std::string cacheDir_;
    ViewOptions options_;
    mutable std::mutex playerMutex_;  // guards player_
    // Guards the player's keys and trees outside a frame: growth adds to them
    // holding this and the render lock.
    mutable std::mutex keysMutex_;
    std::shared_ptr<CachePlayer> player_;
    // The moving frames' resolution factor (1, 2 or 4) under movingBudgetMs,
    // from the last moving frame of any stream.
    std::atomic<int> movingFactor_{1};
    std::unique_ptr<Http> http_;
    std::unique_ptr<Growth> growth_;
    // A surface cache's frames (null for a screen cache); used under the
    // render lock.
    std::unique_ptr<SurfaceFrames> surface_;
    // A surface cache's frame of `request` at `samplesPerPixel` (0: the
    // request's "spp", else ViewOptions::surfaceSpp), its size divided by
    // `factor` (render lock held).
    Frame renderSurface(const FrameRequest& request, int samplesPerPixel = 0, int factor = 1);
    int surfaceSamples(const FrameRequest& request) const {
        return request.samplesPerPixel > 0 ? request.samplesPerPixel : options_.surfaceSpp;
    }
};

// The command-line program relume-view; returns the exit code.
// Every open connection is a file descriptor (the front reads them all, a
// worker each only while it answers): raises this process's soft
// RLIMIT_NOFILE to its hard limit, at most `cap`, so that the connection cap,
// not the descriptors, says when to close idle clients. Returns the soft
// limit in force (1024 when it cannot be read). Call before serving.
size_t raiseDescriptorLimit(size_t cap);

int viewMain(int argc, const char* const* argv);

}  // namespace relume
