#include "relume/precompute/options.h"

#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>

#include "relume/cache_format/reader.h"
#include "relume/core/error.h"
#include "relume/core/memory.h"
#include "relume/core/parse.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/error.h"
#include "relume/scene/limits.h"
#include "relume/scene/scene.h"
#include "relume/scene/scene_options.h"
#include "relume/transport/keys.h"

namespace relume {

void declarePrecomputeOptions(cli::Args& args) {
    args.positional("SCENE", "a .gltf or .glb file");
    args.value("-o", "CACHE", "the cache directory to write");
    args.value("--resolution", "WxH", "image size (default 300x300)");
    args.value("--spp", "N", "G-buffer samples per pixel, stratified (default 1)");
    args.value("--trees-per-key", "N", "trees shot from every key (default 1)");
    args.value("--split", "S", "children per tree at the first hit (default 10)");
    args.value("--max-depth", "D", "most vertices per child path (default 0: unlimited, unbiased)");
    args.value("--clamp", "DIST",
               "bound the geometry term at 1/DIST^2 (DIST in scene units; default 1 % of the "
               "scene diagonal; 0 turns the clamp off)");
    args.value("--discontinuity", "N",
               "interleaved NxN gathering with a geometry-aware filter (0 = off)");
    args.value("--compensation", "N",
               "bias compensation: N short rays per G-buffer sample carry the light the clamp "
               "removes near corners, so the clamp costs no energy (default 0: off; needs a "
               "clamp)");
    args.value("--seed", "S", "random seed (default 1)");
    args.value("--threads", "T", "worker threads (default: all cores)");
    args.value("--frames", "F", "resample the light animation to F keys (default: every keyframe)");
    args.value("--keys-box", "x0,y0,z0,x1,y1,z1",
               "isotropic keys stratified over a box (needs --keys)");
    args.value("--keys", "N", "number of keys in --keys-box");
    args.value("--keys-json", "FILE",
               "keys from a JSON list {\"keys\": [{\"pos\": [x,y,z]}, ...]}");
    args.flag("--dependent", "dependent sampling: every key reuses the same random numbers");
    args.value("--quality", "NAME",
               "preview (the defaults) or final: the defaults of --spp, --trees-per-key, "
               "--clamp, --compensation, --stratify, --direct-spp and --discontinuity for "
               "that use (flags given override them; docs/precompute.md)");
    args.value("--direct-spp", "N",
               "camera samples per pixel of the direct layer, recorded as relume-player's "
               "default (it traces them when it opens the cache; 0: the G-buffer's)");
    args.flag("--stratify",
              "stratified emission: each key's trees cover its sphere evenly (rotated "
              "Hammersley points; unbiased, less noise than independent directions)");
    args.flag("--surface",
              "a surface cache: every tree's irradiance on a lightmap atlas of the scene's "
              "surfaces (its TEXCOORD_1, else relume's own charts), so that relume-player "
              "--camera plays any viewpoint");
    args.value("--texel-size", "S",
               "with --surface: texel side in scene units (default: from --texel-budget)");
    args.value("--texel-budget", "N",
               "with --surface: about N texels in all (default: the --resolution's pixel "
               "count)");
    args.flag("--dry-run", "print the predicted ray counts, cache size and time, and exit");
    args.flag("--force", "overwrite an existing cache");
    args.flag("--resume",
              "continue an interrupted build (also automatic when CACHE is an incomplete build)");
    args.value("--segment-mb", "M", "commit a segment file every M MiB of tiles (default 64)");
    args.flag("--append",
              "add the keys (from the key options) to the existing cache -o as a new layer, "
              "with the cache's own settings, camera and albedo (flags that set them must "
              "agree with the cache); every tree's D is recomputed for the grown key set (an "
              "interrupted append resumes when run again)");
    args.value("--shard", "I/N",
               "build shard I of N of this build (its trees T*I/N .. T*(I+1)/N) into -o, "
               "resumable like a whole build; relume-merge joins the N shards into the cache");
    args.value("--append-to", "CACHE",
               "with --shard: build shard I/N of an append of the keys (from the key options) "
               "to the complete cache CACHE, into -o; relume-merge -o CACHE adds the N shards "
               "to it as new layers");
    args.flag("--no-sync", "skip fsync (faster; a crash may then lose committed work)");
    args.flag("--quiet", "no progress output");
    declareSceneOptions(args,
                        "the scene light whose animation gives the keys, or one light "
                        "spec as the only key");
}

namespace {

KeyChoice chooseKeysUnchecked(const Scene& scene, const cli::Args& args, uint32_t treesPerKey) {
    KeyChoice c;
    int sources = args.has("--keys-box") + args.has("--keys-json");
    if (sources > 1)
        throw UsageError("--keys-box", "give at most one of --keys-box and --keys-json");
    if (args.has("--keys") && !args.has("--keys-box"))
        throw UsageError("--keys", "only applies with --keys-box");
    if (args.has("--keys-box")) {
        auto v = parse::numberList(args.get("--keys-box"), 6, "--keys-box");
        for (double x : v)
            if (!(std::abs(x) <= kMaxCoordinate))
                throw UsageError(
                    "--keys-box",
                    fmt::format("coordinates must be within ±{:g} scene units, got {:g}",
                                kMaxCoordinate, x));
        glm::vec3 lo(static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2]));
        glm::vec3 hi(static_cast<float>(v[3]), static_cast<float>(v[4]), static_cast<float>(v[5]));
        if (!(lo.x <= hi.x && lo.y <= hi.y && lo.z <= hi.z))
            throw UsageError("--keys-box",
                             "expected x0,y0,z0,x1,y1,z1 with x0 <= x1, y0 <= y1, z0 <= z1");
        if (!args.has("--keys")) throw UsageError("--keys", "--keys-box needs --keys N");
        auto count = static_cast<uint32_t>(args.integer("--keys", 0, 1, 1000000));
        c.keys =
            keysFromBox(lo, hi, count,
                        static_cast<uint64_t>(args.integer("--seed", 1, 0, LONG_MAX)), treesPerKey);
        c.source = {KeySource::Kind::Box, "", v, count};
        return c;
    }
    if (args.has("--keys-json")) {
        c.keys = keysFromJson(args.get("--keys-json"), treesPerKey);
        c.source = {KeySource::Kind::JsonFile, args.get("--keys-json"), {}, c.keys.size()};
        return c;
    }
    std::string light = args.get("--light");
    if (!light.empty() && isLightSpec(light)) {
        c.keys.push_back({parseLightSpec(light, "--light"), treesPerKey, 0.0});
        c.source = {KeySource::Kind::Light, light, {}, 0};
        return c;
    }
    const SceneLight& sl = scene.light(light);
    c.keys =
        args.has("--frames")
            ? keysAlongAnimation(sl, static_cast<size_t>(args.integer("--frames", 0, 1, 1000000)),
                                 treesPerKey)
            : keysFromAnimation(sl, sl.frameTimes(), treesPerKey);
    c.source = {KeySource::Kind::Animation, sl.atRest.name, {}, c.keys.size()};
    return c;
}

}  // namespace

KeyChoice chooseKeys(const Scene& scene, const cli::Args& args, uint32_t treesPerKey) {
    KeyChoice c = chooseKeysUnchecked(scene, args, treesPerKey);
    for (size_t k = 0; k < c.keys.size(); ++k) {
        const std::string why = unusableLight(c.keys[k].light, &scene);
        if (why.empty()) continue;
        const std::string key = "key " + std::to_string(k + 1);
        switch (c.source.kind) {
            case KeySource::Kind::JsonFile:
                throw FileError(c.source.name, "keys[" + std::to_string(k) + "]", why);
            case KeySource::Kind::Box:
                throw UsageError("--keys-box", key + ": " + why);
            case KeySource::Kind::Light:
                throw UsageError("--light", why);
            default:
                throw SceneError(scene.sourcePath,
                                 "light '" + c.source.name + "' at " +
                                     fmt::format("{:g}", c.keys[k].timeSeconds) + " s (" + key +
                                     ")",
                                 why);
        }
    }
    return c;
}

void requireTreeBudget(const cli::Args& args, const KeyChoice& keys, uint32_t treesPerKey,
                       const PrecomputeSettings& s) {
    std::string flag = "--trees-per-key";
    if (!args.has("--trees-per-key")) {
        if (keys.source.kind == KeySource::Kind::Box) flag = "--keys";
        if (keys.source.kind == KeySource::Kind::JsonFile) flag = "--keys-json";
        if (keys.source.kind == KeySource::Kind::Animation && args.has("--frames"))
            flag = "--frames";
    }
    const cache::ReaderLimits limits;
    const uint64_t trees = static_cast<uint64_t>(keys.keys.size()) * treesPerKey;
    const std::string count =
        fmt::format("{} keys × {} trees per key = {} trees", keys.keys.size(), treesPerKey, trees);
    if (keys.keys.size() > limits.maxKeys)
        throw UsageError(flag, fmt::format("{} keys; a cache holds at most {}", keys.keys.size(),
                                           limits.maxKeys));
    if (trees > limits.maxTrees)
        throw UsageError(flag, fmt::format("{}; a cache holds at most {}", count, limits.maxTrees));
    const MemoryEstimate m = estimateMemory(s, trees);
    requireMemory(m.total(), flag,
                  fmt::format("{} at {}x{} (tiles in flight {}, trees {}, G-buffer {})", count,
                              s.width, s.height, humanBytes(static_cast<double>(m.tilesInFlight)),
                              humanBytes(static_cast<double>(m.trees)),
                              humanBytes(static_cast<double>(m.gbuffer))));
}

void parseShard(const std::string& v, uint32_t& index, uint32_t& count) {
    const size_t slash = v.find('/');
    auto whole = [&](const std::string& t, long lo, long hi) -> long {
        char* end = nullptr;
        errno = 0;
        const long x = t.empty() ? -1 : std::strtol(t.c_str(), &end, 10);
        if (t.empty() || *end != '\0' || errno != 0 || x < lo || x > hi)
            throw UsageError("--shard", "expected I/N with 0 <= I < N <= 65536, got '" + v + "'");
        return x;
    };
    if (slash == std::string::npos)
        throw UsageError("--shard", "expected I/N with 0 <= I < N <= 65536, got '" + v + "'");
    count = static_cast<uint32_t>(whole(v.substr(slash + 1), 1, 65536));
    index = static_cast<uint32_t>(whole(v.substr(0, slash), 0, static_cast<long>(count) - 1));
}

double clampFromArgs(const cli::Args& args, double fallback) {
    const double clamp = args.number("--clamp", fallback);
    if (!(clamp >= 0)) throw UsageError("--clamp", "must be >= 0");
    if (!(clamp <= kMaxCoordinate))
        throw UsageError("--clamp",
                         fmt::format("must be at most {:g} scene units", kMaxCoordinate));
    return clamp;
}

}  // namespace relume
