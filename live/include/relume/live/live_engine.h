// The live engine: the paper's online mode (its section 3) in one process.
// It holds what shooting and gathering need (the BVH, the G-buffer, the
// compensation chains; relume::transport) beside a CachePlayer, and per new
// key: shoots its trees from the light's position with the stream of its
// global key index (so a session's trees are those of one build of all its
// keys), computes their D over every key and the grown D of every other
// tree, gathers their images tile by tile (with the cache's discontinuity
// buffer: with n × n interleaving a tree costs 1/n² of the shadow rays) and
// adds them to the player in memory. Nothing waits for a process, a file or
// an fsync: with a cache, the new trees go to disk behind the frames
// (write_behind.h).
//
// The sliding window (renderWindow) keeps every (tree, key) term of the
// window's D, each traced once: a key entering the window traces its terms
// for the window's trees and its trees' terms for the window's keys; a key
// leaving drops its terms. Each frame's D_w(s) = Σ_{k ∈ window} n_k pl_k g_k(s)
// is then summed from the kept terms in the window's order, which is
// CachePlayer::renderWindow's sum, bit for bit.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "relume/estimator/build_settings.h"
#include "relume/live/write_behind.h"
#include "relume/player/player.h"

namespace relume {

struct GatherInputs;

struct LiveOptions {
    int threads = 0;  // shooting and gathering threads (0: all cores)
    // Write new trees to the cache behind the frames; false: memory only.
    bool writeBehind = true;
    WriteBehindOptions write;             // settingsJson and seed are the engine's
    std::string program = "relume-live";  // recorded as the layers' program
    // The most memory every tile's light-independent gather setup may take
    // (transport.h, prepareTiles); above it each tree prepares its tiles again.
    size_t preparedTileBytes = size_t{512} << 20;
};

// The cost of one key's trees (seconds) and their rays.
struct ShootTiming {
    double shoot = 0, denominators = 0, gather = 0;
    uint64_t rays = 0;
};

// A key's trees, shot and gathered, ready to join the player (LiveEngine::add).
struct PreparedKey {
    Key key;
    uint32_t keyIndex = 0, firstTree = 0;
    TreesInMemory trees;
    ShootTiming timing;
};

// The cost of one window frame's D (seconds) and its rays.
struct WindowTiming {
    double terms = 0, sum = 0;
    uint64_t rays = 0;
};

class LiveEngine {
  public:
    // Prepares shooting and gathering for `player`'s cache (its scene,
    // camera and build parameters; the BVH and G-buffer, traced again: the
    // same as the cache's). With options.writeBehind, opens `cacheDir` for
    // writing (CacheWriter's lock: one writer per cache; its errors); the cache
    // must then be complete (finishInterruptedLayer first). `player` must
    // outlive the engine, and is grown by it.
    LiveEngine(CachePlayer& player, std::string cacheDir, LiveOptions options);
    // Writes what is queued, then returns.
    ~LiveEngine();
    LiveEngine(const LiveEngine&) = delete;
    LiveEngine& operator=(const LiveEngine&) = delete;

    CachePlayer& player() { return player_; }
    const BuildSettings& settings() const { return settings_; }

    // Shoots `trees` trees from a key at `light` (its position, cone and
    // intensity; the colour is the key's own), their D and the grown D of every
    // tree, and their images. Reads the player but leaves it unchanged: may
    // run on another thread while frames render. One at a time, and each
    // must be added before the next is shot (the key's index is the next).
    PreparedKey shoot(const PunctualLight& light, uint32_t trees);
    // Adds a shot key to the player and queues it for the cache; returns its
    // key index. The trees committed to the cache since the last call are
    // then played from its files and freed from memory (CachePlayer::
    // adoptReader: the player's reader is replaced). Not concurrently with a
    // frame of the player, nor with any use of player().reader().
    uint32_t add(PreparedKey prepared);
    uint32_t addKey(const PunctualLight& light, uint32_t trees) { return add(shoot(light, trees)); }

    // The sliding window: only the trees of `windowKeys` (key indices; a
    // repeated one counts once), with the balance heuristic over those keys.
    // Equal to player().renderWindow(lights, windowKeys). Not concurrently with add().
    Frame renderWindow(const std::vector<PunctualLight>& lights,
                       const std::vector<uint32_t>& windowKeys, WindowTiming* timing = nullptr);

    // Stops a running shoot() at its next tile (it throws LiveEngine::Stopped)
    // and refuses later ones. Any thread.
    void stop() { stopping_ = true; }
    struct Stopped : std::runtime_error {
        Stopped() : std::runtime_error("the live engine was stopped") {}
    };

    // The writer's state (empty status without write-behind).
    WriteBehindStatus writeStatus() const;
    // Waits until every queued tree is on disk.
    void flush();

    // Finishes `player`'s cache's last layer when it is an interrupted append
    // (a live session or an append killed mid-layer): shoots its keys' trees
    // again (the same streams) and writes the tiles it lacks. Returns false
    // when there was nothing to finish; true when it finished it, after which
    // the player must be opened again to play it. Throws FileError when the
    // cache's first build is what is incomplete (relume-precompute's to resume).
    static bool finishInterruptedLayer(const CachePlayer& player, const std::string& cacheDir,
                                       const LiveOptions& options);

    // The trees the writer has committed play from the cache's files from
    // here on, their memory freed (CachePlayer::adoptReader; add() does it
    // too). The same constraints as add().
    void adoptCommitted();

  private:
    struct Window;
    CachePlayer& player_;
    std::string cacheDir_;
    LiveOptions options_;
    BuildSettings settings_;
    std::unique_ptr<GatherInputs> gather_;
    std::unique_ptr<WriteBehind> writer_;
    std::unique_ptr<Window> window_;
    std::mutex shootMutex_;  // one shoot at a time
    std::atomic<bool> stopping_{false};
};

}  // namespace relume
