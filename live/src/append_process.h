// The append behind CacheGrowth (relume/live/growth.h): relume-precompute
// --append run as a child process (the playback rooms never link the bake).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <sys/types.h>

#include "relume/scene/light.h"

namespace relume {

class CachePlayer;

struct AppendCommand {
    std::string precomputePath;  // the relume-precompute to run
    std::string workDir;         // where the keys file and the log go (must exist)
    uint32_t treesPerKey = 32;
    int threads = 0;  // 0: the precompute's default (all cores)
};

// relume-precompute beside the running program (/proc/self/exe's directory).
std::string defaultPrecomputePath();

// Appends `keys` to `player`'s cache: writes them as a --keys-json file and
// runs relume-precompute SCENE -o CACHE --keys-json FILE --trees-per-key N
// --append --quiet (with the cache's --albedo, when it has one), waiting for
// it. `onStarted` gets the child's pid (to stop it with SIGTERM). Returns ""
// on success, else the last line the precompute printed (or why it could
// not run). `serial` names the files of this call in workDir.
std::string appendKeys(const CachePlayer& player, const std::vector<PunctualLight>& keys,
                       const AppendCommand& command, uint64_t serial,
                       const std::function<void(pid_t)>& onStarted = {});

}  // namespace relume
