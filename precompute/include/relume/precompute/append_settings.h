// The append contract: an append (--append, or --shard I/N --append-to CACHE)
// builds with everything the cache records — its build parameters, camera,
// albedo override and the player's direct-sample default — never with the
// command line's. A flag that sets one of them may still be given (the
// programs that grow a cache pass --albedo), but it must agree with the
// cache: else a UsageError naming the flag, the cache's value and the given
// one. The keys and their trees per key are the append's own.
#pragma once

#include <string>

#include "relume/core/cli.h"
#include "relume/estimator/build_settings.h"
#include "relume/scene/camera.h"
#include "relume/scene/scene.h"

namespace relume {

struct PrecomputeSettings;

// What an append takes from the cache it grows.
struct AppendBase {
    std::string dir;         // the cache
    std::string appendFlag;  // "--append" or "--append-to": named in the refusals
    BuildSettings settings;  // its first layer's
    Camera camera;           // its camera
};

// Reads the cache `dir` grows from. UsageError(appendFlag, "... is not a
// relume cache to append to") when it holds no manifest; the reader's errors
// otherwise.
AppendBase readAppendBase(const std::string& dir, const std::string& appendFlag);

// The cache's build parameters (clamp distance included), albedo override and
// direct-sample default, in place of the flags' values in `settings`, `load`
// and `directSamplesPerPixel`. Each flag of them that `args` holds must give
// the cache's value: `settings` and `load` carry what the flags asked for.
void inheritAppendSettings(const cli::Args& args, const AppendBase& base,
                           PrecomputeSettings& settings, LoadOptions& load,
                           int& directSamplesPerPixel);

// The cache's camera; a --camera given must select or give that very camera
// (compared as the cache stores it).
Camera appendCamera(const Scene& scene, const cli::Args& args, const AppendBase& base);

// "eye=x,y,z target=x,y,z up=x,y,z fov=DEG", a --camera spec of `camera`.
std::string cameraSpecText(const Camera& camera);

}  // namespace relume
