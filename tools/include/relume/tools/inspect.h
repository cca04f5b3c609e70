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

// Every check of a cache: opening validates all metadata, segment headers and
// indexes (a failure there is the only problem reported, since nothing after
// it can be trusted); then every chunk's XXH64, and invariants beyond the
// format's: each key's treesShot equals the trees that name it, a missed tree
// stores no chunk. Problems are one line each, naming the file and the chunk
// ("segment-000000.rlb: tile 3 tree 17 (offset 12288): chunk checksum
// mismatch ..."). Notes are facts that do not make the cache damaged: an
// incomplete build, hit trees with D = 0, leftover files of an interrupted
// writer. Throws NotACacheError (no cache there at all) and CacheIoError (the
// system refused a read): neither is a verdict on a cache.
struct VerifyResult {
    std::vector<std::string> problems, notes;
    uint64_t chunksChecked = 0, bytesChecked = 0;
    bool complete = false;
    bool intact() const { return problems.empty(); }
};
VerifyResult verifyCache(const std::string& cacheDir);

// The command-line program relume-inspect; returns the exit code (verify: 0
// intact, 1 damaged).
int inspectMain(int argc, const char* const* argv);

}  // namespace relume
