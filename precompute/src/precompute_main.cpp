// relume-precompute: the command-line front end of runPrecompute().
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>

#include <fmt/format.h>
#include <tbb/task_arena.h>

#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/format.h"
#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/frame_path.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/core/memory.h"
#include "relume/core/parse.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/error.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/limits.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/scene/scene_options.h"
#include "relume/transport/gather.h"
#include "relume/transport/trees.h"

namespace relume {
namespace {

extern "C" void onInterrupt(int) {
    gPrecomputeInterrupt.store(true);
    std::signal(SIGINT, SIG_DFL);  // a second Ctrl-C ends the process at once
}

struct KeyChoice {
    std::vector<Key> keys;
    KeySource source;
};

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

// The keys, each checked like every light (limits.h) against the scene's
// region; the error names where the key came from.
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

// The tree count and the memory the build would take, refused before any of
// it is allocated; the error names the flag that asked for them.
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

// --dry-run: shoots the trees and renders the G-buffer (both cheap), measures
// the gather rate on one tile, and predicts the rest.
int dryRun(const Scene& scene, const Camera& camera, const std::vector<Key>& keys,
           const PrecomputeSettings& s) {
    PrecomputeReport phases;
    GatherInputs in = prepareGather(scene, camera, keys, s, phases);
    const Forest& forest = in.forest;
    const GBuffer& g = in.gbuffer;
    uint64_t valid = 0;
    for (const auto& x : g.samples) valid += x.valid();
    uint64_t hits = 0;
    for (const Tree& t : forest.trees) hits += t.hit;
    // Time one tile near the centre; scale by candidate (VPL, sample) pairs.
    int tilesX = (s.width + kTileSize - 1) / kTileSize,
        tilesY = (s.height + kTileSize - 1) / kTileSize;
    TileImages tile;
    auto start = std::chrono::steady_clock::now();
    gatherTile(forest, g, *in.tracer, in.gather, tilesX / 2, tilesY / 2, tile);
    double tileSeconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    uint64_t tileSamples = 0;
    for (int y = tilesY / 2 * kTileSize; y < std::min(s.height, (tilesY / 2 + 1) * kTileSize); ++y)
        for (int x = tilesX / 2 * kTileSize; x < std::min(s.width, (tilesX / 2 + 1) * kTileSize);
             ++x)
            for (int k = 0; k < s.samplesPerPixel; ++k) tileSamples += g.pixel(x, y)[k].valid();
    double scale =
        tileSamples ? static_cast<double>(valid) / static_cast<double>(tileSamples) : 0.0;
    uint64_t nonBlack = 0;
    for (uint8_t b : tile.nonBlack) nonBlack += b;
    const int threads = s.threads > 0 ? s.threads : tbb::this_task_arena::max_concurrency();
    double gatherRays = static_cast<double>(tile.occlusionRays) * scale;
    double gatherSeconds = tileSeconds * scale / threads;
    uint64_t tiles = static_cast<uint64_t>(tilesX) * static_cast<uint64_t>(tilesY);
    double bulk =
        static_cast<double>(tiles) * static_cast<double>(forest.trees.size()) * cache::kChunkBytes;
    double occupancy = forest.trees.empty() ? 0.0
                                            : static_cast<double>(nonBlack) /
                                                  static_cast<double>(forest.trees.size());
    std::printf("dry run (nothing written):\n");
    std::printf("  keys %zu, trees %zu (%llu hit), VPLs %zu, G-buffer samples %llu (%llu hit)\n",
                keys.size(), forest.trees.size(), static_cast<unsigned long long>(hits),
                forest.vpls.size(), static_cast<unsigned long long>(g.samples.size()),
                static_cast<unsigned long long>(valid));
    std::printf("  rays: shooting %llu, D(s) %llu, G-buffer %llu, gathering ~%.3g\n",
                static_cast<unsigned long long>(forest.raysTraced),
                static_cast<unsigned long long>(hits * keys.size()),
                static_cast<unsigned long long>(g.samples.size()), gatherRays);
    std::printf(
        "  cache: %llu tiles x %zu trees; bulk at most %s, ~%s at the centre tile's occupancy "
        "(%.0f %%), "
        "plus %s of metadata\n",
        static_cast<unsigned long long>(tiles), forest.trees.size(), humanBytes(bulk).c_str(),
        humanBytes(bulk * occupancy).c_str(), 100.0 * occupancy,
        humanBytes(static_cast<double>(g.samples.size()) * sizeof(cache::GBufferSample) +
                   static_cast<double>(forest.trees.size()) * sizeof(cache::TreeRecord))
            .c_str());
    const MemoryEstimate memory = estimateMemory(s, forest.trees.size());
    std::printf("  memory: ~%s (tiles in flight %s, trees %s, G-buffer %s; budget %s)\n",
                humanBytes(static_cast<double>(memory.total())).c_str(),
                humanBytes(static_cast<double>(memory.tilesInFlight)).c_str(),
                humanBytes(static_cast<double>(memory.trees)).c_str(),
                humanBytes(static_cast<double>(memory.gbuffer)).c_str(),
                humanBytes(static_cast<double>(memoryBudgetBytes())).c_str());
    std::printf("  time: gathering ~%.1f s on %d threads (from one tile: %.3f s for %llu rays)\n",
                gatherSeconds, threads, tileSeconds,
                static_cast<unsigned long long>(tile.occlusionRays));
    return 0;
}

}  // namespace

int precomputeMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-precompute", [&]() -> int {
        cli::Args args("relume-precompute",
                       "Shoots light-path trees from every key of a glTF scene, gathers each "
                       "tree's indirect image\n"
                       "with Embree and writes a resumable cache for relume-player.");
        args.positional("SCENE", "a .gltf or .glb file");
        args.value("-o", "CACHE", "the cache directory to write");
        args.value("--resolution", "WxH", "image size (default 300x300)");
        args.value("--spp", "N", "G-buffer samples per pixel, stratified (default 1)");
        args.value("--trees-per-key", "N", "trees shot from every key (default 1)");
        args.value("--split", "S", "children per tree at the first hit (default 10)");
        args.value("--max-depth", "D",
                   "most vertices per child path (default 0: unlimited, unbiased)");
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
        args.value("--frames", "F",
                   "resample the light animation to F keys (default: every keyframe)");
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
        args.flag("--dry-run", "print the predicted ray counts, cache size and time, and exit");
        args.flag("--force", "overwrite an existing cache");
        args.flag(
            "--resume",
            "continue an interrupted build (also automatic when CACHE is an incomplete build)");
        args.value("--segment-mb", "M", "commit a segment file every M MiB of tiles (default 64)");
        args.flag("--append",
                  "add the keys (from the key options) to the existing cache -o as a new layer, "
                  "with the cache's own settings; every tree's D is recomputed for the grown key "
                  "set (an interrupted append resumes when run again)");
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
        if (!args.parse(argc, argv)) return 0;
        if (!args.has("-o") && !args.has("--dry-run"))
            throw UsageError("-o", "a cache directory is required");

        const QualityPreset* preset = qualityPreset("preview");
        if (args.has("--quality")) {
            preset = qualityPreset(args.get("--quality"));
            if (!preset)
                throw UsageError("--quality",
                                 "expected preview or final, got '" + args.get("--quality") + "'");
            if (args.has("--append") || args.has("--append-to"))
                throw UsageError("--quality", "an append keeps the cache's own settings");
        }
        PrecomputeSettings s;
        if (args.has("--resolution")) parseResolution(args.get("--resolution"), s.width, s.height);
        // The reader's limit: a cache the player would refuse is never written.
        s.samplesPerPixel = static_cast<int>(
            args.integer("--spp", preset->samplesPerPixel, 1,
                         static_cast<long>(cache::ReaderLimits{}.maxSamplesPerPixel)));
        auto treesPerKey = static_cast<uint32_t>(
            args.integer("--trees-per-key", static_cast<long>(preset->treesPerKey), 1, 1000000));
        s.split = static_cast<uint32_t>(args.integer("--split", 10, 1, 100000));
        s.maxDepth = static_cast<uint32_t>(args.integer("--max-depth", 0, 0, 1000000));
        s.discontinuity =
            static_cast<int>(args.integer("--discontinuity", preset->discontinuity, 0, 8));
        if (s.discontinuity == 1) s.discontinuity = 0;
        if (s.discontinuity > 0 && kTileSize % s.discontinuity != 0)
            throw UsageError("--discontinuity", "N must divide the 32-pixel tile: 2, 4 or 8");
        s.compensationRays = static_cast<uint32_t>(
            args.integer("--compensation", static_cast<long>(preset->compensationRays), 0, 64));
        const int directSpp = static_cast<int>(
            args.integer("--direct-spp", preset->directSamplesPerPixel, 0,
                         static_cast<long>(cache::ReaderLimits{}.maxSamplesPerPixel)));
        s.seed = static_cast<uint64_t>(args.integer("--seed", 1, 0, LONG_MAX));
        s.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        s.dependent = args.has("--dependent");
        s.stratified = args.has("--stratify") || preset->stratified;
        s.quiet = args.has("--quiet");
        s.syncToDisk = !args.has("--no-sync");
        s.segmentBytes = static_cast<uint64_t>(args.integer("--segment-mb", 64, 1, 1 << 20)) << 20;
        if (s.quiet) log::setVerbose(false);
        if (args.has("--shard")) {
            const std::string v = args.get("--shard");
            const size_t slash = v.find('/');
            auto whole = [&](const std::string& t, long lo, long hi) -> long {
                char* end = nullptr;
                errno = 0;
                const long x = t.empty() ? -1 : std::strtol(t.c_str(), &end, 10);
                if (t.empty() || *end != '\0' || errno != 0 || x < lo || x > hi)
                    throw UsageError("--shard",
                                     "expected I/N with 0 <= I < N <= 65536, got '" + v + "'");
                return x;
            };
            if (slash == std::string::npos)
                throw UsageError("--shard",
                                 "expected I/N with 0 <= I < N <= 65536, got '" + v + "'");
            s.shardCount = static_cast<uint32_t>(whole(v.substr(slash + 1), 1, 65536));
            s.shardIndex = static_cast<uint32_t>(
                whole(v.substr(0, slash), 0, static_cast<long>(s.shardCount) - 1));
            if (args.has("--append"))
                throw UsageError("--shard",
                                 "cannot be combined with --append: a distributed append is "
                                 "--shard I/N --append-to CACHE -o SHARD_DIR");
        }
        if (args.has("--append-to") && s.shardCount == 0)
            throw UsageError("--append-to",
                             "only applies with --shard I/N (one machine: --append)");
        // --append: the cache's own settings; a flag that asks for others is an error.
        std::optional<BuildSettings> appendTo;
        const char* appendFlag = args.has("--append-to") ? "--append-to" : "--append";
        if (args.has(appendFlag)) {
            for (const char* flag : {"--force", "--resume", "--dry-run"})
                if (args.has(flag))
                    throw UsageError(appendFlag, std::string("cannot be combined with ") + flag);
            const std::string dir = args.get(args.has("--append-to") ? "--append-to" : "-o");
            if (!std::filesystem::exists(std::filesystem::path(dir) / cache::kManifestFileName))
                throw UsageError(appendFlag, (args.has("--append-to") ? "" : "-o ") + dir +
                                                 " is not a relume cache to append to");
            cache::CacheReader existing(dir);
            const BuildSettings base =
                buildSettingsFromJson(existing.manifest().layerSettings(0), dir);
            auto keep = [&](const char* flag, bool differs, const std::string& value) {
                if (args.has(flag) && differs)
                    throw UsageError(flag, "the cache " + dir + " was built with " + value + "; " +
                                               appendFlag + " keeps a cache's settings");
            };
            keep("--resolution", s.width != base.width || s.height != base.height,
                 fmt::format("{}x{}", base.width, base.height));
            keep("--spp", s.samplesPerPixel != base.samplesPerPixel,
                 std::to_string(base.samplesPerPixel));
            keep("--split", s.split != base.split, std::to_string(base.split));
            keep("--max-depth", s.maxDepth != base.maxDepth, std::to_string(base.maxDepth));
            keep("--discontinuity", s.discontinuity != base.discontinuity,
                 std::to_string(base.discontinuity));
            keep("--compensation", s.compensationRays != base.compensationRays,
                 std::to_string(base.compensationRays));
            keep("--seed", s.seed != base.seed, std::to_string(base.seed));
            keep("--dependent", s.dependent != base.dependent,
                 base.dependent ? "dependent sampling" : "independent sampling");
            keep("--stratify", s.stratified != base.stratified,
                 base.stratified ? "stratified emission" : "unstratified emission");
            s.width = base.width, s.height = base.height;
            s.samplesPerPixel = base.samplesPerPixel;
            s.split = base.split, s.maxDepth = base.maxDepth;
            s.discontinuity = base.discontinuity;
            s.compensationRays = base.compensationRays;
            s.seed = base.seed, s.dependent = base.dependent;
            s.stratified = base.stratified;
            appendTo = base;
        }
        // The G-buffer in memory and as cache records, and the tile images in flight.
        const uint64_t samples = static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height) *
                                 static_cast<uint64_t>(s.samplesPerPixel);
        requireMemory(samples * (sizeof(GBufferSample) + sizeof(cache::GBufferSample)),
                      args.has("--spp") ? "--spp" : "--resolution",
                      fmt::format("a {}x{} G-buffer at {} samples per pixel", s.width, s.height,
                                  s.samplesPerPixel));

        const LoadOptions loadOptions = loadOptionsFromArgs(args);
        Scene scene = loadGltf(args.positionals()[0], loadOptions);
        Camera camera = cameraFromArgs(scene, args);
        KeyChoice keys = chooseKeys(scene, args, treesPerKey);
        requireTreeBudget(args, keys, treesPerKey, s);
        double clamp = args.number(
            "--clamp", static_cast<double>(preset->clampFraction * scene.bounds.diagonal()));
        if (!(clamp >= 0)) throw UsageError("--clamp", "must be >= 0");
        if (!(clamp <= kMaxCoordinate))
            throw UsageError("--clamp",
                             fmt::format("must be at most {:g} scene units", kMaxCoordinate));
        if (appendTo) {
            if (args.has("--clamp") && clamp != appendTo->clampDistance)
                throw UsageError(
                    "--clamp", fmt::format("the cache {} was built with {:g}; {} keeps a "
                                           "cache's settings",
                                           args.get(args.has("--append-to") ? "--append-to" : "-o"),
                                           appendTo->clampDistance, appendFlag));
            clamp = appendTo->clampDistance;
        }
        s.clampDistance = static_cast<float>(clamp);  // 0: no clamp
        if (s.compensationRays > 0 && !(s.clampDistance > 0.0))
            throw UsageError("--compensation",
                             "compensates the clamp: it needs a clamp distance above 0");

        if (args.has("--dry-run")) return dryRun(scene, camera, keys.keys, s);

        BuildSettings recorded = recordedSettings(s, keys.keys, args.positionals()[0]);
        recorded.clampDistance = clamp;  // as given, not rounded to float
        recorded.keys = keys.source;
        recorded.albedoOverride = loadOptions.albedoOverride;
        recorded.shardIndex = s.shardIndex;
        recorded.shardCount = s.shardCount;
        recorded.directSamplesPerPixel = appendTo ? appendTo->directSamplesPerPixel : directSpp;
        const std::string cacheDir = args.get("-o");
        bool resume = false;
        namespace fs = std::filesystem;
        std::error_code ec;
        if (appendTo && !args.has("--append-to")) {
            // appendLayer checks the scene, the settings and an interrupted append.
        } else if (fs::exists(cacheDir, ec)) {
            const bool isCache = fs::exists(fs::path(cacheDir) / cache::kManifestFileName, ec);
            // Only relume's own temporary files, segments and lock: a first
            // build killed before its first manifest was in place.
            const bool leftovers = !isCache && cache::isInterruptedFirstBuild(cacheDir);
            if (args.has("--force")) {
                if (!isCache && !leftovers && fs::is_directory(cacheDir) && !fs::is_empty(cacheDir))
                    throw IoError(cacheDir,
                                  "exists and is not a relume cache; refusing to delete it even "
                                  "with --force");
                if (fs::is_directory(cacheDir)) {
                    // Emptied under the writers' lock (fails at once when a
                    // writer is at work); the directory itself stays.
                    cache::WriterLock lock = cache::WriterLock::acquire(cacheDir);
                    for (const auto& entry : fs::directory_iterator(cacheDir)) {
                        if (entry.path().filename() == cache::kLockFileName) continue;
                        fs::remove_all(entry.path(), ec);
                        if (ec)
                            throw IoError(entry.path().string(), "cannot remove: " + ec.message());
                    }
                } else {
                    fs::remove_all(cacheDir, ec);
                    if (ec) throw IoError(cacheDir, "cannot remove: " + ec.message());
                }
            } else if (isCache) {
                cache::CacheReader existing(cacheDir);
                const auto layers = static_cast<uint32_t>(existing.layers().size());
                // A shard's own layer: I of its N, after the cache's layers for an append.
                const uint32_t own = layers - s.shardCount + s.shardIndex;
                if (s.shardCount > 0 && layers >= s.shardCount &&
                    existing.tilesDone(own) == existing.tileCount() &&
                    buildSettingsFromJson(existing.manifest().layerSettings(own), cacheDir)
                        .sameBuildAs(recorded)) {
                    // Resubmitting every shard of a bake is safe: a finished one is kept.
                    std::fprintf(stderr,
                                 "relume-precompute: %s: shard %u/%u is already complete; "
                                 "nothing to do\n",
                                 cacheDir.c_str(), s.shardIndex, s.shardCount);
                    return 0;
                }
                if (existing.isComplete())
                    throw IoError(cacheDir,
                                  "a complete cache already exists; use --force to rebuild it");
                cache::WriterLock::acquire(cacheDir);  // fails at once when a writer is at work
                resume = true;
            } else if (leftovers) {
                cache::WriterLock::acquire(cacheDir);  // fails at once when a writer is at work
                log::info(cacheDir +
                          ": holds only the leftovers of an interrupted first build; starting "
                          "it afresh");
            } else if (!fs::is_directory(cacheDir) || !fs::is_empty(cacheDir)) {
                throw IoError(cacheDir, "exists and is not a relume cache; refusing to overwrite");
            }
        } else if (args.has("--resume")) {
            throw IoError(cacheDir, "--resume: there is no cache to resume");
        }

        createParentDirectory(cacheDir);
        std::signal(SIGINT, onInterrupt);
        std::signal(SIGTERM, onInterrupt);
        log::info("scene " + scene.sourcePath + ": " + std::to_string(scene.triangleCount()) +
                  " triangles; " + std::to_string(keys.keys.size()) + " keys x " +
                  std::to_string(treesPerKey) + " trees, split " + std::to_string(s.split) + ", " +
                  std::to_string(s.width) + "x" + std::to_string(s.height) + " at " +
                  std::to_string(s.samplesPerPixel) + " spp" + (resume ? " (resuming)" : "") +
                  (appendTo ? " (appended to the cache as a new layer)" : ""));
        PrecomputeReport r =
            args.has("--append-to") ? appendShard(scene, camera, keys.keys, s,
                                                  args.get("--append-to"), cacheDir, recorded)
            : appendTo              ? appendLayer(scene, camera, keys.keys, s, cacheDir, recorded)
                       : runPrecompute(scene, camera, keys.keys, s, cacheDir, recorded, resume);
        if (r.interrupted) {
            std::fprintf(stderr,
                         "relume-precompute: interrupted; the tiles committed so far are kept in "
                         "%s. Run the same "
                         "command again to resume.\n",
                         cacheDir.c_str());
            return 130;
        }
        if (r.rgbeClamped > 0)
            log::warn(std::to_string(r.rgbeClamped) +
                      " pixel values were negative, NaN or too large for RGBE and were clamped");
        uint64_t rays = r.shootRays + r.denominatorRays + r.gbufferRays + r.gatherRays;
        double raySeconds =
            r.seconds.shoot + r.seconds.denominators + r.seconds.gbuffer + r.seconds.gather;
        std::fprintf(
            stderr,
            "relume-precompute: wrote %s (%s, %llu tiles%s)\n"
            "  rays: %.1f M (shoot %.2f M, D %.2f M, G-buffer %.2f M, gather %.1f M), %.1f "
            "Mrays/s\n"
            "  time: load %.2f s, shoot %.2f s, D %.2f s, G-buffer %.2f s, gather %.2f s, total "
            "%.2f s\n",
            cacheDir.c_str(), humanBytes(static_cast<double>(r.cacheBytes)).c_str(),
            static_cast<unsigned long long>(r.tilesTotal),
            r.tilesResumed ? (", " + std::to_string(r.tilesResumed) + " resumed").c_str() : "",
            static_cast<double>(rays) * 1e-6, static_cast<double>(r.shootRays) * 1e-6,
            static_cast<double>(r.denominatorRays) * 1e-6,
            static_cast<double>(r.gbufferRays) * 1e-6, static_cast<double>(r.gatherRays) * 1e-6,
            raySeconds > 0 ? static_cast<double>(rays) * 1e-6 / raySeconds : 0.0, r.seconds.load,
            r.seconds.shoot, r.seconds.denominators, r.seconds.gbuffer, r.seconds.gather,
            r.seconds.total);
        if (s.compensationRays > 0)
            std::fprintf(
                stderr,
                "  compensation: %d ray(s) per G-buffer sample, %llu chain points "
                "(%.2f per sample) in %.2f s\n",
                static_cast<int>(s.compensationRays),
                static_cast<unsigned long long>(r.compensationPoints),
                samples ? static_cast<double>(r.compensationPoints) / static_cast<double>(samples)
                        : 0.0,
                r.seconds.compensation);
        return 0;
    });
}

}  // namespace relume
