// cache::verify: every check there is on a cache, whatever the cost
// (relume-inspect verify; docs/inspect.md).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace relume::cache {

// What verify found. Problems make the cache damaged, one line each naming
// the file and the element ("DIR/segment-000000.rlb: tile 3 tree 17 (byte
// 12288): chunk checksum mismatch: expected …, found …"). Notes are facts
// that do not: an incomplete build, hit trees with D = 0, a stale compact
// part, files an interrupted writer left.
struct VerifyReport {
    std::vector<std::string> problems, notes;
    uint64_t chunksChecked = 0;
    uint64_t bytesChecked = 0;  // chunk bytes, plus the compact part's when current
    bool complete = false;      // every layer has every tile
    bool intact() const { return problems.empty(); }
};

// Verifies the cache at `directory` (or its manifest's path): opening checks
// every stage of the reader, the manifest's header, sections and records,
// every segment's header and index (docs/cache-format.md §9; a failure
// there is the only problem reported, since nothing after it can be
// trusted); then every chunk's XXH64 against its segment's index (all
// mismatches listed), and invariants beyond the format: each key's
// treesShot equals the trees that name it, a missed tree stores no chunk;
// then the compact part, if any, byte by byte; then the files in the
// directory that are not part of the cache. Reads every byte of the cache
// once, tile by tile, its pages released again. Throws NotACacheError (no
// cache there at all) and CacheIoError (the system refused a read):
// neither is a verdict on a cache. Thread-safe: its own reader, no shared
// state.
VerifyReport verify(const std::string& directory);

}  // namespace relume::cache
