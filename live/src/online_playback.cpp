#include "relume/live/online_playback.h"

#include <algorithm>

#include <fmt/format.h>

#include "relume/core/log.h"
#include "relume/core/stopwatch.h"

namespace relume {

OnlinePlayback::OnlinePlayback(const std::string& cacheDir, const PlayerOptions& playerOptions,
                               const GrowthOptions& growth, const LiveOptions& live, size_t window,
                               std::shared_ptr<CachePlayer>& player)
    : growth_(growth), player_(player), window_(window) {
    if (LiveEngine::finishInterruptedLayer(*player_, cacheDir, live)) {
        log::info(cacheDir + ": finished its interrupted layer");
        player_.reset();  // the old cache's memory before the new one's
        player_ = std::make_shared<CachePlayer>(cacheDir, playerOptions);
    }
    engine_ = std::make_unique<LiveEngine>(*player_, cacheDir, live);
}

Frame OnlinePlayback::renderWindow(const std::vector<PunctualLight>& lights) {
    // Each light's position is a key (the nearest within 1 % of the scene's
    // diagonal; else shot now), the window its last N.
    for (const PunctualLight& l : lights) {
        long k = CacheGrowth::keyNear(*player_, l.positionWorld);
        if (k < 0) {
            PunctualLight key;
            key.positionWorld = l.positionWorld;
            k = engine_->addKey(key, growth_.options().treesPerKey);
        }
        const auto key = static_cast<uint32_t>(k);
        windowKeys_.erase(std::remove(windowKeys_.begin(), windowKeys_.end(), key),
                          windowKeys_.end());
        windowKeys_.push_back(key);
        while (windowKeys_.size() > window_) windowKeys_.pop_front();
    }
    return engine_->renderWindow(lights,
                                 std::vector<uint32_t>(windowKeys_.begin(), windowKeys_.end()));
}

Frame OnlinePlayback::render(size_t f, const std::vector<PunctualLight>& lights) {
    if (window_ > 0) return renderWindow(lights);
    Frame frame = player_->render(lights);
    // Where this frame's lights are poorly covered, shoot trees from them,
    // then render it again with them.
    const std::vector<PunctualLight> poor = growth_.poorlyCovered(*player_, lights, frame.coverage);
    if (poor.empty()) return frame;
    const Stopwatch growing;
    const double before = frame.coverage[0];
    const uint32_t trees = growth_.options().treesPerKey;
    for (const PunctualLight& key : poor) engine_->addKey(key, trees);
    frame = player_->render(lights);
    log::info(
        fmt::format("frame {}: grew the cache by {} trees at {} position(s) in {:.2f} s "
                    "(coverage of light 1: {:.1f} % before, {:.1f} % now; {} trees in all)",
                    f, trees * poor.size(), poor.size(), growing.seconds(), 100.0 * before,
                    100.0 * frame.coverage[0], player_->treeCount()));
    return frame;
}

}  // namespace relume
