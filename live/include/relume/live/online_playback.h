// relume-player --online's frames (the paper's online mode): a frame whose
// light is poorly covered grows the cache there and is rendered again from
// the grown cache; with a window, every frame's light position is a key (shot
// when new) and the frame weights only the last N positions' keys.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <vector>

#include "relume/live/growth.h"
#include "relume/player/player.h"

namespace relume {

class OnlinePlayback {
  public:
    // Plays `player` (replaced by the grown cache's player after each
    // growth) and grows it with `growth`; `window` 0: growth by coverage,
    // else the sliding window of that many positions. Both must outlive this.
    OnlinePlayback(CacheGrowth& growth, std::shared_ptr<CachePlayer>& player, size_t window);

    // Finishes the cache's interrupted layer, if it has one (an append of
    // other keys is refused until then), logging that it does.
    void finishInterruptedLayer();

    // Frame `f` (1-based, for messages) of `lights`. Throws FileError(cache,
    // "--online" or "--window", ...) when growth fails.
    Frame render(size_t f, const std::vector<PunctualLight>& lights);

  private:
    void appendAndReopen(const std::vector<PunctualLight>& keys, uint32_t treesPerKey);
    Frame renderWindow(const std::vector<PunctualLight>& lights);
    CacheGrowth& growth_;
    std::shared_ptr<CachePlayer>& player_;
    size_t window_;
    std::deque<uint32_t> windowKeys_;  // the last N positions' keys, oldest first
};

}  // namespace relume
