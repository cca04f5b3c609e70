// relume-bench-compact CACHE's measurements: the candidates for a compact
// playback representation (docs/benchmarks.md "Compact playback candidates"), measured
// on a real cache for random lights against the exact combine.
//
//  low rank   per tile, the (3·32² pixel-channels × n_t trees) matrix A_t of
//             the tile's tree images, factored by a randomised SVD (Halko,
//             Martinsson & Tropp 2011: range sketch with one power iteration,
//             Eigen's QR and SVD) as A_t ≈ U_t · (Σ V^T)_t; a frame's tile is
//             U_t · ((Σ V^T)_t · w_c) per channel c. Fixed ranks, and the
//             smallest rank per tile whose Frobenius residual is at most a
//             tolerance of ‖A_t‖_F.
//  clusters   trees grouped by first hit (sorted along a Morton curve of x1
//             with the normal's octant, m consecutive trees per group); a
//             group stores the sum of its images and plays with the mean of
//             its trees' weights: the fixed cut of a tree hierarchy.
//
// Error: RMSE of the indirect layer over all pixel channels against the exact
// combine, relative to the exact layer's mean, and the relative error of the
// mean itself; over --lights random point lights in the keys' bounding box.
// Sizes count half floats (2 bytes) for the factors and RGBE (4 bytes per
// pixel) for the group images, against the cache's RGBE bytes.
#pragma once

#include <string>
#include <vector>

namespace relume::bench_compact {

// What relume-bench-compact measures (its flags).
struct CandidateOptions {
    std::vector<double> ranks, tolerances, groups;  // fixed ranks, tolerances, trees per cluster
    int lights = 8;                                 // random test lights
    int threads = 0;                                // 0: all cores
};

// Plays the cache at `cachePath` exactly and with every candidate for
// options.lights random lights, and prints to stdout the cache's line, the
// SVD's time and one Markdown table row per candidate (size, frame time,
// errors). Not thread-safe (it prints); uses options.threads threads.
void measureCandidates(const std::string& cachePath, const CandidateOptions& options);

// "4,8,16": any number of comma-separated positive numbers (UsageError
// naming `option` otherwise).
std::vector<double> positiveList(const std::string& text, const std::string& option);

}  // namespace relume::bench_compact
