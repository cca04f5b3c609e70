// The life of relume-precompute's output directory before a build starts:
// new, rebuilt with --force, resumed, or refused.
#pragma once

#include <cstdint>
#include <string>

#include "relume/estimator/build_settings.h"

namespace relume {

struct OutputRequest {
    bool force = false;   // --force: empty the directory first
    bool resume = false;  // --resume: a cache to resume must be there
    // The shard this run builds (0 of 0: a whole build); the N layers' own
    // layer I counts as finished when its tiles are all there.
    uint32_t shardIndex = 0, shardCount = 0;
};

enum class OutputState {
    Fresh,          // nothing there (or emptied): a new build
    Resume,         // an incomplete build to continue; no writer is at work on it
    ShardComplete,  // this very shard is already complete: nothing to do
};

// Decides, and with --force empties, the directory `dir` for a build whose
// layer settings are `recorded`:
//   absent or an empty directory: Fresh (--resume: IoError, nothing to resume);
//   --force: a cache or a killed first build's leftovers are emptied under
//     the writers' lock (the directory itself stays; a lone file is removed):
//     Fresh. Anything else that is not empty is refused (IoError), even then;
//   a cache: ShardComplete for a complete shard of the same build, IoError
//     for any other complete cache, else Resume (the lock is tried: IoError
//     when a writer is at work);
//   only the leftovers of a first build killed before its first manifest:
//     Fresh, after the lock is tried;
//   anything else: IoError.
// Does not check that an incomplete cache was built with `recorded`
// (runPrecompute does, with the scene).
OutputState prepareOutputDirectory(const std::string& dir, const OutputRequest& request,
                                   const BuildSettings& recorded);

}  // namespace relume
