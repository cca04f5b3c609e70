#include "relume/live/error_estimate.h"

#include <cmath>
#include <limits>

#include "relume/player/player.h"

namespace relume {

std::vector<float> halfDifferenceWeights(const std::vector<float>& w, size_t* weighted) {
    std::vector<float> d(w.size(), 0.0f);
    size_t n = 0;
    for (size_t i = 0; i + 2 < w.size(); i += 3) {
        if (w[i] == 0.0f && w[i + 1] == 0.0f && w[i + 2] == 0.0f) continue;
        const float sign = n++ % 2 == 0 ? 2.0f : -2.0f;
        for (size_t c = 0; c < 3; ++c) d[i + c] = sign * w[i + c];
    }
    if (weighted) *weighted = n;
    return d;
}

double relativeErrorFromHalves(const ImageRGB& difference, const ImageRGB& frame) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (difference.pixels.size() != frame.pixels.size()) return nan;
    double dd = 0.0, ff = 0.0;
    for (size_t i = 0; i < frame.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            const double d = difference.pixels[i][c], f = frame.pixels[i][c];
            dd += d * d;
            ff += f * f;
        }
    return ff > 0.0 ? std::sqrt(dd) / (2.0 * std::sqrt(ff)) : nan;
}

double estimateRelativeError(const std::vector<float>& weightsRgb, const ImageRGB& indirect,
                             const std::function<ImageRGB(const std::vector<float>&)>& combine) {
    size_t weighted = 0;
    const std::vector<float> d = halfDifferenceWeights(weightsRgb, &weighted);
    if (weighted < 2) return std::numeric_limits<double>::quiet_NaN();
    return relativeErrorFromHalves(combine(d), indirect);
}

double estimateRelativeError(const CachePlayer& player, const std::vector<float>& weightsRgb,
                             const ImageRGB& indirect) {
    return estimateRelativeError(weightsRgb, indirect,
                                 [&](const std::vector<float>& w) { return player.combine(w); });
}

}  // namespace relume
