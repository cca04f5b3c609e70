// relume-compact: builds a cache's compact part (compact.rlc,
// docs/cache-format.md §10; docs/player.md, "Compact combine").
//
// Per tile t, A_t is the (3072 pixel-channels × n_t trees) matrix of the
// tile's tree images. A blocked randomised range finder (Halko, Martinsson &
// Tropp 2011, with the exact error indicator of Martinsson & Voronin 2016:
// ‖A − QQᵀA‖_F² = ‖A‖_F² − ‖QᵀA‖_F²) grows an orthonormal basis Q in blocks
// until it holds all but a fraction of ‖A_t‖_F²; the eigenproblem of the
// small (QᵀA)(QᵀA)ᵀ then gives A_t ≈ U diag(σ) Vᵀ truncated to the smallest
// rank that keeps ‖A_t − Â_t‖_F ≤ tolerance · ‖A_t‖_F. U and V are stored as
// binary16, and the residual is bounded again on the stored values (raising
// the rank where rounding pushed it over), so the bound holds for what the
// player reads. The products over a tile's rows are relume's own kernels
// (compact/src/compact_products.h); Eigen solves the small eigenproblems.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace relume {

class CachePlayer;

struct CompactBuildOptions {
    // Per tile: ‖A_t − Â_t‖_F ≤ tolerance · ‖A_t‖_F, in (0, 1).
    double tolerance = 0.01;
    // The most ranks a tile may use; 0: no cap (min(3072, trees in the tile)).
    // A capped tile may miss the tolerance: the report says how many did.
    uint32_t maxRank = 0;
    uint32_t blockSize = 16;  // columns added to the basis per step
    uint64_t seed = 1;        // the sketches' random numbers; same seed, same bytes
    // Key frames (evenly spaced over the keys) played both ways, exact and
    // compact, while building: their errors go into the header.
    uint32_t checkFrames = 4;
    bool syncToDisk = true;
    // Called after each tile with (tiles done, tiles); from worker threads.
    std::function<void(uint32_t, uint32_t)> progress;
};

struct CompactBuildReport {
    uint32_t tiles = 0;
    uint64_t rgbeBytes = 0;     // the chunks the factors replace
    uint64_t compactBytes = 0;  // compact.rlc
    double meanRank = 0;        // over tiles that are not black
    uint32_t maxRankUsed = 0;
    uint32_t tilesCapped = 0;  // tiles that reached maxRank above the tolerance
    double worstTileResidual = 0, overallResidual = 0;  // upper bounds, as in the header
    uint32_t checkFrames = 0;
    double checkWorstRelativeRmse = 0, checkWorstMeanError = 0;
    double seconds = 0;  // the whole build, file written
};

// Builds and writes `cacheDir`/compact.rlc from the cache `player` has open
// (complete; its compact part, if any, is ignored and replaced). Throws
// std::invalid_argument for bad options, cache errors for a damaged cache,
// CacheIoError when the file cannot be written (nothing is left behind).
CompactBuildReport buildCompact(const CachePlayer& player, const std::string& cacheDir,
                                const CompactBuildOptions& options);

// The command-line program relume-compact; returns the exit code.
int compactMain(int argc, const char* const* argv);

}  // namespace relume
