// The subcommands of relume-bench-cache, measurements of the cache library
// that print tables:
//
//   make --out DIR --gib N [--width W --height H --density D]
//       writes a synthetic cache of about N GiB (random RGBE chunks, D of the
//       trees present in each tile), streaming, in several segments.
//   open-one-tile --cache DIR [--tile T] [--cold yes]
//       opens the cache, combines one tile (checksums verified) and prints the
//       process's resident memory (VmRSS, VmHWM from /proc/self/status).
//   combine --cache DIR [--threads N] [--repeat R] [--cold yes]
//       full sequential combine of every tile (decode + weighted accumulate,
//       AVX2 when present), next to `cat SEGMENTS > /dev/null` on the same
//       files in the same run, and a streaming read of RAM for scale.
//   merge --out DIR --gib N [--shards K] [--width W --height H] [--copy yes]
//       writes K synthetic shards of about N GiB in all, as relume-precompute
//       --shard does, and times CacheWriter::mergeShards (hard links; with
//       --copy yes also copies): its cost against the bytes.
//   --cold yes first drops the cache's own files from the page cache
//   (posix_fadvise DONTNEED), to measure reads from the disk.
//
// Absolute numbers drift on shared machines; compare rows of one run. Each
// prints its Markdown table to stdout and returns the exit status (0); a
// missing required flag throws std::runtime_error.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace relume::bench_cache {

// The flags after the subcommand, as given: `--name value` pairs.
struct Args {
    std::vector<std::string> items;
    std::string get(const std::string& name, const std::string& fallback) const {
        for (size_t i = 0; i + 1 < items.size(); ++i) {
            if (items[i] == name) return items[i + 1];
        }
        if (fallback.empty()) throw std::runtime_error("missing " + name);
        return fallback;
    }
};

// merge: the shards' GiB, trees, tiles, segments and manifest MiB; seconds
// and MB/s writing the shards, seconds of the hard-link merge and (--copy
// yes) of the copying one with its MB/s.
int merge(const Args& args);
// make: the written cache's tiles, trees, chunks and GiB, seconds and MB/s
// written.
int make(const Args& args);
// combine: seconds, GB/s and the ratio to `cat` of each pass (1 and N
// threads, checksums skipped and verified, first and second pass, releasing
// tiles, --cold from disk), and a streaming read of 1 GiB of RAM.
int combine(const Args& args);
// open-one-tile: the cache's GiB on disk, tiles, trees and the tile's chunks;
// seconds to open and to combine; VmRSS before, after opening and after
// combining, and VmHWM.
int openOneTile(const Args& args);

}  // namespace relume::bench_cache
