// The estimated error of a combined frame, from the frame itself: its trees
// split into two halves, each half's combine with doubled weights an
// estimate of the same frame, and their difference a measure of the noise.
//
// With F = Σ_s W(s) I_s over independent trees, A and B alternate trees
// (every other weighted tree, in tree order), F_A = 2 Σ_{s∈A} W(s) I_s and
// F_B = 2 Σ_{s∈B} W(s) I_s: F = (F_A + F_B) / 2, and for independent halves of
// equal variance Var(F) = Var(F_A − F_B) / 4. The relative RMS error of F is
// then estimated by ‖F_A − F_B‖ / (2 ‖F‖), the norms over every pixel and
// channel of the indirect layer. F_A − F_B = combine(2 (W_A − W_B)) by
// linearity: one combine with signed weights.
#pragma once

#include <functional>
#include <vector>

#include "relume/core/image.h"

namespace relume {

class CachePlayer;

// The signed weights 2 (W_A − W_B) of weightsRgb (RGB, interleaved, one
// triple per tree): the weighted trees (any channel non-zero) alternate
// between A (+2 W) and B (−2 W) in tree order; the others stay 0. Sets
// *weighted to the number of weighted trees when given.
std::vector<float> halfDifferenceWeights(const std::vector<float>& weightsRgb,
                                         size_t* weighted = nullptr);

// ‖difference‖ / (2 ‖frame‖) over every pixel and channel; NaN when the
// frame is black or the sizes differ.
double relativeErrorFromHalves(const ImageRGB& difference, const ImageRGB& frame);

// The estimated relative RMS error of the indirect layer `indirect`
// combined with weightsRgb: combine(halfDifferenceWeights(weightsRgb)) fed to
// relativeErrorFromHalves. NaN with fewer than two weighted trees (no
// halves to compare). `combine` is the frame's own (linear in the weights).
double estimateRelativeError(const std::vector<float>& weightsRgb, const ImageRGB& indirect,
                             const std::function<ImageRGB(const std::vector<float>&)>& combine);
// The same over `player`'s trees (CachePlayer::combine: the cost of one
// combine). Not concurrently with a growth of the player.
double estimateRelativeError(const CachePlayer& player, const std::vector<float>& weightsRgb,
                             const ImageRGB& indirect);

}  // namespace relume
