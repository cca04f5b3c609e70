// Growing a cache from the player side: relume-precompute --append run as a
// child process (the player library never links the precompute), for
// relume-view --grow and relume-player --online.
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

// Growth treats a position within 1 % of the scene's diagonal of a key as that
// key: the distance, and the nearest key within it (-1 when none).
float nearKeyDistance(const CachePlayer& player);
long keyNear(const CachePlayer& player, const glm::vec3& positionWorld);

// The keys of the cache's last layer when it is an incomplete append (an
// interrupted growth), which appendKeys must finish before any other; empty
// when the cache is complete. `treesPerKey` gets their n_k.
std::vector<PunctualLight> interruptedAppend(const CachePlayer& player, uint32_t* treesPerKey);

}  // namespace relume
