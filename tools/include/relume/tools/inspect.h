// relume-inspect: what is in a cache, is it intact, where is it trustworthy.
//
//   relume-inspect CACHE info [--json]
//   relume-inspect CACHE verify [--json]
//   relume-inspect CACHE trees [--sort index|D|energy] [--limit N] [--json]
//   relume-inspect CACHE thumbs -o sheet.png [--size PX] [--trees A:B] [--per-tree]
//   relume-inspect CACHE coverage --at x,y,z | --grid -o coverage.vdb [--voxels N]
//   relume-inspect CACHE export-vdb -o firsthits.vdb
//
// docs/inspect.md describes every subcommand and its output.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace relume {

namespace cache {
class CacheReader;
}

// Per-tree figures from the stored chunks: how many tiles hold a chunk of the
// tree, and its image energy Σ_pixels (R + G + B) / 3 of the decoded RGBE
// (W/(sr·m²) summed over pixels; the whole image, every tile). Reads every
// chunk of the cache once, tile by tile, without verifying checksums.
struct TreeStats {
    uint32_t chunks = 0;
    double energy = 0;
};
std::vector<TreeStats> treeStats(const cache::CacheReader& reader);

// The command-line program relume-inspect; returns the exit code (verify: 0
// intact, 1 damaged).
int inspectMain(int argc, const char* const* argv);

}  // namespace relume
