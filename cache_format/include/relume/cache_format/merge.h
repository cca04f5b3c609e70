// Merging the shards of one distributed build (relume-precompute --shard
// I/N, relume-merge): CacheWriter::mergeShards(shardDirs, output, options),
// declared with the writer (writer.h), whose manifest it writes.
//
// mergeShards merges the shards into a new cache at `output`: shardDirs[i]
// is shard i of shardDirs.size() (relume-precompute --shard I/N writes the
// N layers' records and the tiles of layer I, in segments numbered I + N·j).
// It checks that they belong together (the same manifest sections but SEGS;
// shard i's segments all of layer i, which is complete) and throws
// ShardMismatchError naming the shard otherwise; it holds every shard's
// writer lock while it runs. Every chunk of every shard is checked against
// its checksum first (CorruptCacheError naming the shard, its segment and
// the chunk; nothing is linked or written, so the output stays as it was).
// The merged manifest is shard 0's with every shard's segments; the segment
// files are hard-linked (or copied, options.copy), never rewritten, so the
// shards stay intact. The output must not exist, be empty, or hold an
// interrupted merge's leftovers (no manifest yet); the manifest is written
// last, atomically. Shards of an append (relume-precompute --shard I/N
// --append-to CACHE: the cache's layers, then N more) merge into that cache
// itself, which must be complete and theirs: their files are linked into it
// and its manifest replaced atomically (the old cache or the grown one,
// never a mix; a crash leaves orphans its next writer removes).
//
// Thread safety: one call at a time per output; it reads the shards with
// its own readers and touches no shared state.
#pragma once

#include <cstdint>
#include <functional>

namespace relume::cache {

struct MergeOptions {
    // Copy the segment files instead of hard-linking them (shards on another
    // file system than the output).
    bool copy = false;
    bool syncToDisk = true;
    // Called with "segments-linked", "manifest-written" and "manifest-renamed",
    // so tests can simulate a crash there (as WriterOptions::crashPointForTests).
    std::function<void(const char* stage)> crashPointForTests;
};

struct MergeReport {
    uint32_t shards = 0;
    uint64_t segments = 0, trees = 0;
    uint64_t bytesLinked = 0, bytesCopied = 0;  // segment bytes
    uint64_t manifestBytes = 0;
};

}  // namespace relume::cache
