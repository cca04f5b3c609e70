// relume-view's server: the HTTP routes over one CachePlayer (view.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include <unistd.h>

#include <fmt/format.h>
#include <httplib.h>

#include "frame_stream.h"
#include "http_front.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/reader.h"
#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/core/parse.h"
#include "relume/core/stopwatch.h"
#include "relume/estimator/build_settings.h"
#include "relume/live/error_estimate.h"
#include "relume/player/playback.h"
#include "relume/player/surface_frames.h"
#include "relume/player/trajectory.h"
#include "relume/scene/light_json.h"
#include "relume/scene/limits.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/view/view.h"
#include "view_assets.h"

namespace relume {
namespace {

using nlohmann::json;

json vec3Json(const glm::vec3& v) {
    return json::array({v.x, v.y, v.z});
}

const char* compactStateName(cache::CompactState state) {
    switch (state) {
        case cache::CompactState::Current:
            return "current";
        case cache::CompactState::Stale:
            return "stale";
        default:
            return "absent";
    }
}

std::string contentType(const std::string& name) {
    auto ends = [&](const char* s) {
        const std::string suffix = s;
        return name.size() >= suffix.size() &&
               name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    if (ends(".html")) return "text/html; charset=utf-8";
    if (ends(".js")) return "text/javascript; charset=utf-8";
    if (ends(".css")) return "text/css; charset=utf-8";
    if (ends(".svg")) return "image/svg+xml";
    return "application/octet-stream";
}

// JSON text that never throws: a string that is not valid UTF-8 (a cache path
// is any bytes) has its bad bytes replaced by U+FFFD rather than throwing
// type_error.316 inside a handler or, worse, inside the error handler.
std::string dumpJson(const json& value) {
    return value.dump(-1, ' ', false, json::error_handler_t::replace);
}

// A request's value for quoting in a one-line error: valid UTF-8, at most 80 characters.
std::string shown(const json& value) {
    return parse::quoted(dumpJson(value));
}

void sendJson(httplib::Response& res, int status, const json& body) {
    res.status = status;
    res.set_content(dumpJson(body), "application/json");
}

// Error messages quote what the client sent (a path, a field name, the JSON
// parser's last token): made valid UTF-8 first, with the bad bytes as \xNN.
void sendError(httplib::Response& res, int status, const std::string& message) {
    sendJson(res, status, json{{"error", parse::validUtf8(message)}});
}

// A number field: finite and in [lo, hi], or RequestError naming it.
double numberField(const json& body, const char* field, double fallback, double lo, double hi) {
    if (!body.contains(field)) return fallback;
    const json& v = body[field];
    if (!v.is_number())
        throw RequestError(400, fmt::format("{}: expected a number, got {}", field, shown(v)));
    const double d = v.get<double>();
    if (!std::isfinite(d) || d < lo || d > hi)
        throw RequestError(400, fmt::format("{}: {} is outside [{}, {}]", field, d, lo, hi));
    return d;
}

// A field whose value is one of `choices`' names: its value, `fallback` when
// absent, else RequestError naming the field and the names.
template <class T>
T choiceField(const json& body, const char* field,
              std::initializer_list<std::pair<const char*, T>> choices, T fallback) {
    if (!body.contains(field)) return fallback;
    const json& v = body[field];
    const std::string s = v.is_string() ? v.get<std::string>() : dumpJson(v);
    std::string names;
    size_t i = 0;
    for (const auto& [name, value] : choices) {
        if (s == name) return value;
        names += i == 0 ? "" : i + 1 == choices.size() ? " or " : ", ";
        names += fmt::format("\"{}\"", name);
        ++i;
    }
    throw RequestError(400, fmt::format("{}: expected {}, got {}", field, names, shown(v)));
}

// An export's file name: 1 to 64 of [A-Za-z0-9_.-], not starting with '.' or
// '-', without "..": a name in the export directory, never a path.
bool isSafeFileName(const std::string& name) {
    if (name.empty() || name.size() > 64 || name[0] == '.' || name[0] == '-') return false;
    if (name.find("..") != std::string::npos) return false;
    return std::all_of(name.begin(), name.end(), [](char c) {
        return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
               c == '_' || c == '.' || c == '-';
    });
}

// Little-endian u32, the length prefix of /api/passes's records.
void appendU32(std::string& out, size_t value) {
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xffu));
}

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t, Clock::time_point now) {
    return std::chrono::duration<double>(now - t).count();
}

std::vector<glm::vec3> positionsOf(const std::vector<PunctualLight>& lights) {
    std::vector<glm::vec3> p;
    for (const PunctualLight& l : lights) p.push_back(l.positionWorld);
    return p;
}

ConnectionLimits connectionLimits(const ViewOptions& options) {
    ConnectionLimits l;
    l.workers = std::max(1, options.httpThreads);
    l.maxBodyBytes = options.maxBodyBytes;
    l.maxConnections = std::max<size_t>(1, options.maxConnections);
    l.idleSeconds = options.idleSeconds;
    l.headerSeconds = options.headerSeconds;
    l.bodySeconds = options.bodySeconds;
    return l;
}

}  // namespace

const char* modeName(FrameRequest::Mode mode) {
    switch (mode) {
        case FrameRequest::Mode::Grow:
            return "grow";
        case FrameRequest::Mode::Online:
            return "online";
        default:
            return "view";
    }
}

struct ViewServer::Http {
    explicit Http(const ConnectionLimits& limits) : server(limits) {}
    GuardedHttpServer server;
    std::mutex renderMutex;  // one frame at a time: the pool already uses every core
    std::mutex renderGate;   // taken to get renderMutex: the growth's add is not starved
    std::atomic<uint64_t> frameRequests{0};
    // The latest frame request per session ("session" in the body): an older
    // request's progressive passes stop when a newer one of its session arrives.
    std::mutex sessionMutex;
    std::map<std::string, uint64_t> latestOfSession;
    std::atomic<uint64_t> exports{0};
    std::unique_ptr<FrameStreamHub> stream;  // GET /api/stream's sockets (from bind())
    bool bound = false;
    std::atomic<bool> stopping{false};
    std::atomic<bool> serving{false};
};

// Online growth: a queue of light positions, worked off one at a time by a
// thread that shoots and gathers their trees (the live engine, beside the
// frames) and adds them to the player between two frames.
struct ViewServer::Growth {
    std::unique_ptr<CacheGrowth> policy;  // null without --grow
    std::unique_ptr<LiveEngine> engine;   // null without --grow or when it could not start
    mutable std::mutex mutex;
    std::condition_variable wake;
    std::deque<glm::vec3> queue;  // front: the one running
    bool running = false, stopping = false;
    uint32_t grown = 0;
    uint32_t layersAtStart = 0;  // the cache's layers when the engine started
    double lastSeconds = 0;
    std::string lastError;
    std::thread thread;
    // The live target: the lights of the latest online or grow frame request,
    // and the keys shot at them (one tree each).
    struct Live {
        FrameRequest::Mode mode = FrameRequest::Mode::View;  // View: no target
        std::vector<glm::vec3> positions;
        Clock::time_point changedAt, requestedAt;
        uint64_t generation = 0;      // +1 whenever the mode or the positions change
        std::deque<uint32_t> recent;  // the keys of the last `window` online shots
        std::vector<uint32_t> still;  // the keys shot at `positions` since they last changed
        size_t next = 0;              // the light shot next (round robin)
        double error = std::numeric_limits<double>::quiet_NaN();  // the latest frame's, here
        bool shooting = false;
        // Grow mode: the lights were moved here from other positions (a light
        // as the page first shows it is no light the user stopped).
        bool moved = false;
        uint64_t shots = 0;  // online shots since start-up
    } live;

    // At most this many trees at one still position (online: at least one).
    uint32_t cap(const ViewOptions& o) const {
        return live.mode == FrameRequest::Mode::Online ? std::max<uint32_t>(1, o.convergeTrees)
                                                       : o.convergeTrees;
    }
    // Whether the target's frame will improve: under the cap and not yet converged.
    bool improving(const ViewOptions& o) const {
        return (live.mode == FrameRequest::Mode::Online ||
                (live.mode == FrameRequest::Mode::Grow && live.moved)) &&
               live.still.size() < cap(o) && !(live.error <= kConvergedError);
    }
    // Whether a key is to be shot at the target now (caller holds `mutex`).
    bool liveDue(const ViewOptions& o, Clock::time_point now) const {
        if (!improving(o) || secondsSince(live.requestedAt, now) > o.liveIdleSeconds) return false;
        return live.mode == FrameRequest::Mode::Online ||
               secondsSince(live.changedAt, now) >= o.stillSeconds;
    }
    // The online window: the last `window` online keys and every key shot at
    // the still positions, ascending (caller holds `mutex`).
    std::vector<uint32_t> onlineWindow() const {
        std::vector<uint32_t> w(live.recent.begin(), live.recent.end());
        if (live.mode == FrameRequest::Mode::Online)
            w.insert(w.end(), live.still.begin(), live.still.end());
        std::sort(w.begin(), w.end());
        w.erase(std::unique(w.begin(), w.end()), w.end());
        return w;
    }
};

ViewServer::ViewServer(const std::string& cacheDir, const ViewOptions& options)
    : cacheDir_(cacheDir),
      options_(options),
      http_(std::make_unique<Http>(connectionLimits(options))),
      growth_(std::make_unique<Growth>()) {
    if (!options_.exportDir.empty()) {
        std::error_code ec;
        if (!std::filesystem::is_directory(options_.exportDir, ec))
            throw FileError(options_.exportDir, "--export-dir", "is not a directory");
    }
    player_ = std::make_shared<CachePlayer>(cacheDir, options_.player);
    if (player_->reader().manifest().surface()) {
        // Growth shoots and gathers screen trees (relume/live): a surface
        // cache grows with relume-precompute --append.
        if (options_.grow)
            throw FileError(cacheDir, "--grow",
                            "is a surface cache (relume-precompute --surface): online growth "
                            "gathers screen images; grow it with relume-precompute --append");
        surface_ = std::make_unique<SurfaceFrames>(*player_);
    }
    // What the reduced moving frames keep, made before the first drag needs it.
    if (options_.movingBudgetMs > 0 && !surface_)
        for (const int factor : {2, 4}) player_->prepareReducedPreview(factor);
    if (options_.grow) {
        growth_->policy = std::make_unique<CacheGrowth>(options_.growth);
        LiveOptions live;
        live.threads = options_.growth.threads;
        live.program = "relume-view";
        try {
            // A layer interrupted earlier (kill -9) is finished first, with its own keys.
            if (LiveEngine::finishInterruptedLayer(*player_, cacheDir, live)) {
                log::info("relume-view: finished the cache's interrupted layer");
                player_ = std::make_shared<CachePlayer>(cacheDir, options_.player);
            }
            growth_->engine = std::make_unique<LiveEngine>(*player_, cacheDir, live);
            growth_->layersAtStart = static_cast<uint32_t>(player_->reader().layers().size());
        } catch (const std::exception& e) {
            // Not this server's to finish (or not writable): it plays, and grows nothing.
            growth_->lastError = e.what();
            log::warn("relume-view: growth is off: " + growth_->lastError);
        }
        if (growth_->engine) growth_->thread = std::thread([this] { growthLoop(); });
    }
}

ViewServer::~ViewServer() {
    stop();
    if (http_->stream) http_->stream->stop();  // its render threads use the player
    {
        std::lock_guard<std::mutex> lock(growth_->mutex);
        growth_->stopping = true;
        if (growth_->engine) growth_->engine->stop();  // a running shoot stops at its next tile
    }
    growth_->wake.notify_all();
    if (growth_->thread.joinable()) growth_->thread.join();
    growth_->engine.reset();  // writes what is queued
}

Camera ViewServer::cameraOf(const FrameRequest& request) const {
    return request.camera ? *request.camera : player()->camera();
}

int ViewServer::frameWidth() const {
    return surface_ ? options_.surfaceWidth : player()->width();
}

int ViewServer::frameHeight() const {
    return surface_ ? options_.surfaceHeight : player()->height();
}

Frame ViewServer::renderSurface(const FrameRequest& request, int samplesPerPixel, int factor) {
    SurfaceView view;
    view.camera = cameraOf(request);
    view.width = std::max(1, options_.surfaceWidth / factor);
    view.height = std::max(1, options_.surfaceHeight / factor);
    view.samplesPerPixel = samplesPerPixel > 0 ? samplesPerPixel : surfaceSamples(request);
    Frame f = surface_->render(request.lights, view);
    f.progress.final = true;
    f.progress.weightFraction = 1.0;
    f.progress.treesWeighted = player()->treeCount();
    f.coverage = player()->coverages(request.lights);  // memoised per light set
    return f;
}

std::shared_ptr<CachePlayer> ViewServer::player() const {
    std::lock_guard<std::mutex> lock(playerMutex_);
    return player_;
}

size_t ViewServer::requestGrowth(const std::vector<glm::vec3>& positions) {
    if (!growth_->engine) return 0;
    const std::shared_ptr<CachePlayer> p = player();
    std::lock_guard<std::mutex> keys(keysMutex_);
    const float near = CacheGrowth::nearKeyDistance(*p);
    size_t queued = 0;
    {
        std::lock_guard<std::mutex> lock(growth_->mutex);
        for (const glm::vec3& x : positions) {
            // Bounded: at most 8 waiting; a position near a key or a queued one is known.
            bool known = growth_->queue.size() >= 8 || CacheGrowth::keyNear(*p, x) >= 0;
            for (const glm::vec3& q : growth_->queue) known = known || glm::distance(q, x) < near;
            if (known) continue;
            growth_->queue.push_back(x);
            ++queued;
        }
    }
    if (queued) growth_->wake.notify_all();
    return queued;
}

GrowthStatus ViewServer::growthStatus() const {
    GrowthStatus g;
    g.enabled = options_.grow;
    const std::shared_ptr<CachePlayer> p = player();
    {
        // The reader too: growth replaces it when its trees are committed.
        std::lock_guard<std::mutex> keys(keysMutex_);
        g.keys = static_cast<uint32_t>(p->keys().size());
        g.trees = p->treeCount();
        g.layers = static_cast<uint32_t>(p->reader().layers().size());
    }
    std::lock_guard<std::mutex> lock(growth_->mutex);
    if (growth_->engine) {
        const WriteBehindStatus w = growth_->engine->writeStatus();
        // Committed layers, whether or not the player plays them from the files yet.
        g.layers = growth_->layersAtStart + static_cast<uint32_t>(w.layersWritten);
        g.treesWritten = w.treesWritten;
        g.writeQueue = w.queuedBatches;
        g.keysNotWritten = w.keysDropped;
        if (g.lastError.empty()) g.lastError = w.error;
    }
    g.running = growth_->running;
    g.grown = growth_->grown;
    g.lastSeconds = growth_->lastSeconds;
    if (!growth_->lastError.empty()) g.lastError = growth_->lastError;
    g.queue.assign(growth_->queue.begin(), growth_->queue.end());
    const Growth::Live& live = growth_->live;
    g.liveMode = live.mode == FrameRequest::Mode::View ? "" : modeName(live.mode);
    g.liveShooting = live.shooting;
    g.liveStillTrees = live.still.size();
    g.liveShots = live.shots;
    g.liveWindowKeys = growth_->onlineWindow().size();
    return g;
}

void ViewServer::noteLiveRequest(const FrameRequest& request) {
    if (!growth_->engine || request.mode == FrameRequest::Mode::View) return;
    const std::vector<glm::vec3> at = positionsOf(request.lights);
    const Clock::time_point now = Clock::now();
    {
        std::lock_guard<std::mutex> lock(growth_->mutex);
        Growth::Live& l = growth_->live;
        // Still means the same positions, exactly: the page sends the same numbers.
        if (l.mode != request.mode || l.positions != at) {
            l.moved = l.mode == request.mode && !l.positions.empty();
            l.mode = request.mode;
            l.positions = at;
            l.changedAt = now;
            ++l.generation;
            l.still.clear();
            l.next = 0;
            l.error = std::numeric_limits<double>::quiet_NaN();
        }
        l.requestedAt = now;
    }
    growth_->wake.notify_all();
}

void ViewServer::shootAtLiveTarget(const glm::vec3& at, uint64_t generation,
                                   FrameRequest::Mode mode) {
    LiveEngine& engine = *growth_->engine;
    std::string error;
    try {
        PunctualLight key;
        key.positionWorld = at;
        // A new key of one tree, even at a key's position: the estimator weights
        // several keys at one place, and each has a stream of its own.
        PreparedKey prepared = engine.shoot(key, 1);
        // The gate first: frames asked for meanwhile wait behind this add.
        std::lock_guard<std::mutex> gate(http_->renderGate);
        std::lock_guard<std::mutex> render(http_->renderMutex);
        std::lock_guard<std::mutex> keys(keysMutex_);
        const uint32_t k = engine.add(std::move(prepared));
        std::lock_guard<std::mutex> lock(growth_->mutex);
        Growth::Live& l = growth_->live;
        if (mode == FrameRequest::Mode::Online) {
            l.recent.push_back(k);
            while (l.recent.size() > options_.window) l.recent.pop_front();
            ++l.shots;
        }
        if (l.generation == generation) l.still.push_back(k);
        l.shooting = false;
        return;
    } catch (const LiveEngine::Stopped&) {
        throw;
    } catch (const std::exception& e) {
        error = e.what();
    }
    std::lock_guard<std::mutex> lock(growth_->mutex);
    growth_->live.shooting = false;
    growth_->live.mode = FrameRequest::Mode::View;  // no retrying a failing shot in a loop
    growth_->lastError = error;
    log::warn("relume-view: a live shot failed: " + error);
}

void ViewServer::growthLoop() {
    LiveEngine& engine = *growth_->engine;
    for (;;) {
        glm::vec3 at{0.0f};
        {
            std::unique_lock<std::mutex> lock(growth_->mutex);
            // Queued positions first, then the live target. Its stillness and
            // idleness are times: polled while it may still want keys.
            Growth::Live& live = growth_->live;
            for (;;) {
                if (growth_->stopping || !growth_->queue.empty()) break;
                const Clock::time_point now = Clock::now();
                if (growth_->liveDue(options_, now)) break;
                if (growth_->improving(options_) &&
                    secondsSince(live.requestedAt, now) <= options_.liveIdleSeconds)
                    growth_->wake.wait_for(lock, std::chrono::milliseconds(20));
                else
                    growth_->wake.wait(lock);
            }
            if (growth_->stopping) break;
            if (growth_->queue.empty()) {
                at = live.positions[live.next++ % live.positions.size()];
                const uint64_t generation = live.generation;
                const FrameRequest::Mode mode = live.mode;
                live.shooting = true;
                lock.unlock();
                try {
                    shootAtLiveTarget(at, generation, mode);
                } catch (const LiveEngine::Stopped&) {
                    break;
                }
                continue;
            }
            at = growth_->queue.front();
            growth_->running = true;
        }
        const Stopwatch growing;
        std::string error;
        try {
            PunctualLight key;
            key.positionWorld = at;
            // Shot and gathered while frames render; added between two frames.
            PreparedKey prepared = engine.shoot(key, options_.growth.treesPerKey);
            // The gate first: frames asked for meanwhile wait behind this add.
            std::lock_guard<std::mutex> gate(http_->renderGate);
            std::lock_guard<std::mutex> render(http_->renderMutex);
            std::lock_guard<std::mutex> keys(keysMutex_);
            engine.add(std::move(prepared));
        } catch (const LiveEngine::Stopped&) {
            break;
        } catch (const std::exception& e) {
            error = e.what();
        }
        std::lock_guard<std::mutex> lock(growth_->mutex);
        growth_->running = false;
        growth_->lastSeconds = growing.seconds();
        growth_->queue.pop_front();
        if (error.empty()) {
            ++growth_->grown;
            log::info(
                fmt::format("relume-view: grew the cache by {} trees at ({:.3g}, {:.3g}, "
                            "{:.3g}) in {:.2f} s",
                            options_.growth.treesPerKey, at.x, at.y, at.z, growth_->lastSeconds));
        } else {
            growth_->lastError = error;
            log::warn("relume-view: growth failed: " + error);
        }
    }
}

json ViewServer::info() const {
    const std::shared_ptr<CachePlayer> shared = player();
    const CachePlayer& p = *shared;
    const GrowthStatus g = growthStatus();
    json queue = json::array();
    for (const glm::vec3& q : g.queue) queue.push_back(vec3Json(q));
    const Camera cam = p.camera();
    json keys = json::array();
    Bounds keyBounds;
    std::unique_lock<std::mutex> keysLock(keysMutex_);
    const std::vector<PunctualLight> keyLights = p.keyLights();
    const size_t treeCount = p.treeCount();
    keysLock.unlock();
    for (const PunctualLight& l : keyLights) {
        keys.push_back(vec3Json(l.positionWorld));
        keyBounds.extend(l.positionWorld);
    }
    json worldFromCamera = json::array();
    for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) worldFromCamera.push_back(cam.worldFromCamera[c][r]);
    json firstKey = keyLights.empty() ? json() : lightToJson(keyLights.front());
    return json{
        {"cache", cacheDir_},
        {"scene", p.scene().sourcePath},
        {"width", frameWidth()},
        {"height", frameHeight()},
        {"trees", treeCount},
        {"keys", keys},
        {"keyLight", firstKey},
        {"keyBounds", {{"min", vec3Json(keyBounds.min)}, {"max", vec3Json(keyBounds.max)}}},
        {"sceneBounds",
         {{"min", vec3Json(p.scene().bounds.min)}, {"max", vec3Json(p.scene().bounds.max)}}},
        // Columns right, up, backward (the camera looks along −Z); yfov vertical.
        {"camera",
         {{"eye", vec3Json(cam.eyeWorld)},
          {"worldFromCamera", worldFromCamera},
          {"yfovDeg", glm::degrees(cam.yfovRad)}}},
        {"layers", json::array({"combined", "direct", "indirect"})},
        // A surface cache: any camera (requests' "camera"), its atlas.
        {"surface", surface_ ? json{{"atlasWidth", surface_->atlasWidth()},
                                    {"atlasHeight", surface_->atlasHeight()},
                                    {"spp", options_.surfaceSpp}}
                             : json()},
        {"compact", compactStateName(p.compactState())},
        {"playsCompact", p.playsCompact()},
        {"export", !options_.exportDir.empty()},
        {"stream", {{"path", "api/stream"}, {"maxSessions", options_.maxStreams}}},
        {"grow",
         {{"enabled", g.enabled},
          {"running", g.running},
          {"layers", g.layers},
          {"grown", g.grown},
          {"treesWritten", g.treesWritten},
          {"writeQueue", g.writeQueue},
          {"keysNotWritten", g.keysNotWritten},
          {"lastSeconds", g.lastSeconds},
          {"lastError", g.lastError},
          {"queue", queue},
          {"coverage", options_.growth.coverage},
          {"treesPerKey", options_.growth.treesPerKey},
          {"live",
           {{"mode", g.liveMode},
            {"shooting", g.liveShooting},
            {"stillTrees", g.liveStillTrees},
            {"onlineShots", g.liveShots},
            {"windowKeys", g.liveWindowKeys},
            {"window", options_.window},
            {"convergeTrees", options_.convergeTrees},
            {"stillSeconds", options_.stillSeconds},
            {"convergedError", kConvergedError}}}}},
        {"limits",
         {{"lights", kMaxLightsPerFrame},
          {"intensity", kMaxIntensity},
          {"coordinate", kMaxCoordinate},
          {"bodyBytes", options_.maxBodyBytes}}},
    };
}

FrameRequest ViewServer::parseFrameRequest(const std::string& text) const {
    json body;
    try {
        body = json::parse(text);
    } catch (const json::exception& e) {  // syntax, or a number beyond double
        throw RequestError(400, std::string("body: malformed JSON: ") + e.what());
    }
    if (!body.is_object()) throw RequestError(400, "body: expected a JSON object");
    static const char* const known[] = {"lights",   "exposure", "layer",   "progressive",
                                        "budgetMs", "seed",     "session", "name",
                                        "mode",     "camera",   "what",    "spp"};
    for (const auto& item : body.items())
        if (std::find_if(std::begin(known), std::end(known),
                         [&](const char* k) { return item.key() == k; }) == std::end(known))
            throw RequestError(400, "body: unknown field '" + parse::quoted(item.key()) + "'");
    FrameRequest r;
    if (!body.contains("lights") || !body["lights"].is_array() || body["lights"].empty())
        throw RequestError(400, "lights: expected a non-empty array of lights");
    const json& lights = body["lights"];
    if (lights.size() > kMaxLightsPerFrame)
        throw RequestError(400, fmt::format("lights: at most {} lights, got {}", kMaxLightsPerFrame,
                                            lights.size()));
    for (size_t i = 0; i < lights.size(); ++i) {
        const std::string element = "lights[" + std::to_string(i) + "]";
        try {
            r.lights.push_back(lightFromJson(lights[i], "request", element));
        } catch (const FileError& e) {
            // "request: lights[0].pos: ..." without the file part.
            std::string m = e.what();
            if (m.rfind("request: ", 0) == 0) m = m.substr(9);
            throw RequestError(400, m);
        }
        r.lights.back().name = "light " + std::to_string(i + 1);
        const std::string why = unusableLight(r.lights.back(), &player()->scene());
        if (!why.empty()) throw RequestError(400, element + ": " + why);
    }
    r.exposure = static_cast<float>(numberField(body, "exposure", 0.0, -40.0, 40.0));
    using Layer = FrameRequest::Layer;
    r.layer = choiceField<Layer>(
        body, "layer",
        {{"combined", Layer::Combined}, {"direct", Layer::Direct}, {"indirect", Layer::Indirect}},
        Layer::Combined);
    if (body.contains("progressive")) {
        if (!body["progressive"].is_boolean())
            throw RequestError(400, "progressive: expected true or false");
        r.progressive = body["progressive"].get<bool>();
    }
    r.budgetMs = numberField(body, "budgetMs", 0.0, 0.0, 600000.0);
    const double seed = numberField(body, "seed", 1.0, 0.0, 9007199254740992.0);
    if (seed != std::floor(seed))
        throw RequestError(400, fmt::format("seed: expected an integer, got {}", seed));
    r.seed = static_cast<uint64_t>(seed);
    if (body.contains("session")) {
        if (!body["session"].is_string()) throw RequestError(400, "session: expected a string");
        r.session = body["session"].get<std::string>();
    }
    if (body.contains("name")) {
        const json& v = body["name"];
        if (!v.is_string() || !isSafeFileName(v.get<std::string>()))
            throw RequestError(
                400, "name: expected 1 to 64 of A-Z a-z 0-9 _ . - (not a path), got " + shown(v));
        r.name = v.get<std::string>();
    }
    using Mode = FrameRequest::Mode;
    r.mode = choiceField<Mode>(
        body, "mode", {{"view", Mode::View}, {"grow", Mode::Grow}, {"online", Mode::Online}},
        options_.grow ? Mode::Grow : Mode::View);
    if (body.contains("mode")) {
        const std::string m = modeName(r.mode);
        if (r.mode != FrameRequest::Mode::View && !options_.grow)
            throw RequestError(403,
                               "mode: \"" + m + "\" needs growth: start relume-view with --grow");
        if (r.mode == FrameRequest::Mode::Online && !growth_->engine) {
            std::lock_guard<std::mutex> lock(growth_->mutex);
            throw RequestError(403, "mode: \"online\": growth is off (" + growth_->lastError + ")");
        }
    }
    r.camera = parseCameraField(body);
    if (r.camera) r.cameraSpec = body["camera"].get<std::string>();
    if (body.contains("spp")) {
        if (!surface_)
            throw RequestError(400, "spp: " + cacheDir_ +
                                        " is a screen cache: its direct samples are the ones "
                                        "it was built with");
        const double spp = numberField(body, "spp", 1.0, 1.0, 64.0);
        if (spp != std::floor(spp))
            throw RequestError(400, fmt::format("spp: expected an integer, got {}", spp));
        r.samplesPerPixel = static_cast<int>(spp);
    }
    using Export = FrameRequest::Export;
    r.exportWhat = choiceField<Export>(
        body, "what",
        {{"frame", Export::Frame}, {"lightmaps", Export::Lightmaps}, {"glb", Export::Glb}},
        Export::Frame);
    if (r.exportWhat != Export::Frame && !surface_)
        throw RequestError(400, "what: " + cacheDir_ +
                                    " is a screen cache: lightmaps and glb come from a surface "
                                    "cache (relume-precompute --surface)");
    return r;
}

std::optional<Camera> ViewServer::parseCameraField(const json& body) const {
    if (!body.contains("camera")) return std::nullopt;
    if (!surface_)
        throw RequestError(400, "camera: " + cacheDir_ +
                                    " is a screen cache: it plays the camera it was built for "
                                    "(a cache for any camera is built with relume-precompute "
                                    "--surface)");
    const json& v = body["camera"];
    if (!v.is_string())
        throw RequestError(400,
                           "camera: expected a camera spec string \"eye=x,y,z "
                           "target=x,y,z [up=x,y,z] fov=DEG\", got " +
                               shown(v));
    try {
        return parseCameraSpec(v.get<std::string>(), "camera");  // its coordinates checked
    } catch (const UsageError& e) {
        throw RequestError(400, e.what());
    }
}

std::unique_lock<std::mutex> ViewServer::lockFrame() {
    // Through the gate: a growth's add waiting there goes before this frame
    // (std::mutex alone is not fair, and a steady stream of frames would keep
    // the add out for good).
    std::unique_lock<std::mutex> gate(http_->renderGate);
    std::unique_lock<std::mutex> lock(http_->renderMutex);
    gate.unlock();
    return lock;
}

ViewServer::Rendered ViewServer::render(const FrameRequest& request,
                                        const std::atomic<bool>* cancel,
                                        const std::function<bool(const Rendered&)>& onPass) {
    const std::unique_lock<std::mutex> lock = lockFrame();
    const std::shared_ptr<CachePlayer> current = player();  // this frame's cache
    const Stopwatch frameTime;
    Rendered out;
    out.mode = request.mode;
    auto compose = [&](const Frame& frame, Rendered& r) {
        const ImageRGB& d = frame.direct;
        const ImageRGB& i = frame.indirect;
        switch (request.layer) {
            case FrameRequest::Layer::Direct:
                r.image = d;
                break;
            case FrameRequest::Layer::Indirect:
                r.image = i;
                break;
            default:
                r.image = combinedImage(frame);
        }
        r.seconds = frameTime.seconds();
    };
    const bool online = request.mode == FrameRequest::Mode::Online && growth_->engine;
    if (surface_) {
        // One pass: the combine is kept while the lights stay, the camera
        // samples while the camera does (SurfaceFrames).
        out.frame = renderSurface(request);
    } else if (online) {
        std::vector<uint32_t> window;
        {
            std::lock_guard<std::mutex> live(growth_->mutex);
            window = growth_->onlineWindow();
        }
        out.frame = growth_->engine->renderWindow(request.lights, window);
    } else if (request.progressive && !current->playsCompact()) {
        // With a current compact part every frame is final at once: one pass.
        ProgressiveOptions po;
        po.seed = request.seed;
        po.budgetSeconds = 1e-3 * request.budgetMs;
        out.frame = current->renderProgressive(
            request.lights, po, [&](const Frame& frame, const ProgressivePass& pass) {
                if (cancel && cancel->load()) return false;
                if (!onPass || pass.final) return true;  // the final pass is returned
                Rendered r;
                r.mode = request.mode;
                r.frame.progress = pass;
                r.frame.coverage = frame.coverage;
                r.frame.timing = frame.timing;
                compose(frame, r);
                return onPass(r) && !(cancel && cancel->load());
            });
    } else {
        out.frame = current->render(request.lights);
    }
    if (request.mode != FrameRequest::Mode::View && !(cancel && cancel->load()) &&
        (out.frame.progress.final || online))
        estimateLiveError(request, *current, out);
    compose(out.frame, out);
    return out;
}

void ViewServer::estimateLiveError(const FrameRequest& request, const CachePlayer& player,
                                   Rendered& out) {
    // A progressive frame's last pass carries no weights: the full combine's again.
    const std::vector<float> weights =
        out.frame.weights.empty() ? player.weights(request.lights) : out.frame.weights;
    out.error = estimateRelativeError(player, weights, out.frame.indirect);
    if (!growth_->engine) return;
    std::lock_guard<std::mutex> lock(growth_->mutex);
    Growth::Live& l = growth_->live;
    if (l.mode != request.mode || l.positions != positionsOf(request.lights)) return;
    if (std::isfinite(out.error)) l.error = out.error;
    out.converging = growth_->improving(options_);
}

int ViewServer::bind() {
    Http& h = *http_;
    GuardedHttpServer& s = h.server;
    // Deadlines, sizes and the connection cap are the front's (http_front.h).

    // Errors as JSON, whatever produced them (unknown path, body too large).
    // Neither handler may throw: nothing above them would catch it.
    s.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
        if (!res.body.empty()) return;
        try {
            std::string message;
            if (res.status == 404)
                message = "no such resource: " + req.method + " " + parse::quoted(req.path);
            else if (res.status == 413)
                message = "request body too large";
            else
                message = "HTTP error " + std::to_string(res.status);
            sendError(res, res.status, message);
        } catch (...) {
            res.set_content("{\"error\":\"internal error\"}", "application/json");
        }
    });
    s.set_exception_handler(
        [](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
            try {
                try {
                    std::rethrow_exception(ep);
                } catch (const RequestError& e) {
                    sendError(res, e.status, e.message);
                } catch (const std::exception& e) {
                    // A frame the player refuses (a non-finite pixel) or a failed
                    // export: the server's fault or the cache's, not the request's.
                    log::warn(parse::validUtf8(fmt::format("relume-view: {} {}: {}", req.method,
                                                           parse::quoted(req.path), e.what())));
                    sendError(res, 500, e.what());
                } catch (...) {
                    sendError(res, 500, "unknown error");
                }
            } catch (...) {  // the last resort: out of memory while answering
                res.status = 500;
                res.set_content("{\"error\":\"internal error\"}", "application/json");
            }
        });

    // The page.
    auto serveFile = [](const std::string& name, httplib::Response& res) {
        for (unsigned i = 0; i < view::kEmbeddedFileCount; ++i)
            if (name == view::kEmbeddedFiles[i].name) {
                res.set_content(reinterpret_cast<const char*>(view::kEmbeddedFiles[i].bytes),
                                view::kEmbeddedFiles[i].size, contentType(name).c_str());
                res.set_header("Cache-Control", "no-cache");
                return true;
            }
        return false;
    };
    s.Get("/", [serveFile](const httplib::Request&, httplib::Response& res) {
        serveFile("index.html", res);
    });
    s.Get(R"(/([A-Za-z0-9_-]+\.(html|js|css|svg)))",
          [serveFile](const httplib::Request& req, httplib::Response& res) {
              if (!serveFile(req.matches[1], res))
                  sendError(res, 404, "no such resource: GET " + req.path);
          });

    // The API. Methods other than the route's get 405.
    const std::map<std::string, std::string> routes = {
        {"/api/info", "GET"},  {"/api/frame", "POST"}, {"/api/passes", "POST"},
        {"/api/pick", "POST"}, {"/api/grow", "POST"},  {"/api/export", "POST"},
        {"/api/stream", "GET"}};
    for (const auto& [path, method] : routes) {
        auto wrong = [method = method](const httplib::Request& req, httplib::Response& res) {
            res.set_header("Allow", method);
            sendError(res, 405,
                      req.method + " " + req.path + ": method not allowed (use " + method + ")");
        };
        if (method != "GET") s.Get(path, wrong);
        if (method != "POST") s.Post(path, wrong);
        s.Put(path, wrong);
        s.Delete(path, wrong);
        s.Patch(path, wrong);
    }

    // The frame stream: a GET with "Upgrade: websocket" never reaches httplib
    // (the front hands its socket to the hub); a plain GET learns why.
    StreamLimits streamLimits;
    streamLimits.maxSessions = std::max<size_t>(1, options_.maxStreams);
    streamLimits.maxMessageBytes = std::min<size_t>(options_.maxBodyBytes, 64 * 1024);
    streamLimits.handshakeSeconds = options_.headerSeconds;
    streamLimits.stillSeconds = options_.streamStillSeconds;
    StreamHandlers handlers;
    handlers.parse = [this](const std::string& text) { return parseStreamState(text); };
    handlers.render = [this](const StreamState& state, uint64_t frameNumber, bool refine,
                             const std::function<bool(StreamPass &&)>& emit) {
        renderStreamPasses(state, frameNumber, refine, emit);
    };
    h.stream = std::make_unique<FrameStreamHub>(streamLimits, std::move(handlers));
    s.setUpgradeHandler("/api/stream", [hub = h.stream.get()](int fd, const std::string& request,
                                                              std::string& message) {
        return hub->adopt(fd, request, message);
    });
    s.Get("/api/stream", [](const httplib::Request&, httplib::Response& res) {
        res.set_header("Upgrade", "websocket");
        sendError(res, 426, "GET /api/stream: a WebSocket upgrade is expected (docs/view.md)");
    });

    s.Get("/api/info",
          [this](const httplib::Request&, httplib::Response& res) { sendJson(res, 200, info()); });

    // The cancellation flag of a frame request: set when a newer request of
    // the same session arrives.
    struct Ticket {
        std::string session;
        uint64_t id = 0;
    };
    auto takeTicket = [this](const FrameRequest& request) {
        Ticket t;
        t.id = ++http_->frameRequests;
        t.session = request.session;
        if (!t.session.empty()) {
            std::lock_guard<std::mutex> lock(http_->sessionMutex);
            http_->latestOfSession[t.session] = t.id;
            // Bounded: a client that invents sessions cannot grow the map forever.
            if (http_->latestOfSession.size() > 4096) http_->latestOfSession.clear();
        }
        return t;
    };
    auto superseded = [this](const Ticket& t) {
        if (t.session.empty()) return false;
        std::lock_guard<std::mutex> lock(http_->sessionMutex);
        auto it = http_->latestOfSession.find(t.session);
        return it != http_->latestOfSession.end() && it->second != t.id;
    };
    auto frameHeaders = [](httplib::Response& res, const Rendered& r) {
        const Frame& f = r.frame;
        std::string coverage;
        double worst = 1.0;
        for (size_t i = 0; i < f.coverage.size(); ++i) {
            coverage += fmt::format("{}{:.6f}", i ? "," : "", f.coverage[i]);
            worst = std::min(worst, f.coverage[i]);
        }
        res.set_header("X-Relume-Frame-Ms", fmt::format("{:.3f}", 1e3 * r.seconds));
        res.set_header("X-Relume-Coverage", coverage);
        res.set_header("X-Relume-Coverage-Min", fmt::format("{:.6f}", worst));
        res.set_header("X-Relume-Weight-Fraction",
                       fmt::format("{:.6f}", f.progress.weightFraction));
        res.set_header("X-Relume-Pass", std::to_string(f.progress.index));
        res.set_header("X-Relume-Final", f.progress.final ? "1" : "0");
        res.set_header("X-Relume-Compact", f.timing.compact ? "1" : "0");
        res.set_header("X-Relume-Mode", modeName(r.mode));
        res.set_header("X-Relume-Trees", std::to_string(f.progress.treesWeighted));
        res.set_header("X-Relume-Error",
                       std::isfinite(r.error) ? fmt::format("{:.6g}", r.error) : "unknown");
        res.set_header("X-Relume-Converging", r.converging ? "1" : "0");
        res.set_header("Access-Control-Expose-Headers",
                       "X-Relume-Frame-Ms, X-Relume-Coverage, X-Relume-Coverage-Min, "
                       "X-Relume-Weight-Fraction, X-Relume-Pass, X-Relume-Final, X-Relume-Compact, "
                       "X-Relume-Mode, X-Relume-Trees, X-Relume-Error, X-Relume-Converging");
    };

    // --grow: a light covered under the growth's coverage asks for trees from where it is.
    auto growWherePoor = [this](const FrameRequest& request, const Frame& frame) {
        if (!growth_->engine || request.mode != FrameRequest::Mode::Grow) return;
        std::vector<glm::vec3> poor;
        std::unique_lock<std::mutex> keys(keysMutex_);
        const std::vector<PunctualLight> poorly =
            growth_->policy->poorlyCovered(*player(), request.lights, frame.coverage);
        keys.unlock();
        for (const PunctualLight& key : poorly) poor.push_back(key.positionWorld);
        if (!poor.empty()) requestGrowth(poor);
    };

    s.Post("/api/frame", [=](const httplib::Request& req, httplib::Response& res) {
        FrameRequest request = parseFrameRequest(req.body);
        takeTicket(request);  // a newer frame of the session stops older passes
        noteLiveRequest(request);
        Rendered r = render(request);
        growWherePoor(request, r.frame);
        frameHeaders(res, r);
        std::vector<unsigned char> png = encodePngPreview(r.image, request.exposure);
        res.set_content(reinterpret_cast<const char*>(png.data()), png.size(), "image/png");
    });

    // Every pass as a record: u32 length + JSON (the pass), u32 length + PNG.
    s.Post("/api/passes", [=](const httplib::Request& req, httplib::Response& res) {
        FrameRequest request = parseFrameRequest(req.body);
        request.progressive = true;
        auto ticket = std::make_shared<Ticket>(takeTicket(request));
        noteLiveRequest(request);
        res.set_header("Cache-Control", "no-store");
        res.set_chunked_content_provider(
            "application/x-relume-passes", [=](size_t, httplib::DataSink& sink) {
                std::atomic<bool> cancel{false};
                auto record = [&](const Rendered& r) {
                    const Frame& f = r.frame;
                    json meta = {{"pass", f.progress.index},
                                 {"final", f.progress.final},
                                 {"ms", 1e3 * r.seconds},
                                 {"weightFraction", f.progress.weightFraction},
                                 {"treesRead", f.progress.treesRead},
                                 {"treesWeighted", f.progress.treesWeighted},
                                 {"coverage", f.coverage},
                                 {"compact", f.timing.compact},
                                 {"mode", modeName(r.mode)},
                                 {"trees", f.progress.treesWeighted},
                                 {"error", std::isfinite(r.error) ? json(r.error) : json()},
                                 {"converging", r.converging}};
                    std::vector<unsigned char> png = encodePngPreview(r.image, request.exposure);
                    std::string bytes;
                    const std::string m = meta.dump();
                    appendU32(bytes, m.size());
                    bytes += m;
                    appendU32(bytes, png.size());
                    bytes.append(reinterpret_cast<const char*>(png.data()), png.size());
                    // A closed connection (the page moved the light) stops the passes.
                    if (!sink.is_writable() || !sink.write(bytes.data(), bytes.size()) ||
                        superseded(*ticket)) {
                        cancel = true;
                        return false;
                    }
                    return true;
                };
                try {
                    Rendered last = render(request, &cancel, record);
                    growWherePoor(request, last.frame);
                    if (!cancel) record(last);
                } catch (const std::exception& e) {
                    log::warn(parse::validUtf8(
                        fmt::format("relume-view: POST /api/passes: {}", e.what())));
                    return false;
                }
                sink.done();
                return true;
            });
    });

    // Growth on request: trees from these lights' positions (--grow).
    s.Post("/api/grow", [this](const httplib::Request& req, httplib::Response& res) {
        if (!options_.grow) throw RequestError(403, "growth is off: start relume-view with --grow");
        FrameRequest request = parseFrameRequest(req.body);
        std::vector<glm::vec3> at;
        for (const PunctualLight& l : request.lights) at.push_back(l.positionWorld);
        const size_t queued = requestGrowth(at);
        sendJson(res, 202, json{{"queued", queued}, {"grow", info()["grow"]}});
    });

    s.Post("/api/pick", [this](const httplib::Request& req, httplib::Response& res) {
        json body;
        try {
            body = json::parse(req.body);
        } catch (const json::exception& e) {
            throw RequestError(400, std::string("body: malformed JSON: ") + e.what());
        }
        if (!body.is_object()) throw RequestError(400, "body: expected a JSON object");
        for (const auto& item : body.items())
            if (item.key() != "x" && item.key() != "y" && item.key() != "camera")
                throw RequestError(400, "body: unknown field '" + parse::quoted(item.key()) + "'");
        const std::shared_ptr<CachePlayer> current = player();
        // Pixels of the frames this camera makes (a surface cache's view size).
        const int width = frameWidth(), height = frameHeight();
        const double x = numberField(body, "x", -1.0, 0.0, width);
        const double y = numberField(body, "y", -1.0, 0.0, height);
        if (!body.contains("x") || !body.contains("y"))
            throw RequestError(400, "x, y: the pixel position is required");
        const std::optional<Camera> asked = parseCameraField(body);
        const Camera cam = asked ? *asked : current->camera();
        const glm::vec3 dir =
            cam.rayDirection(static_cast<float>(x), static_cast<float>(y), width, height);
        const Hit hit = current->tracer().intersect(cam.eyeWorld, dir);
        if (!hit.found) {
            sendJson(res, 200, json{{"hit", false}});
            return;
        }
        // The normal on the camera's side of the surface.
        glm::vec3 n = hit.geometricNormal;
        if (glm::dot(n, dir) > 0.0f) n = -n;
        sendJson(res, 200,
                 json{{"hit", true},
                      {"pos", vec3Json(cam.eyeWorld + hit.t * dir)},
                      {"normal", vec3Json(n)},
                      {"distance", hit.t}});
    });

    s.Post("/api/export", [=](const httplib::Request& req, httplib::Response& res) {
        if (options_.exportDir.empty())
            throw RequestError(403, "export is off: start relume-view with --export-dir DIR");
        FrameRequest request = parseFrameRequest(req.body);
        request.progressive = false;  // the exact (or compact) frame, never an estimate
        using Export = FrameRequest::Export;
        // The bytes and header of what is asked for, and the file's extension.
        std::vector<ExrLayer> layers;
        std::map<std::string, std::string> attributes;
        FrameImages images;
        SurfaceFrames::LitAtlas atlas;
        std::string glb;
        Rendered r;
        std::string stem = "view", extension = ".exr";
        if (request.exportWhat == Export::Frame) {
            r = render(request);
            attributes = frameAttributes("relume-view", cacheDir_, request.lights);
            attributes["relume:compact"] = r.frame.timing.compact ? "1" : "0";
            if (request.camera) attributes["relume:camera"] = request.cameraSpec;
            images = frameImages(std::move(r.frame));
            layers = frameLayers(images);
        } else {
            const Stopwatch t;
            {
                const std::unique_lock<std::mutex> lock = lockFrame();
                atlas = surface_->litAtlas(request.lights);
            }
            if (request.exportWhat == Export::Lightmaps) {
                stem = "view_lightmap";
                attributes = lightmapAttributes("relume-view", cacheDir_, request.lights);
                layers = lightmapLayers(atlas);
            } else {
                stem = "view_lit";
                extension = ".glb";
                glb = litAtlasGlb(*player(), atlas, request.exposure, "relume-view");
            }
            r.seconds = t.seconds();
            r.frame.progress.final = true;
        }
        auto writeInto = [&](TemporaryFile& file) {
            if (extension == ".glb") {
                file.write(glb.data(), glb.size());
                return;
            }
            writeExrInto(file, layers, attributes);
        };
        namespace fs = std::filesystem;
        std::string file;
        if (request.name.empty()) {
            // STEM_NNNN.EXT, the first free number: never over an earlier
            // session's export (the commit checks and renames atomically).
            TemporaryFile tmp(
                (fs::path(options_.exportDir) / (stem + "_export" + extension)).string());
            writeInto(tmp);
            for (int tries = 0;; ++tries) {
                if (tries == 10000)
                    throw std::runtime_error(options_.exportDir + ": no free " + stem + "_NNNN" +
                                             extension + " name after 10000 tries");
                file = fmt::format("{}_{:04d}{}", stem, ++http_->exports, extension);
                if (tmp.commitNoReplace((fs::path(options_.exportDir) / file).string())) break;
            }
        } else {
            // A name the client chose replaces its own earlier export of that name.
            const std::string& name = request.name;
            file = name.size() > extension.size() && name.compare(name.size() - extension.size(),
                                                                  extension.size(), extension) == 0
                       ? name
                       : name + extension;
            TemporaryFile tmp((fs::path(options_.exportDir) / file).string());
            writeInto(tmp);
            tmp.commit();
        }
        frameHeaders(res, r);
        sendJson(res, 200, json{{"file", file}, {"ms", 1e3 * r.seconds}});
    });

    int port = 0;
    if (options_.port == 0) {
        port = s.bind_to_any_port(options_.bindAddress);
        if (port < 0) port = 0;
    } else if (s.bind_to_port(options_.bindAddress, options_.port)) {
        port = options_.port;
    }
    if (port <= 0)
        throw std::runtime_error(
            fmt::format("cannot listen on {}:{} (in use, or not an address "
                        "of this machine)",
                        options_.bindAddress, options_.port));
    s.widenBacklog();
    h.bound = true;
    return port;
}

void ViewServer::serve() {
    if (!http_->bound) throw std::logic_error("ViewServer::serve before bind");
    http_->serving = true;
    if (!http_->stopping) http_->server.serve();
    if (http_->stream) http_->stream->stop();
    http_->serving = false;
}

void ViewServer::stop() {
    if (!http_ || !http_->bound) return;
    http_->stopping = true;
    // Before serve() has started listening, httplib's stop() is a no-op: wait
    // for the listener (or for serve() never to run: it checks `stopping`).
    for (int i = 0; i < 200 && http_->serving && !http_->server.is_running(); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    http_->server.stop();
}

}  // namespace relume
