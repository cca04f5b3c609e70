// relume-merge: the shards of a distributed build (relume-precompute --shard
// I/N, one directory each) joined into one cache whose frames are those of a
// single-machine build with the same settings and seed, bit for bit.
#pragma once

#include <string>
#include <vector>

#include "relume/cache_format/writer.h"

namespace relume {

// Reads each directory's shard (its last layer's settings: "shard": [I, N]),
// checks that they are the N shards of one build (same settings but the
// shard, each index once, none missing) and merges them in index order into
// `output` (cache::CacheWriter::mergeShards: segment files hard-linked, or
// copied with options.copy). Throws FileError naming the shard when they do
// not belong together.
cache::MergeReport mergeShardDirectories(const std::vector<std::string>& shardDirs,
                                         const std::string& output,
                                         const cache::MergeOptions& options);

// The command-line program relume-merge; returns the exit code.
int mergeMain(int argc, const char* const* argv);

}  // namespace relume
