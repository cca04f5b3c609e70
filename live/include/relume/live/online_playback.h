// relume-player --online's frames (the paper's online mode), through the live
// engine: a frame whose light is poorly covered grows the player there (trees
// shot and gathered in this process, written to the cache behind the frames)
// and is rendered again; with a window, every frame's light position is a key
// (shot when new) and the frame weights only the last N positions' keys.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "relume/live/growth.h"
#include "relume/live/live_engine.h"
#include "relume/player/player.h"

namespace relume {

class OnlinePlayback {
  public:
    // Plays and grows `player`'s cache at `cacheDir`. Finishes the cache's
    // interrupted layer first, if it has one (then opens `player` again with
    // `playerOptions`, logging that it does). `window` 0: growth by coverage,
    // else the sliding window of that many positions. `player` must outlive this.
    OnlinePlayback(const std::string& cacheDir, const PlayerOptions& playerOptions,
                   const GrowthOptions& growth, const LiveOptions& live, size_t window,
                   std::shared_ptr<CachePlayer>& player);

    // Frame `f` (1-based, for messages) of `lights`.
    Frame render(size_t f, const std::vector<PunctualLight>& lights);
    LiveEngine& engine() { return *engine_; }

  private:
    Frame renderWindow(const std::vector<PunctualLight>& lights);
    CacheGrowth growth_;
    std::shared_ptr<CachePlayer>& player_;
    std::unique_ptr<LiveEngine> engine_;
    size_t window_;
    std::deque<uint32_t> windowKeys_;  // the last N positions' keys, oldest first
};

}  // namespace relume
