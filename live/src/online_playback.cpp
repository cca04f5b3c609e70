#include "relume/live/online_playback.h"

#include <algorithm>

#include <fmt/format.h>

#include "relume/cache_format/reader.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/core/stopwatch.h"

namespace relume {

OnlinePlayback::OnlinePlayback(CacheGrowth& growth, std::shared_ptr<CachePlayer>& player,
                               size_t window)
    : growth_(growth), player_(player), window_(window) {}

void OnlinePlayback::appendAndReopen(const std::vector<PunctualLight>& keys, uint32_t treesPerKey) {
    const std::string error = growth_.append(*player_, keys, treesPerKey);
    if (!error.empty()) throw FileError(growth_.cacheDir(), "--online", error);
    player_.reset();  // the old cache's memory before the new one's
    player_ = growth_.reopen();
}

void OnlinePlayback::finishInterruptedLayer() {
    uint32_t n = 0;
    const std::vector<PunctualLight> unfinished = CacheGrowth::interruptedLayer(*player_, &n);
    if (unfinished.empty()) return;
    log::info(growth_.cacheDir() + ": finishing its interrupted layer first");
    appendAndReopen(unfinished, n);
}

Frame OnlinePlayback::renderWindow(const std::vector<PunctualLight>& lights) {
    // Each light's position is a key (the nearest within 1 % of the scene's
    // diagonal; else shot now), the window its last N.
    std::vector<PunctualLight> missing;
    for (const PunctualLight& l : lights)
        if (CacheGrowth::keyNear(*player_, l.positionWorld) < 0) {
            PunctualLight key;
            key.positionWorld = l.positionWorld;
            missing.push_back(key);
        }
    if (!missing.empty()) appendAndReopen(missing, growth_.options().treesPerKey);
    for (const PunctualLight& l : lights) {
        const long k = CacheGrowth::keyNear(*player_, l.positionWorld);
        if (k < 0)
            throw FileError(growth_.cacheDir(), "--window",
                            "no key at the frame's light after growing the cache");
        const auto key = static_cast<uint32_t>(k);
        windowKeys_.erase(std::remove(windowKeys_.begin(), windowKeys_.end(), key),
                          windowKeys_.end());
        windowKeys_.push_back(key);
        while (windowKeys_.size() > window_) windowKeys_.pop_front();
    }
    return player_->renderWindow(lights,
                                 std::vector<uint32_t>(windowKeys_.begin(), windowKeys_.end()));
}

Frame OnlinePlayback::render(size_t f, const std::vector<PunctualLight>& lights) {
    if (window_ > 0) return renderWindow(lights);
    Frame frame = player_->render(lights);
    // Where this frame's lights are poorly covered, shoot trees from them,
    // then render it again from the grown cache.
    const std::vector<PunctualLight> poor = growth_.poorlyCovered(*player_, lights, frame.coverage);
    if (poor.empty()) return frame;
    const Stopwatch growing;
    const double before = frame.coverage[0];
    const uint32_t trees = growth_.options().treesPerKey;
    appendAndReopen(poor, trees);
    frame = player_->render(lights);
    log::info(
        fmt::format("frame {}: grew the cache by {} trees at {} position(s) in {:.2f} s "
                    "(coverage of light 1: {:.1f} % before, {:.1f} % now; {} trees in all)",
                    f, trees * poor.size(), poor.size(), growing.seconds(), 100.0 * before,
                    100.0 * frame.coverage[0], player_->reader().trees().size()));
    return frame;
}

}  // namespace relume
