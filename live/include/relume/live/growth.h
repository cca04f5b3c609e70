// Growing a cache while it plays (the paper's online mode), for relume-player
// --online and relume-view --grow: which lights need trees (a coverage
// threshold, the near-key test), the growth flags, and the interrupted layer
// a killed session leaves. The growth itself is the live engine's
// (live_engine.h): in this process, behind the frames.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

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
    uint32_t treesPerKey = 32;  // trees shot per grown position
    int threads = 0;            // shooting and gathering threads (0: all cores)
};

// The growth flags both programs take, one set of names: the mode, --online
// or --grow (the program declares `modeFlag` itself; declareGrowthFlags adds
// the other as its alias), --grow-coverage C, --grow-trees N and
// --grow-threads T (its default as `threadsDefault` says), with
// --online-coverage and --online-trees as aliases of the first two.
// growthAsked says whether the mode was given; growthOptionsFromArgs reads the
// rest, throwing UsageError("FLAG: only applies with MODE") for a flag given
// without `enabled`, and for an alias given beside its name.
void declareGrowthFlags(cli::Args& args, const std::string& modeFlag,
                        const std::string& threadsDefault);
bool growthAsked(const cli::Args& args);
GrowthOptions growthOptionsFromArgs(const cli::Args& args, bool enabled,
                                    const std::string& modeFlag);

class CacheGrowth {
  public:
    explicit CacheGrowth(GrowthOptions options) : options_(options) {}
    const GrowthOptions& options() const { return options_; }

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

  private:
    GrowthOptions options_;
};

}  // namespace relume
