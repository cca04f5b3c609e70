// Growing a cache while it plays (the paper's online mode), for relume-player
// --online and relume-view --grow: which lights need trees, finishing an
// interrupted layer, the append itself (relume-precompute --append run as a
// child process: the playback rooms never link the bake) and reopening the
// grown cache. One growth at a time per CacheGrowth.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <sys/types.h>

#include "relume/player/player.h"
#include "relume/scene/light.h"

namespace relume {

namespace cli {
class Args;
}

struct GrowthOptions {
    // A light covered under this fraction (of its light's power, [0, 1]) grows
    // trees from its position.
    double coverage = 0.99;
    uint32_t treesPerKey = 32;   // trees shot per grown position
    int threads = 0;             // the precompute's threads (0: all cores)
    std::string precomputePath;  // empty: relume-precompute beside this program
};

// The growth flags both programs take, one set of names: the mode, --online
// or --grow (the program declares `modeFlag` itself; declareGrowthFlags adds
// the other as its alias), --grow-coverage C, --grow-trees N, --grow-threads T
// (its default as `threadsDefault` says) and --precompute PATH, with
// --online-coverage and --online-trees as aliases of the first two.
// growthAsked says whether the mode was given; growthOptionsFromArgs reads the
// rest, throwing UsageError("FLAG: only applies with MODE") for a flag given
// without `enabled`, and for an alias given beside its name.
void declareGrowthFlags(cli::Args& args, const std::string& modeFlag, const std::string& program,
                        const std::string& threadsDefault);
bool growthAsked(const cli::Args& args);
GrowthOptions growthOptionsFromArgs(const cli::Args& args, bool enabled,
                                    const std::string& modeFlag);

class CacheGrowth {
  public:
    // Grows the cache at `cacheDir`, reopened with `playerOptions`. Throws
    // FileError(PATH, `flag`, ...) when the precompute to run is not an
    // executable. Work files go into <temp>/<program>-<pid>, made at the first
    // append and removed by the destructor.
    CacheGrowth(std::string cacheDir, PlayerOptions playerOptions, GrowthOptions options,
                const std::string& program, const std::string& flag);
    ~CacheGrowth();
    CacheGrowth(const CacheGrowth&) = delete;
    CacheGrowth& operator=(const CacheGrowth&) = delete;

    const GrowthOptions& options() const { return options_; }
    const std::string& cacheDir() const { return cacheDir_; }

    // A position within 1 % of the scene's diagonal of a key is that key: the
    // distance (world units), and the nearest key within it (-1 when none).
    static float nearKeyDistance(const CachePlayer& player);
    static long keyNear(const CachePlayer& player, const glm::vec3& positionWorld);

    // The keys to shoot for a frame of `lights` rendered with `coverage` (one
    // per light): a key light at each light's position whose coverage is under
    // options().coverage and that no key is near (more trees at a key would
    // not raise its coverage).
    std::vector<PunctualLight> poorlyCovered(const CachePlayer& player,
                                             const std::vector<PunctualLight>& lights,
                                             const std::vector<double>& coverage) const;

    // The keys of the cache's last layer when it is an incomplete append (an
    // interrupted growth), which must be finished before any other append;
    // empty when the cache is complete. `treesPerKey` gets their n_k.
    static std::vector<PunctualLight> interruptedLayer(const CachePlayer& player,
                                                       uint32_t* treesPerKey);

    // Appends `keys` with `treesPerKey` trees each to `player`'s cache
    // (relume-precompute SCENE -o CACHE --keys-json FILE --append, with the
    // cache's albedo override), waiting for it. Returns "" on success, else
    // the last line the precompute printed (or why it could not run).
    // Thread-safe against stop(); appends themselves run one at a time.
    std::string append(const CachePlayer& player, const std::vector<PunctualLight>& keys,
                       uint32_t treesPerKey);
    // The grown cache, opened again (CachePlayer's errors).
    std::shared_ptr<CachePlayer> reopen() const;

    // Stops a running append (SIGTERM: it drops its uncommitted segment, the
    // cache keeps its last committed state) and refuses later ones. Any thread.
    void stop();
    bool stopping() const;

  private:
    std::string cacheDir_;
    PlayerOptions playerOptions_;
    GrowthOptions options_;
    std::string workDir_;
    std::mutex appendMutex_;    // one append at a time
    mutable std::mutex mutex_;  // guards child_, stopping_
    pid_t child_ = 0;
    bool stopping_ = false;
    uint64_t appends_ = 0;
};

}  // namespace relume
