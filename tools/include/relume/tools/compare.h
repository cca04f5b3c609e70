// relume-compare: error metrics between two EXR images or two frame sequences.
//
// For images A (the one measured) and B (the reference), per layer, over every
// pixel p and channel c of N pixels:
//   RMSE          = sqrt( Σ_p Σ_c (A − B)² / (3N) )
//   relative MSE  = Σ_p Σ_c (A − B)² / (B² + ε) / (3N)       (ε = 1e-4 by default)
//   max error     = max_p,c |A − B|, with the pixel where it occurs
// For sequences A_f, B_f (frames f = 1..F present in both), the same per frame,
// their means, and the temporal flicker of A against B:
//   flicker = Σ_{f≥2} Σ_p Σ_c |e_f − e_{f−1}| / (3N (F − 1)),   e_f = A_f − B_f,
// the mean absolute frame-to-frame change of the error (0 for a constant
// error, however large). Sums are accumulated in double. Pure functions,
// thread-safe.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "relume/core/image.h"

namespace relume {

struct ImageMetrics {
    double rmse = 0, relativeMse = 0, maxError = 0;
    int maxX = 0, maxY = 0;  // pixel of the maximum error
    // Where the error sits: the share of the squared error (summed over the
    // channels per pixel) held by the worst 0.1 % and 1 % of the pixels
    // (at least one pixel each). 0 when A equals B. A spotty estimate
    // concentrates it; uniform noise gives little more than 0.001 and 0.01.
    double worstShare0p1 = 0, worstShare1 = 0;
    // Mean of A over mean of B (all channels); 0 when B's mean is 0.
    double meanRatio = 0;
};

inline constexpr double kRelativeMseEpsilon = 1e-4;

// Throws std::invalid_argument when the sizes differ (callers name the files).
ImageMetrics compareImages(const ImageRGB& a, const ImageRGB& b,
                           double epsilon = kRelativeMseEpsilon);

// The temporal flicker, one frame pair at a time (keeps only the previous
// frame's error): perFrame()[i] = Σ_p Σ_c |e_{i+2} − e_{i+1}| / (3N), the
// change into frame i + 2 (frames counted from 1), and mean() their mean, the
// flicker above (0 for fewer than 2 frames).
class FlickerAccumulator {
  public:
    // Adds the next frame of A and B. Throws std::invalid_argument when a and b
    // differ in size or the size differs from the earlier frames'.
    void add(const ImageRGB& a, const ImageRGB& b);
    const std::vector<double>& perFrame() const { return perFrame_; }
    double mean() const;
    size_t frames() const { return frames_; }

  private:
    std::vector<glm::vec3> previous_;
    std::vector<double> perFrame_;
    int width_ = 0, height_ = 0;
    size_t frames_ = 0;
};

struct FlickerSeries {
    std::vector<double> perFrame;  // F − 1 values: the change into frames 2..F
    double mean = 0;               // temporalFlicker(a, b)
};

// Flicker of the error sequence a[f] − b[f] (equal sizes, at least 2 frames;
// 0 for fewer), per frame and its mean. Throws std::invalid_argument on a size
// or count mismatch.
FlickerSeries flickerPerFrame(const std::vector<const ImageRGB*>& a,
                              const std::vector<const ImageRGB*>& b);
// flickerPerFrame(a, b).mean.
double temporalFlicker(const std::vector<const ImageRGB*>& a,
                       const std::vector<const ImageRGB*>& b);

// The frames of a printf-style pattern that exist on disk ("out/f_%04d.exr"),
// ascending, found by listing its directory. Throws UsageError when the
// pattern has no frame field, IoError when no file matches.
std::vector<int> framesOnDisk(const std::string& pattern);

// The command-line program relume-compare; returns the exit code.
int compareMain(int argc, const char* const* argv);

}  // namespace relume
