#include "relume/player/player.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <unordered_set>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "compact_kernel.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/core/memory.h"
#include "relume/core/stopwatch.h"
#include "relume/estimator/build_settings.h"
#include "relume/estimator/compensation.h"
#include "relume/estimator/estimator.h"
#include "relume/estimator/records.h"
#include "relume/scene/emission.h"
#include "relume/scene/error.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/limits.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "shadow_packets.h"

namespace relume {

// U's block means at one reduced-preview factor (combineReduced).
struct CachePlayer::CompactBlockMeans {
    int factor = 0;
    uint32_t side = 0;            // blocks per tile side: kTileSize / factor
    std::vector<size_t> offsets;  // per tile, into values
    // Per tile Ū (3·side² × rank, column j contiguous; row c·side² + b the
    // mean of channel c of U's rows over block b's pixels inside the image).
    std::vector<float> values;
};

// The compact part as the kernels read it (compact_kernel.h): the mapped
// binary16 factors in place, or for the scalar kernel decoded once to float.
struct CachePlayer::Compact {
    CompactKernel kernel = CompactKernel::Scalar;
    bool halves = false;
    std::vector<detail::CompactTileFactors16> tiles16;
    std::vector<detail::CompactTileFactors32> tiles32;
    std::vector<const uint32_t*> trees;  // per tile, into the mapped file
    std::vector<float> values;           // the float factors (tiles32)
    uint32_t maxRank = 0, maxColumns = 0;
    // The trees the factors hold: those of the cache when it was opened. Trees
    // after them (a live engine's, committed and adopted) are read exactly.
    size_t treeCount = 0;
    // Per thread: the tile's weights, planar (3 × maxColumns), and y (3 × maxRank).
    mutable tbb::enumerable_thread_specific<std::vector<float>> scratch;
    // Tile t's tree weights from the per-tree RGB `weightsRgb`, as three
    // planes (R, G, B) of its columns, into `w`.
    void planarWeights(uint32_t t, const std::vector<float>& weightsRgb, float* w) const {
        const size_t n = halves ? tiles16[t].columns : tiles32[t].columns;
        for (size_t i = 0; i < n; ++i) {
            const float* wi = weightsRgb.data() + 3 * size_t{trees[t][i]};
            w[i] = wi[0], w[n + i] = wi[1], w[2 * n + i] = wi[2];
        }
    }
    // U's block means for reduced previews (combineReduced), one per factor
    // asked for, made on first use and kept.
    mutable std::mutex blockMeansMutex;
    mutable std::vector<std::unique_ptr<const CompactBlockMeans>> blockMeans;
};

struct CachePlayer::Pool {
    explicit Pool(int threads)
        : arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency()) {}
    tbb::task_arena arena;
};

template <class F>
void CachePlayer::forEachRun(uint32_t tile, F&& f) const {
    for (const cache::TileRun& run : reader_->tile(tile))
        f(run.chunks, run.treeIndices, run.chunkCount);
    for (const MemoryBatch& batch : memoryTiles_) {
        const TileChunks& c = (*batch.tiles)[tile];
        if (!c.trees.empty())
            f(c.chunks.data(), c.trees.data(), static_cast<uint32_t>(c.trees.size()));
    }
}

void CachePlayer::runInPool(const std::function<void()>& job) const {
    pool_->arena.execute(job);
}

namespace {

glm::vec3 load3(const float* v) {
    return {v[0], v[1], v[2]};
}

void addInto(ImageRGB& to, const ImageRGB& from) {
    for (size_t i = 0; i < to.pixels.size(); ++i) to.pixels[i] += from.pixels[i];
}

// The mean of each factor × factor block of `image` (the blocks cut at the
// image's edge: the mean of their pixels inside), summed row by row.
ImageRGB blockMeans(const ImageRGB& image, int factor) {
    ImageRGB out((image.width + factor - 1) / factor, (image.height + factor - 1) / factor);
    tbb::parallel_for(0, out.height, [&](int y) {
        const int y1 = std::min(image.height, factor * (y + 1));
        for (int x = 0; x < out.width; ++x) {
            const int x1 = std::min(image.width, factor * (x + 1));
            glm::vec3 sum(0.0f);
            for (int v = factor * y; v < y1; ++v)
                for (int u = factor * x; u < x1; ++u)
                    sum += image.pixels[static_cast<size_t>(v) * static_cast<size_t>(image.width) +
                                        static_cast<size_t>(u)];
            out.at(x, y) = sum / static_cast<float>((y1 - factor * y) * (x1 - factor * x));
        }
    });
    return out;
}

// `count` distinct indices below n chosen by a fixed seed (all of them when
// n ≤ count), ascending: Floyd's sampling, so memory is O(count), never O(n).
std::vector<uint64_t> fixedSample(uint64_t n, uint64_t count, uint64_t seed) {
    std::vector<uint64_t> out;
    if (n <= count) {
        out.resize(n);
        std::iota(out.begin(), out.end(), uint64_t{0});
        return out;
    }
    std::unordered_set<uint64_t> chosen;
    uint64_t state = seed;
    for (uint64_t j = n - count; j < n; ++j) {
        state += 0x9e3779b97f4a7c15ull;  // splitmix64
        uint64_t z = state;
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
        z ^= z >> 31;
        const uint64_t t = z % (j + 1);
        chosen.insert(chosen.count(t) ? j : t);
    }
    out.assign(chosen.begin(), chosen.end());
    std::sort(out.begin(), out.end());
    return out;
}

std::string vecText(const float* v) {
    return fmt::format("({:g}, {:g}, {:g})", v[0], v[1], v[2]);
}

}  // namespace

CachePlayer::CachePlayer(const std::string& cacheDir, const PlayerOptions& options)
    : cacheDir_(cacheDir), options_(options) {
    cache::ReaderOptions ro;
    ro.verifyChecksums = options.verifyChecksums;
    reader_ = std::make_unique<cache::CacheReader>(cacheDir, ro);
    width_ = static_cast<int>(reader_->info().width);
    height_ = static_cast<int>(reader_->info().height);
    if (!reader_->isComplete())
        log::warn(cacheDir + ": the cache is incomplete (" +
                  std::to_string(reader_->tilesDone(reader_->layers().size() - 1)) + " of " +
                  std::to_string(reader_->tileCount()) +
                  " tiles of its last build); missing tiles play black. Rerun relume-precompute to "
                  "finish it");
    const BuildSettings settings =
        buildSettingsFromJson(reader_->manifest().layerSettings(0), cacheDir);
    std::string scenePath = options.scenePath;
    if (scenePath.empty()) {
        if (settings.scenePath.empty())
            throw FileError(cacheDir, "settings",
                            "the cache does not name its scene; give it with --scene");
        scenePath = settings.scenePath;
        if (!std::filesystem::exists(scenePath))
            throw FileError(cacheDir, "settings",
                            "its scene '" + scenePath + "' is not there; give it with --scene");
    }
    LoadOptions lo;
    lo.albedoOverride = settings.albedoOverride;
    scene_ = std::make_unique<Scene>(loadGltf(scenePath, lo));
    camera_ = estimator::cameraFromRecord(reader_->camera());
    const uint64_t hash = sceneHash(*scene_, camera_);
    if (hash != reader_->info().sceneHash)
        throw SceneError(scenePath, "scene",
                         fmt::format("scene hash {:016x} differs from the cache's {:016x}: the "
                                     "cache {} was built for another scene (or camera)",
                                     hash, reader_->info().sceneHash, cacheDir));
    // The player's own copies, sized by the cache: the keys, every tree's first
    // hit and D, and the per-tree RGB weights of a frame.
    const uint64_t treeCount = reader_->trees().size(), keyCount = reader_->keys().size();
    requireMemory(treeCount * (sizeof(TreeFirstHit) + 3 * sizeof(float)) + keyCount * sizeof(Key),
                  cacheDir, fmt::format("playing its {} trees of {} keys", treeCount, keyCount));
    keys_ = estimator::keysFromRecords(reader_->keys());
    for (size_t k = 0; k < keys_.size(); ++k) {
        const std::string why = unusableLight(keys_[k].light, scene_.get());
        if (!why.empty())
            throw FileError(
                cacheDir,
                "key " + std::to_string(k + 1) + " (KEYS record " + std::to_string(k) + ")", why);
    }
    trees_ = estimator::treesFromRecords(reader_->trees());
    setTreeEnergies({});
    tracer_ = std::make_unique<RayTracer>(*scene_);
    checkAgainstScene();
    pool_ = std::make_unique<Pool>(options.threads);
    {
        // The direct layer's samples: the G-buffer's, or the player's own.
        const int wanted = options.directSamplesPerPixel >= 0 ? options.directSamplesPerPixel
                                                              : settings.directSamplesPerPixel;
        const uint32_t stored = reader_->info().samplesPerPixel;
        directSpp_ = stored;
        // A surface cache's direct layer is the camera's (SurfaceFrames), never the texels'.
        if (wanted > 0 && static_cast<uint32_t>(wanted) != stored &&
            !reader_->manifest().surface()) {
            requireMemory(static_cast<uint64_t>(width()) * static_cast<uint64_t>(height()) *
                              static_cast<uint64_t>(wanted) *
                              (sizeof(GBufferSample) + sizeof(cache::GBufferSample)),
                          cacheDir, fmt::format("{} direct samples per pixel", wanted));
            GBuffer g;
            pool_->arena.execute([&] {
                g = renderGBuffer(*scene_, *tracer_, camera_, width(), height(), wanted,
                                  settings.seed ^ 0x646972656374ull);  // "direct"
            });
            directSamples_ = estimator::gbufferRecords(g);
            directSpp_ = static_cast<uint32_t>(wanted);
        }
    }
    if (settings.compensationRays > 0 && settings.clampDistance > 0) {
        auto gbuffer = reader_->gbuffer();
        // A surface cache's texels hold irradiance: the bake's chains start
        // with ρ_x = π (transport.h), and so do these.
        const bool irradiance = reader_->manifest().surface();
        pool_->arena.execute([&] {
            compensation_ = std::make_unique<Compensation>(buildCompensation(
                *scene_, *tracer_, gbuffer.size(),
                [&](size_t i, glm::vec3& p, glm::vec3& n, glm::vec3& a) {
                    const cache::GBufferSample& gs = gbuffer[i];
                    p = load3(gs.positionWorld), n = load3(gs.normalWorld);
                    a = irradiance ? glm::vec3(kPi) : load3(gs.albedo);
                    return (gs.flags & cache::kGBufferFlagHit) != 0;
                },
                static_cast<float>(settings.clampDistance), settings.compensationRays,
                settings.seed));
        });
        for (size_t i = 0; i + 1 < compensation_->begin.size(); ++i)
            if (compensation_->count(i) > 0)
                compensatedSamples_.push_back(static_cast<uint32_t>(i));
    }
    compactState_ = cache::CompactState::Absent;
    if (options.useCompact) loadCompact();
}

void CachePlayer::loadCompact() {
    compactFile_ = std::make_unique<cache::CompactFile>(cacheDir_, reader_->manifest());
    compactState_ = compactFile_->state();
    if (compactState_ == cache::CompactState::Stale) {
        log::warn(compactFile_->path() +
                  ": stale (built before the cache's images last changed: resumed or grown); "
                  "playing the exact combine. Rerun relume-compact to rebuild it");
        return;
    }
    if (compactState_ != cache::CompactState::Current) return;
    const cache::CompactView& view = compactFile_->view();
    auto c = std::make_unique<Compact>();
    c->kernel = options_.forceScalarCombine ? CompactKernel::Scalar : options_.compactKernel;
    if (!detail::compactKernelSupported(c->kernel))
        throw std::invalid_argument(std::string("the compact combine's kernel ") +
                                    detail::compactKernelName(c->kernel) +
                                    ": this CPU does not run it");
    if (c->kernel == CompactKernel::Best) c->kernel = detail::bestCompactKernel();
    c->halves = c->kernel != CompactKernel::Scalar;
    uint64_t values = 0;
    for (const cache::CompactTileEntry& e : view.tiles) {
        values += uint64_t{e.rank} * (cache::kCompactRows + uint64_t{e.columns});
        c->maxRank = std::max(c->maxRank, e.rank);
        c->maxColumns = std::max(c->maxColumns, e.columns);
    }
    if (!c->halves)
        requireMemory(values * sizeof(float), cacheDir_,
                      fmt::format("playing its compact part ({} factor values as float)", values));
    c->values.resize(c->halves ? 0 : values);
    size_t at = 0;
    for (uint32_t t = 0; t < view.tiles.size(); ++t) {
        const cache::CompactTileEntry& e = view.tiles[t];
        c->trees.push_back(view.trees(t));
        if (c->halves) {
            c->tiles16.push_back({e.rank, e.columns, view.sigma(t), view.u(t), view.vt(t)});
            continue;
        }
        detail::CompactTileFactors32 f{e.rank, e.columns, view.sigma(t), nullptr, nullptr};
        const uint64_t uCount = uint64_t{cache::kCompactRows} * e.rank,
                       vCount = uint64_t{e.rank} * e.columns;
        f.u = c->values.data() + at;
        for (uint64_t i = 0; i < uCount; ++i) c->values[at++] = cache::floatFromHalf(view.u(t)[i]);
        f.vt = c->values.data() + at;
        for (uint64_t i = 0; i < vCount; ++i) c->values[at++] = cache::floatFromHalf(view.vt(t)[i]);
        c->tiles32.push_back(f);
    }
    c->treeCount = reader_->trees().size();
    compact_ = std::move(c);
}

void CachePlayer::checkAgainstScene() const {
    const std::string file =
        (std::filesystem::path(reader_->directory()) / cache::kManifestFileName).string();
    auto corrupt = [&file](const std::string& element, const std::string& message) {
        throw cache::CorruptCacheError(file, element, cache::kNoOffset, message);
    };
    // Distances: δ = 10 ε = 1e-4 of the scene's size M (ε, ray_tracer.h). A
    // first hit is origin + t·dir in float, within a few ulp of M (≈ 1e-7 M)
    // of its triangle: δ is a thousand times that, and a point farther than
    // δ from every surface is no point the writer found.
    const float delta = 10.0f * tracer_->epsilon();
    if (!(delta > 0.0f)) return;  // a scene without extent: nothing to measure against
    // Whether a surface lies within δ of p: one crosses the segment through p
    // along n, δ either side, or, when that misses (p on the boundary edge of
    // a mesh, where a ray exactly along the edge may miss both sides), one of
    // the 8 parallel segments δ/2 away around it.
    auto surfaceAt = [&](const glm::vec3& p, const glm::vec3& n, Hit& hit) {
        const glm::vec3 u = glm::normalize(n);
        hit = tracer_->intersect(p + delta * u, -u, 2.0f * delta);
        if (hit.found) return true;
        glm::vec3 t, b;
        orthonormalBasis(u, t, b);
        const float side = 0.5f * delta, diagonal = side * 0.70710678f;
        const glm::vec3 around[8] = {side * t,
                                     -side * t,
                                     side * b,
                                     -side * b,
                                     diagonal * (t + b),
                                     diagonal * (t - b),
                                     -diagonal * (t + b),
                                     -diagonal * (t - b)};
        for (int i = 0; i < 8 && !hit.found; ++i)
            hit = tracer_->intersect(p + around[i] + delta * u, -u, 2.0f * delta);
        return hit.found;
    };

    // Trees: x1 on a surface, D the keys' sum there.
    const uint64_t keyTermBudget = uint64_t{1} << 20;
    const uint64_t treeCount = std::clamp<uint64_t>(
        keyTermBudget / std::max<uint64_t>(keys_.size(), 1), 16, kSceneCheckTrees);
    std::vector<Ray> rays;
    std::vector<double> terms;
    for (const uint64_t t : fixedSample(trees_.size(), treeCount, 0x7472656573ull)) {  // "trees"
        const TreeFirstHit& tree = trees_[t];
        if (!tree.hit) continue;
        const cache::TreeRecord& record = reader_->trees()[t];
        const std::string element = fmt::format("tree {}", t);
        Hit hit;
        if (!surfaceAt(tree.x1, tree.n1, hit))
            corrupt(element, fmt::format("x1 {} lies on no surface of the scene: none within "
                                         "{:g} of it (along n1 {})",
                                         vecText(record.x1World), delta, vecText(record.n1World)));
        // D = Σ_k n_k pl_k g_k over the keys that see x1, exactly as the
        // precompute sums it (estimator::denominators).
        rays.clear();
        terms.clear();
        for (const Key& key : keys_) {
            const double term = estimator::keyTerm(key, tree.x1, tree.n1);
            if (!(term > 0.0)) continue;
            rays.push_back(tracer_->shadowRay(tree.x1, tree.n1, key.light.positionWorld));
            terms.push_back(term);
        }
        if (!rays.empty()) tracer_->occludedStream(rays.data(), rays.size(), true);
        double sum = 0.0;
        for (size_t k = 0; k < rays.size(); ++k)
            if (rays[k].tfar >= 0.0f) sum += terms[k];
        auto agrees = [&](double expected) {
            return std::abs(tree.denominator - expected) <=
                   kSceneCheckDenominatorTolerance * std::max(tree.denominator, expected);
        };
        bool ok = agrees(sum);
        for (size_t k = 0; !ok && k < rays.size(); ++k)  // one shadow ray decided otherwise
            ok = agrees(rays[k].tfar >= 0.0f ? std::max(0.0, sum - terms[k]) : sum + terms[k]);
        if (!ok)
            corrupt(element,
                    fmt::format("D is {:.9g} but the cache's {} keys give {:.9g} at its x1 {} "
                                "in the scene: the tree or a key was altered (relative "
                                "difference {:.2g}, tolerance {:g})",
                                tree.denominator, keys_.size(), sum, vecText(record.x1World),
                                std::abs(tree.denominator - sum) / std::max(tree.denominator, sum),
                                kSceneCheckDenominatorTolerance));
    }

    // G-buffer samples: in their own pixel, on a surface, with its albedo. A
    // surface cache's texels: on a surface (they are no camera's pixels, and
    // a texel at a chart's edge may lie on the edge of two materials).
    const bool surface = reader_->manifest().surface();
    const int w = width(), h = height();
    const uint32_t spp = reader_->info().samplesPerPixel;
    const glm::dmat3 cameraFromWorld = glm::inverse(glm::dmat3(camera_.worldFromCamera));
    double inverseNorm = 0.0;  // Frobenius, ≥ the spectral norm: how far errors may stretch
    for (int c = 0; c < 3; ++c) inverseNorm += glm::dot(cameraFromWorld[c], cameraFromWorld[c]);
    inverseNorm = std::sqrt(inverseNorm);
    const double tanHalf = std::tan(0.5 * static_cast<double>(camera_.yfovRad));
    const double aspect = static_cast<double>(w) / static_cast<double>(h);
    const glm::dvec3 eye(camera_.eyeWorld);
    const double eyeMax = std::max({std::abs(eye.x), std::abs(eye.y), std::abs(eye.z)});
    const auto gbuffer = reader_->gbuffer();
    for (const uint64_t i :
         fixedSample(gbuffer.size(), kSceneCheckGBufferSamples, 0x67627566ull)) {  // "gbuf"
        const cache::GBufferSample& g = gbuffer[i];
        if (!(g.flags & cache::kGBufferFlagHit)) continue;
        const std::string element = fmt::format("G-buffer sample {}", i);
        const glm::vec3 p = load3(g.positionWorld), n = load3(g.normalWorld);
        // The inverse of Camera::rayDirection. The writer's ray direction
        // carries a few float ulp (1e-6 rad, generous) and p = eye + t·dir a
        // few ulp of |p| and |eye|; both, seen from the camera, in pixels.
        const glm::dvec3 offset = glm::dvec3(p) - eye;
        const double distance = glm::length(offset);
        const double pMax = std::max(
            {std::abs(offset.x + eye.x), std::abs(offset.y + eye.y), std::abs(offset.z + eye.z)});
        const double angle = 1e-6 + 2.5e-7 * (pMax + eyeMax) / std::max(distance, 1e-300);
        const glm::dvec3 d = cameraFromWorld * offset;
        const uint64_t pixel = i / spp;
        const double px = static_cast<double>(pixel % static_cast<uint64_t>(w));
        const double py = static_cast<double>(pixel / static_cast<uint64_t>(w));
        if (angle < 0.1 && !surface) {  // else p is too close to the eye to say where it is seen
            if (!(d.z < 0.0))
                corrupt(element, fmt::format("position {} lies behind the camera",
                                             vecText(g.positionWorld)));
            const double X = d.x / -d.z, Y = d.y / -d.z;
            const double x = (X / (tanHalf * aspect) + 1.0) * 0.5 * w;
            const double y = (1.0 - Y / tanHalf) * 0.5 * h;
            const double tolerance =
                0.01 + 1e-6 * std::max(w, h) +
                angle * inverseNorm * (1.0 + X * X + Y * Y) * 0.5 * h / tanHalf;
            if (!(x >= px - tolerance && x <= px + 1.0 + tolerance && y >= py - tolerance &&
                  y <= py + 1.0 + tolerance))
                corrupt(element,
                        fmt::format("position {} is seen at ({:.3f}, {:.3f}) in the image, not in "
                                    "its own pixel ({}, {})",
                                    vecText(g.positionWorld), x, y, px, py));
        }
        Hit hit;
        if (!surfaceAt(p, n, hit))
            corrupt(element, fmt::format("position {} lies on no surface of the scene: none "
                                         "within {:g} of it (along its normal {})",
                                         vecText(g.positionWorld), delta, vecText(g.normalWorld)));
        // An untextured surface has one albedo: the writer stored exactly it.
        // (A texture looked up a float rounding away may give another texel:
        // not checked.) At an edge between two materials the ray along the
        // normal may find the other triangle: then the camera's ray decides.
        auto albedoOf = [&](const Hit& at, glm::vec3& albedo) {
            const Material& m = scene_->materials[scene_->materialOfTriangle[at.triangle]];
            if (m.baseColorTexture >= 0) return false;
            albedo = scene_->albedo(at.triangle, at.b1, at.b2);
            return true;
        };
        auto same = [&](const glm::vec3& a) {
            return glm::all(glm::lessThanEqual(glm::abs(a - load3(g.albedo)), glm::vec3(1e-6f)));
        };
        glm::vec3 expected;
        if (!surface && albedoOf(hit, expected) && !same(expected)) {
            Hit seen;
            if (distance > 0.0)
                seen = tracer_->intersect(camera_.eyeWorld, glm::vec3(offset / distance));
            glm::vec3 other;
            if (!(seen.found &&
                  std::abs(static_cast<double>(seen.t) - distance) <= static_cast<double>(delta) &&
                  albedoOf(seen, other) && same(other)))
                corrupt(element,
                        fmt::format("albedo {} is not the scene's ({:g}, {:g}, {:g}) at its "
                                    "position {} (an untextured surface)",
                                    vecText(g.albedo), expected.x, expected.y, expected.z,
                                    vecText(g.positionWorld)));
        }
    }
}

CachePlayer::~CachePlayer() = default;

int CachePlayer::width() const {
    return width_;
}
int CachePlayer::height() const {
    return height_;
}

std::vector<PunctualLight> CachePlayer::keyLights() const {
    std::vector<PunctualLight> lights;
    for (const Key& k : keys_) lights.push_back(k.light);
    return lights;
}

std::vector<float> CachePlayer::weights(const std::vector<PunctualLight>& lights) const {
    return *memoWeights(lights);
}

namespace {

bool sameLights(const std::vector<PunctualLight>& a, const std::vector<PunctualLight>& b);

// The memo entry of `lights` in `memo` (most recent last), moved to the end;
// a fresh one there (the oldest dropped beyond kLightSetMemo) when absent.
template <class Entry>
Entry& memoEntry(std::vector<Entry>& memo, const std::vector<PunctualLight>& lights) {
    auto at = std::find_if(memo.begin(), memo.end(),
                           [&](const Entry& e) { return sameLights(e.lights, lights); });
    if (at == memo.end()) {
        if (memo.size() >= kLightSetMemo) memo.erase(memo.begin());
        memo.push_back(Entry{lights, nullptr, nullptr});
    } else {
        std::rotate(at, at + 1, memo.end());
    }
    return memo.back();
}

}  // namespace

std::shared_ptr<const std::vector<float>> CachePlayer::memoWeights(
    const std::vector<PunctualLight>& lights) const {
    {
        std::lock_guard<std::mutex> lock(memoMutex_);
        LightSetMemo& e = memoEntry(memo_, lights);
        if (e.weights) return e.weights;
    }
    auto w = std::make_shared<std::vector<float>>();
    pool_->arena.execute([&] { *w = estimator::balanceWeights(trees_, lights, *tracer_); });
    std::lock_guard<std::mutex> lock(memoMutex_);
    LightSetMemo& e = memoEntry(memo_, lights);
    if (!e.weights) e.weights = std::move(w);
    return e.weights;
}

std::vector<double> CachePlayer::coverages(const std::vector<PunctualLight>& lights) const {
    {
        std::lock_guard<std::mutex> lock(memoMutex_);
        LightSetMemo& e = memoEntry(memo_, lights);
        if (e.coverage) return *e.coverage;
    }
    auto c = std::make_shared<std::vector<double>>();
    for (const PunctualLight& l : lights) c->push_back(coverage(l));
    std::lock_guard<std::mutex> lock(memoMutex_);
    LightSetMemo& e = memoEntry(memo_, lights);
    if (!e.coverage) e.coverage = std::move(c);
    return *e.coverage;
}

ImageRGB CachePlayer::combine(const std::vector<float>& weightsRgb, FrameTiming* timing) const {
    return compact_ ? combineCompact(weightsRgb, timing) : combineExact(weightsRgb, timing);
}

CompactKernel CachePlayer::compactKernel() const {
    return compact_ ? compact_->kernel : CompactKernel::Scalar;
}

ImageRGB CachePlayer::combineCompact(const std::vector<float>& weightsRgb,
                                     FrameTiming* timing) const {
    if (!compact_) throw std::logic_error("combineCompact: the player has no compact part");
    const Compact& c = *compact_;
    ImageRGB image(width(), height());
    const uint32_t tiles = reader_->tileCount();
    const size_t scratchSize = 3 * size_t{c.maxColumns} + 3 * size_t{c.maxRank};
    const cache::SimdPath path =
        options_.forceScalarCombine ? cache::SimdPath::Scalar : cache::bestSimdPath();
    const bool grown = treeCount() > c.treeCount;
    Stopwatch start;
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<uint32_t>(0, tiles, 1), [&](const tbb::blocked_range<uint32_t>& r) {
                std::vector<float>& scratch = c.scratch.local();
                if (scratch.size() < scratchSize) scratch.resize(scratchSize);
                alignas(64) float acc[cache::kCompactRows];
                for (uint32_t t = r.begin(); t < r.end(); ++t) {
                    float* w = scratch.data();  // 3 planes of the tile's columns
                    float* y = scratch.data() + 3 * size_t{c.maxColumns};
                    c.planarWeights(t, weightsRgb, w);
                    switch (c.kernel) {
                        case CompactKernel::Avx512:
                            detail::compactTileAvx512(c.tiles16[t], w, y, acc);
                            break;
                        case CompactKernel::Avx2:
                            detail::compactTileAvx2(c.tiles16[t], w, y, acc);
                            break;
                        case CompactKernel::F16c:
                            detail::compactTileF16c(c.tiles16[t], w, y, acc);
                            break;
                        default:
                            detail::compactTileScalar(c.tiles32[t], w, y, acc);
                    }
                    // Trees added since the factors (in memory, or in layers the
                    // player adopted) are not in them: their images as they are.
                    // Without such trees the tile's runs are not walked at all:
                    // the reader verifies a run's checksum on its first access,
                    // which on a cache's first compact frame would read every
                    // image the factors replace (4.2 GB on the 12,800-tree cache).
                    if (grown)
                        forEachRun(
                            t, [&](const uint8_t* run, const uint32_t* runTrees, uint32_t count) {
                                if (count > 0 && runTrees[0] >= c.treeCount)
                                    cache::accumulateRgbeRun(run, runTrees, count,
                                                             weightsRgb.data(), acc, path);
                            });
                    cache::TileRect rect = reader_->tileRect(t);
                    for (uint32_t yy = 0; yy < rect.height; ++yy)
                        for (uint32_t x = 0; x < rect.width; ++x) {
                            uint32_t p = yy * cache::kTileSize + x;
                            image.at(static_cast<int>(rect.x0 + x),
                                     static_cast<int>(rect.y0 + yy)) =
                                glm::vec3(acc[p], acc[cache::kPixelsPerTile + p],
                                          acc[2 * cache::kPixelsPerTile + p]);
                        }
                }
            });
    });
    if (timing) {
        timing->combine = start.seconds();
        timing->chunksRead = 0;
        timing->compact = true;
    }
    return image;
}

const CachePlayer::CompactBlockMeans* CachePlayer::reducedPreviewMeans(int factor) const {
    const Compact& c = *compact_;
    const uint32_t tiles = reader_->tileCount();
    const CompactBlockMeans* means = nullptr;
    {
        std::lock_guard<std::mutex> lock(c.blockMeansMutex);
        for (const auto& m : c.blockMeans)
            if (m->factor == factor) means = m.get();
        if (!means) {
            auto m = std::make_unique<CompactBlockMeans>();
            m->factor = factor;
            m->side = cache::kTileSize / static_cast<uint32_t>(factor);
            const size_t blocks = size_t{m->side} * m->side;
            size_t at = 0;
            for (uint32_t t = 0; t < tiles; ++t) {
                m->offsets.push_back(at);
                at += 3 * blocks * (c.halves ? c.tiles16[t].rank : c.tiles32[t].rank);
            }
            m->values.assign(at, 0.0f);
            const uint32_t f = static_cast<uint32_t>(factor);
            pool_->arena.execute([&] {
                tbb::parallel_for(uint32_t{0}, tiles, [&](uint32_t t) {
                    const uint32_t rank = c.halves ? c.tiles16[t].rank : c.tiles32[t].rank;
                    const cache::TileRect rect = reader_->tileRect(t);
                    float* out = m->values.data() + m->offsets[t];
                    alignas(64) float column[cache::kCompactRows];
                    float rows[cache::kTileSize];
                    for (uint32_t j = 0; j < rank; ++j) {
                        const size_t first = size_t{j} * cache::kCompactRows;
                        const float* u = c.tiles32.empty() ? column : c.tiles32[t].u + first;
                        if (c.halves)
                            detail::floatsFromHalves(c.tiles16[t].u + first, cache::kCompactRows,
                                                     column);
                        for (uint32_t ch = 0; ch < 3; ++ch) {
                            float* mean = out + (size_t{j} * 3 + ch) * blocks;
                            const float* plane = u + size_t{ch} * cache::kPixelsPerTile;
                            // Per block row: its f pixel rows added (in double
                            // only past float's 24 bits: a few binary16 values
                            // of one column add exactly in float but for their
                            // spread), then each block's f columns. Blocks
                            // outside the image stay 0 and are never read.
                            for (uint32_t by = 0; by * f < rect.height; ++by) {
                                const uint32_t y0 = by * f, y1 = std::min(rect.height, y0 + f);
                                std::fill(rows, rows + cache::kTileSize, 0.0f);
                                for (uint32_t y = y0; y < y1; ++y)
                                    for (uint32_t x = 0; x < cache::kTileSize; ++x)
                                        rows[x] += plane[y * cache::kTileSize + x];
                                for (uint32_t bx = 0; bx * f < rect.width; ++bx) {
                                    const uint32_t x0 = bx * f, x1 = std::min(rect.width, x0 + f);
                                    double sum = 0;
                                    for (uint32_t x = x0; x < x1; ++x)
                                        sum += static_cast<double>(rows[x]);
                                    mean[by * m->side + bx] =
                                        static_cast<float>(sum / ((x1 - x0) * (y1 - y0)));
                                }
                            }
                        }
                    }
                });
            });
            means = m.get();
            c.blockMeans.push_back(std::move(m));
        }
    }
    return means;
}

bool CachePlayer::prepareReducedPreview(int factor) const {
    if (!(compact_ && factor > 1 && cache::kTileSize % factor == 0 &&
          treeCount() == compact_->treeCount))
        return false;
    reducedPreviewMeans(factor);
    return true;
}

ImageRGB CachePlayer::combineReduced(const std::vector<float>& weightsRgb, int factor,
                                     FrameTiming* timing) const {
    // The block mean of the compact combine U · y over a block's pixels is
    // Ū · y, Ū the mean of U's rows over them (linear): per tile the same y
    // (σ ⊙ Vᵀ w, the kernel's first stage) and 1/factor² of U's products.
    // Where blocks would straddle tiles, trees were added since the factors,
    // or the cache plays exactly: the whole combine, then its block means.
    if (!prepareReducedPreview(factor)) {
        const ImageRGB full = combine(weightsRgb, timing);
        ImageRGB out;
        pool_->arena.execute([&] { out = blockMeans(full, factor); });
        return out;
    }
    const Compact& c = *compact_;
    Stopwatch start;
    const uint32_t tiles = reader_->tileCount();
    const CompactBlockMeans* means = reducedPreviewMeans(factor);
    ImageRGB image((width() + factor - 1) / factor, (height() + factor - 1) / factor);
    const size_t scratchSize = 3 * size_t{c.maxColumns} + 3 * size_t{c.maxRank};
    const uint32_t side = means->side;
    const size_t blocks = size_t{side} * side;
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<uint32_t>(0, tiles, 1), [&](const tbb::blocked_range<uint32_t>& r) {
                std::vector<float>& scratch = c.scratch.local();
                if (scratch.size() < scratchSize) scratch.resize(scratchSize);
                // 3 planes of at most 16 × 16 blocks (factor ≥ 2).
                float acc[3 * cache::kPixelsPerTile / 4];
                for (uint32_t t = r.begin(); t < r.end(); ++t) {
                    const uint32_t rank = c.halves ? c.tiles16[t].rank : c.tiles32[t].rank;
                    float* w = scratch.data();
                    float* y = scratch.data() + 3 * size_t{c.maxColumns};
                    c.planarWeights(t, weightsRgb, w);
                    switch (c.kernel) {
                        case CompactKernel::Avx512:
                            detail::compactCoefficientsAvx512(c.tiles16[t], w, y);
                            break;
                        case CompactKernel::Avx2:
                            detail::compactCoefficientsAvx2(c.tiles16[t], w, y);
                            break;
                        case CompactKernel::F16c:
                            detail::compactCoefficientsF16c(c.tiles16[t], w, y);
                            break;
                        default:
                            detail::compactCoefficientsScalar(c.tiles32[t], w, y);
                    }
                    std::fill(acc, acc + 3 * blocks, 0.0f);
                    const float* ubar = means->values.data() + means->offsets[t];
                    for (uint32_t j = 0; j < rank; ++j)
                        for (uint32_t ch = 0; ch < 3; ++ch) {
                            const float yc = y[ch * rank + j];
                            const float* column = ubar + (size_t{j} * 3 + ch) * blocks;
                            float* out = acc + ch * blocks;
                            for (size_t b = 0; b < blocks; ++b) out[b] += column[b] * yc;
                        }
                    const cache::TileRect rect = reader_->tileRect(t);
                    const uint32_t wide = (rect.width + static_cast<uint32_t>(factor) - 1) /
                                          static_cast<uint32_t>(factor),
                                   high = (rect.height + static_cast<uint32_t>(factor) - 1) /
                                          static_cast<uint32_t>(factor);
                    for (uint32_t by = 0; by < high; ++by)
                        for (uint32_t bx = 0; bx < wide; ++bx) {
                            const size_t b = size_t{by} * side + bx;
                            image.at(
                                static_cast<int>(rect.x0 / static_cast<uint32_t>(factor) + bx),
                                static_cast<int>(rect.y0 / static_cast<uint32_t>(factor) + by)) =
                                glm::vec3(acc[b], acc[blocks + b], acc[2 * blocks + b]);
                        }
                }
            });
    });
    if (timing) {
        timing->combine = start.seconds();
        timing->chunksRead = 0;
        timing->compact = true;
    }
    return image;
}

ImageRGB CachePlayer::combineExact(const std::vector<float>& weightsRgb,
                                   FrameTiming* timing) const {
    const int w = width(), h = height();
    ImageRGB image(w, h);
    const uint32_t tiles = reader_->tileCount();
    std::atomic<uint64_t> chunks{0};
    const cache::SimdPath path =
        options_.forceScalarCombine ? cache::SimdPath::Scalar : cache::bestSimdPath();
    Stopwatch start;
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<uint32_t>(0, tiles, 1), [&](const tbb::blocked_range<uint32_t>& r) {
                alignas(64) float acc[3 * cache::kPixelsPerTile];
                uint64_t local = 0;
                for (uint32_t t = r.begin(); t < r.end(); ++t) {
                    std::fill(std::begin(acc), std::end(acc), 0.0f);
                    forEachRun(t, [&](const uint8_t* run, const uint32_t* trees, uint32_t count) {
                        local += cache::accumulateRgbeRun(run, trees, count, weightsRgb.data(), acc,
                                                          path);
                    });
                    cache::TileRect rect = reader_->tileRect(t);
                    for (uint32_t y = 0; y < rect.height; ++y)
                        for (uint32_t x = 0; x < rect.width; ++x) {
                            uint32_t p = y * cache::kTileSize + x;
                            image.at(static_cast<int>(rect.x0 + x), static_cast<int>(rect.y0 + y)) =
                                glm::vec3(acc[p], acc[cache::kPixelsPerTile + p],
                                          acc[2 * cache::kPixelsPerTile + p]);
                        }
                }
                chunks += local;
            });
    });
    if (timing) {
        timing->combine = start.seconds();
        timing->chunksRead = chunks.load();
    }
    return image;
}

namespace {

// Two lights that light the scene alike (the name aside).
bool sameLight(const PunctualLight& a, const PunctualLight& b) {
    return a.type == b.type && a.positionWorld == b.positionWorld &&
           a.directionWorld == b.directionWorld && a.intensityWattsPerSr == b.intensityWattsPerSr &&
           a.innerConeRad == b.innerConeRad && a.outerConeRad == b.outerConeRad;
}

bool sameLights(const std::vector<PunctualLight>& a, const std::vector<PunctualLight>& b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), sameLight);
}

// o_p of the direct layer's rotation (player.h, directPreview): splitmix64 of
// the pixel index, reduced to [0, S) (the bias of the reduction, S / 2^64, is
// nil for any S a cache holds).
uint32_t sampleRotation(uint64_t pixel, uint32_t samplesPerPixel) {
    uint64_t z = (pixel ^ 0x726f74617465ull) + 0x9e3779b97f4a7c15ull;  // "rotate"
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return static_cast<uint32_t>(z % samplesPerPixel);
}

}  // namespace

ImageRGB CachePlayer::direct(const std::vector<PunctualLight>& lights) const {
    {
        std::lock_guard<std::mutex> lock(directMutex_);
        if (directImage_ && sameLights(lights, directLights_)) return *directImage_;
    }
    auto image = std::make_shared<ImageRGB>(width(), height());
    accumulateDirect(lights, 0, directSpp_, 1.0f / static_cast<float>(directSpp_), *image);
    std::lock_guard<std::mutex> lock(directMutex_);
    directLights_ = lights;
    directImage_ = image;
    return *image;
}

ImageRGB CachePlayer::directPreview(const std::vector<PunctualLight>& lights,
                                    uint64_t frameNumber) const {
    ImageRGB image(width(), height());
    const auto j = static_cast<uint32_t>(frameNumber % directSpp_);
    accumulateDirect(lights, j, j + 1, 1.0f, image);
    return image;
}

ImageRGB CachePlayer::DirectRefinement::image() const {
    if (samples == 0 || samplesPerPixel == 0 || final()) return sum;
    ImageRGB out = sum;
    const float scale = static_cast<float>(samplesPerPixel) / static_cast<float>(samples);
    for (glm::vec3& p : out.pixels) p *= scale;
    return out;
}

bool CachePlayer::refineDirect(const std::vector<PunctualLight>& lights, uint32_t count,
                               DirectRefinement& r) const {
    if (r.samplesPerPixel != directSpp_ || r.sum.width != width() || r.sum.height != height() ||
        !sameLights(lights, r.lights) || r.samples > directSpp_) {
        r.lights = lights;
        r.samples = 0;
        r.samplesPerPixel = directSpp_;
        r.sum = ImageRGB(width(), height());
    }
    const uint32_t end = r.samples + std::min(count, directSpp_ - r.samples);
    if (end > r.samples) {
        accumulateDirect(lights, r.samples, end, 1.0f / static_cast<float>(directSpp_), r.sum);
        r.samples = end;
        if (r.final()) {
            auto image = std::make_shared<const ImageRGB>(r.sum);
            std::lock_guard<std::mutex> lock(directMutex_);
            directLights_ = lights;
            directImage_ = std::move(image);
        }
    }
    return r.final();
}

void CachePlayer::accumulateDirect(const std::vector<PunctualLight>& lights, uint32_t jBegin,
                                   uint32_t jEnd, float scale, ImageRGB& sum, int factor,
                                   int offsetX, int offsetY) const {
    // sum's pixel (x, y) is the image's pixel (factor x + offsetX, factor y +
    // offsetY), clamped to the image.
    const int w = sum.width, h = sum.height, imageW = width(), imageH = height();
    const cache::GBufferSample* gbuffer =
        directSamples_.empty() ? reader_->gbuffer().data() : directSamples_.data();
    const uint32_t spp = directSpp_;
    const float termScale = kInvPi * scale;
    const RayTracer& tracer = *tracer_;
    // Blocks of 4 × 4 pixels, one (j, light) at a time: a packet's rays leave
    // neighbouring points for one light, the most coherent set there is. A
    // task is a row of blocks (4 image rows), as many as the pool needs.
    constexpr int kBlock = 4;
    const int blockRows = (h + kBlock - 1) / kBlock;
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<int>(0, blockRows, 1), [&](const tbb::blocked_range<int>& rows) {
                playerdetail::ShadowPackets packets(tracer, sum);
                uint32_t rotation[kBlock * kBlock];
                size_t source[kBlock * kBlock] = {};  // the image's pixel of each of the block's
                for (int by = rows.begin(); by < rows.end(); ++by) {
                    const int y0 = by * kBlock, y1 = std::min(h, y0 + kBlock);
                    for (int x0 = 0; x0 < w; x0 += kBlock) {
                        const int x1 = std::min(w, x0 + kBlock);
                        for (int y = y0; y < y1; ++y)
                            for (int x = x0; x < x1; ++x)
                                source[(y - y0) * kBlock + (x - x0)] =
                                    static_cast<size_t>(
                                        std::min(imageH - 1, factor * y + offsetY)) *
                                        static_cast<size_t>(imageW) +
                                    static_cast<size_t>(std::min(imageW - 1, factor * x + offsetX));
                        for (int i = 0; i < kBlock * kBlock; ++i)
                            rotation[i] = sampleRotation(source[i], spp);
                        for (uint32_t j = jBegin; j < jEnd; ++j)
                            for (const PunctualLight& light : lights)
                                for (int y = y0; y < y1; ++y)
                                    for (int x = x0; x < x1; ++x) {
                                        const size_t pixel =
                                            static_cast<size_t>(y) * static_cast<size_t>(w) +
                                            static_cast<size_t>(x);
                                        const int b = (y - y0) * kBlock + (x - x0);
                                        uint32_t k = rotation[b] + j;
                                        if (k >= spp) k -= spp;
                                        const cache::GBufferSample& s =
                                            gbuffer[source[b] * spp + k];
                                        if (!(s.flags & cache::kGBufferFlagHit)) continue;
                                        const glm::vec3 p = load3(s.positionWorld),
                                                        n = load3(s.normalWorld);
                                        const glm::vec3 irradiance = light.irradianceAt(p, n);
                                        // ≥ 0 by construction: skip the black ones.
                                        if (!(irradiance.x > 0.0f || irradiance.y > 0.0f ||
                                              irradiance.z > 0.0f))
                                            continue;
                                        // The sample faces the light: the ray leaves on the n side.
                                        packets.add(tracer.shadowRay(p, n, light.positionWorld),
                                                    pixel,
                                                    irradiance * termScale * load3(s.albedo));
                                    }
                    }
                }
            });
    });
}

uint64_t CachePlayer::compensationPoints() const {
    return compensation_ ? compensation_->points.size() : 0;
}

ImageRGB CachePlayer::compensation(const std::vector<PunctualLight>& lights) const {
    ImageRGB image(width(), height());
    if (!compensation_ || compensatedSamples_.empty()) return image;
    const Compensation& c = *compensation_;
    const uint32_t spp = reader_->info().samplesPerPixel;
    const float invSpp = 1.0f / static_cast<float>(spp);
    const RayTracer& tracer = *tracer_;
    // Chunks of samples write disjoint pixel ranges only if they split at pixel
    // boundaries: samples are pixel-major, so a chunk ends where a pixel ends.
    std::vector<size_t> cuts{0};
    for (size_t i = 1024; i < compensatedSamples_.size(); i += 1024) {
        while (i < compensatedSamples_.size() &&
               compensatedSamples_[i] / spp == compensatedSamples_[i - 1] / spp)
            ++i;
        if (i < compensatedSamples_.size()) cuts.push_back(i);
    }
    cuts.push_back(compensatedSamples_.size());
    pool_->arena.execute([&] {
        tbb::parallel_for(size_t{0}, cuts.size() - 1, [&](size_t chunk) {
            playerdetail::ShadowPackets packets(tracer, image);
            for (const PunctualLight& light : lights)
                for (size_t k = cuts[chunk]; k < cuts[chunk + 1]; ++k) {
                    const uint32_t sample = compensatedSamples_[k];
                    const CompensationPoint* p = c.of(sample);
                    for (uint32_t j = 0; j < c.count(sample); ++j) {
                        const glm::vec3 irradiance = light.irradianceAt(p[j].position, p[j].normal);
                        if (maxComponent(irradiance) <= 0.0f) continue;
                        packets.add(
                            tracer.shadowRay(p[j].position, p[j].normal, light.positionWorld),
                            sample / spp,
                            irradiance * p[j].throughput * p[j].albedo * (kInvPi * invSpp));
                    }
                }
        });
    });
    return image;
}

double CachePlayer::coverage(const PunctualLight& light, uint64_t seed) const {
    const RayTracer& tracer = *tracer_;
    Rng rng(seed, 0x636f76ull);  // "cov"
    // The directions in the seed's order, then the probes in parallel: the
    // counts are integers, so any split gives the same estimate.
    std::vector<glm::vec3> dirs(static_cast<size_t>(std::max(options_.coverageProbes, 0)));
    for (glm::vec3& dir : dirs)
        dir = sampleEmission(light, rng.uniform(), rng.uniform(), rng.uniform());
    std::atomic<int> hits{0}, covered{0};
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, dirs.size(), 16),
            [&](const tbb::blocked_range<size_t>& r) {
                int h = 0, c = 0;
                for (size_t i = r.begin(); i < r.end(); ++i) {
                    const glm::vec3& dir = dirs[i];
                    const Hit hit = tracer.intersect(light.positionWorld, dir);
                    if (!hit.found) continue;  // leaves the scene: lit nothing, so nothing to miss
                    ++h;
                    const glm::vec3 x = light.positionWorld + hit.t * dir;
                    const glm::vec3 n = glm::dot(hit.geometricNormal, dir) < 0.0f
                                            ? hit.geometricNormal
                                            : -hit.geometricNormal;
                    c += estimator::covered(x, n, keys_, tracer);
                }
                hits += h, covered += c;
            });
    });
    return hits ? static_cast<double>(covered.load()) / hits.load() : 1.0;
}

void CachePlayer::requireFinite(const Frame& f) const {
    // Checked in parallel in the pool (a 1280 × 720 frame's two layers are
    // 5.5 M values); the serial pass below runs only to name the first.
    std::atomic<bool> bad{false};
    pool_->arena.execute([&] {
        for (const ImageRGB* image : {&f.direct, &f.indirect})
            tbb::parallel_for(
                tbb::blocked_range<size_t>(0, image->pixels.size(), 1 << 14),
                [&](const tbb::blocked_range<size_t>& r) {
                    for (size_t i = r.begin(); i < r.end(); ++i) {
                        const glm::vec3& p = image->pixels[i];
                        if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z))) {
                            bad = true;
                            return;
                        }
                    }
                });
    });
    if (!bad) return;
    for (const ImageRGB* image : {&f.direct, &f.indirect})
        for (size_t i = 0; i < image->pixels.size(); ++i) {
            const glm::vec3& p = image->pixels[i];
            if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) continue;
            const int x = static_cast<int>(i % static_cast<size_t>(image->width)),
                      y = static_cast<int>(i / static_cast<size_t>(image->width));
            const int tile = y / static_cast<int>(cache::kTileSize) *
                                 static_cast<int>((reader_->info().width + cache::kTileSize - 1) /
                                                  cache::kTileSize) +
                             x / static_cast<int>(cache::kTileSize);
            throw FileError(cacheDir_, fmt::format("tile {} pixel ({}, {})", tile, x, y),
                            fmt::format("the {} layer is not finite there ({}, {}, {}): the "
                                        "cache's values overflow once weighted",
                                        image == &f.direct ? "direct" : "indirect", p.x, p.y, p.z));
        }
}

Frame CachePlayer::render(const std::vector<PunctualLight>& lights) {
    const Stopwatch frameStart;
    const std::shared_ptr<const std::vector<float>> w = memoWeights(lights);
    return frameFromWeights(lights, *w, frameStart.seconds(), frameStart);
}

Frame CachePlayer::renderPreview(const std::vector<PunctualLight>& lights, uint64_t frameNumber) {
    const Stopwatch frameStart;
    const std::shared_ptr<const std::vector<float>> w = memoWeights(lights);
    return frameFromWeights(
        lights, *w, frameStart.seconds(), frameStart,
        [&] { return directPreview(lights, frameNumber); }, false);
}

Frame CachePlayer::renderPreview(const std::vector<PunctualLight>& lights, uint64_t frameNumber,
                                 int factor) {
    if (factor < 1)
        throw std::invalid_argument(
            fmt::format("renderPreview: factor {} (expected 1 or more)", factor));
    if (factor == 1) return renderPreview(lights, frameNumber);
    const Stopwatch frameStart;
    const std::shared_ptr<const std::vector<float>> w = memoWeights(lights);
    const uint64_t block = static_cast<uint64_t>(factor) * static_cast<uint64_t>(factor);
    const auto m = static_cast<int>(frameNumber % block);
    const auto j = static_cast<uint32_t>(frameNumber / block % directSpp_);
    // The direct layer traced at the reduced resolution only (and checked
    // for non-finite values with the full-resolution indirect).
    return frameFromWeights(
        lights, *w, frameStart.seconds(), frameStart,
        [&] {
            ImageRGB low((width() + factor - 1) / factor, (height() + factor - 1) / factor);
            accumulateDirect(lights, j, j + 1, 1.0f, low, factor, m % factor, m / factor);
            return low;
        },
        false, factor);
}

Frame CachePlayer::renderRefined(const std::vector<PunctualLight>& lights, uint32_t count,
                                 DirectRefinement& r) {
    const Stopwatch frameStart;
    const std::shared_ptr<const std::vector<float>> w = memoWeights(lights);
    return frameFromWeights(lights, *w, frameStart.seconds(), frameStart, [&] {
        refineDirect(lights, count, r);
        return r.image();
    });
}

Frame CachePlayer::frameFromWeights(const std::vector<PunctualLight>& lights,
                                    const std::vector<float>& w, double visibilitySeconds,
                                    const Stopwatch& frameStart,
                                    const std::function<ImageRGB()>& directLayer, bool withCoverage,
                                    int indirectFactor) {
    Frame f;
    f.timing.visibility = visibilitySeconds;
    for (size_t i = 0; i < w.size(); i += 3)
        f.timing.treesWeighted += (w[i] != 0 || w[i + 1] != 0 || w[i + 2] != 0);
    Stopwatch t;
    f.direct = directLayer ? directLayer() : direct(lights);
    ImageRGB nearField;
    if (compensation_) nearField = compensation(lights);
    f.timing.direct = t.seconds();
    if (indirectFactor > 1) {
        f.indirect = combineReduced(w, indirectFactor, &f.timing);
        if (compensation_)
            pool_->arena.execute(
                [&] { addInto(f.indirect, blockMeans(nearField, indirectFactor)); });
    } else {
        f.indirect = combine(w, &f.timing);
        if (compensation_) addInto(f.indirect, nearField);
    }
    requireFinite(f);
    if (withCoverage) {
        t.restart();
        f.coverage = coverages(lights);
        f.timing.coverage = t.seconds();
    }
    // One final pass: every weighted tree read.
    f.progress.treesWeighted = f.progress.treesRead = f.timing.treesWeighted;
    for (size_t i = 0; i < w.size(); i += 3)
        if (w[i] != 0 || w[i + 1] != 0 || w[i + 2] != 0)
            f.progress.trees.push_back(static_cast<uint32_t>(i / 3));
    f.progress.passSeconds = f.timing.combine;
    f.progress.seconds = frameStart.seconds();
    f.weights = w;
    return f;
}

Frame CachePlayer::renderNoReuse(uint32_t key) {
    if (key >= keys_.size())
        throw std::out_of_range("key " + std::to_string(key) + " is not in the cache");
    const PunctualLight& light = keys_[key].light;
    Frame f;
    Stopwatch t;
    // W(s) = I_f / (n_f pl_f) for the trees of key f (docs/estimator.md, "No reuse").
    std::vector<float> w(trees_.size() * 3, 0.0f);
    for (size_t i = 0; i < trees_.size(); ++i) {
        const glm::dvec3 v = estimator::noReuseWeight(trees_[i], key, keys_[key]);
        if (!(v.x > 0.0 || v.y > 0.0 || v.z > 0.0)) continue;
        for (int c = 0; c < 3; ++c) w[3 * i + static_cast<size_t>(c)] = static_cast<float>(v[c]);
        ++f.timing.treesWeighted;
    }
    f.timing.visibility = t.seconds();
    t.restart();
    f.direct = direct({light});
    const ImageRGB nearField = compensation({light});
    f.timing.direct = t.seconds();
    f.indirect = combineExact(w, &f.timing);  // the baseline reads its own trees
    if (compensation_) addInto(f.indirect, nearField);
    requireFinite(f);
    f.coverage.push_back(1.0);
    return f;
}

Frame CachePlayer::renderWindow(const std::vector<PunctualLight>& lights,
                                const std::vector<uint32_t>& windowKeys) {
    std::vector<Key> window;
    std::vector<char> inWindow(keys_.size(), 0);
    for (uint32_t k : windowKeys) {
        if (k >= keys_.size())
            throw std::out_of_range("key " + std::to_string(k) + " is not in the cache");
        if (inWindow[k]) continue;
        inWindow[k] = 1;
        window.push_back(keys_[k]);
    }
    const Stopwatch frameStart;
    // The window's trees, their D over the window's keys only.
    std::vector<TreeFirstHit> trees;
    std::vector<uint32_t> index;
    for (uint32_t i = 0; i < trees_.size(); ++i)
        if (inWindow[trees_[i].key]) {
            trees.push_back(trees_[i]);
            index.push_back(i);
        }
    std::vector<double> d;
    pool_->arena.execute([&] { d = estimator::denominators(trees, window, *tracer_); });
    return subsetFrame(lights, index, d, frameStart);
}

Frame CachePlayer::renderSubset(const std::vector<PunctualLight>& lights,
                                const std::vector<uint32_t>& treeIndices,
                                const std::vector<double>& denominators) {
    if (treeIndices.size() != denominators.size())
        throw std::invalid_argument(fmt::format("renderSubset: {} trees but {} denominators",
                                                treeIndices.size(), denominators.size()));
    for (const uint32_t i : treeIndices)
        if (i >= trees_.size())
            throw std::invalid_argument(
                fmt::format("renderSubset: tree {} of {}", i, trees_.size()));
    return subsetFrame(lights, treeIndices, denominators, Stopwatch());
}

Frame CachePlayer::subsetFrame(const std::vector<PunctualLight>& lights,
                               const std::vector<uint32_t>& index, const std::vector<double>& d,
                               const Stopwatch& frameStart) {
    std::vector<TreeFirstHit> trees;
    trees.reserve(index.size());
    for (size_t i = 0; i < index.size(); ++i) {
        trees.push_back(trees_[index[i]]);
        trees.back().denominator = d[i];
    }
    std::vector<float> subsetWeights;
    pool_->arena.execute(
        [&] { subsetWeights = estimator::balanceWeights(trees, lights, *tracer_); });
    std::vector<float> w(trees_.size() * 3, 0.0f);
    for (size_t i = 0; i < index.size(); ++i)
        for (size_t c = 0; c < 3; ++c) w[3 * index[i] + c] = subsetWeights[3 * i + c];
    return frameFromWeights(lights, w, frameStart.seconds(), frameStart);
}

size_t CachePlayer::treesInMemory() const {
    return trees_.size() - reader_->trees().size();
}

void CachePlayer::addTrees(TreesInMemory added) {
    const size_t before = trees_.size();
    if (added.denominatorsBefore.size() != before)
        throw std::invalid_argument(fmt::format("addTrees: {} grown denominators for {} trees",
                                                added.denominatorsBefore.size(), before));
    if (!added.tiles || added.tiles->size() != reader_->tileCount())
        throw std::invalid_argument(fmt::format("addTrees: chunks for {} tiles, the image has {}",
                                                added.tiles ? added.tiles->size() : 0,
                                                reader_->tileCount()));
    for (const TileChunks& t : *added.tiles)
        for (size_t i = 0; i < t.trees.size(); ++i)
            if (t.trees[i] < before || t.trees[i] >= before + added.trees.size() ||
                (i > 0 && t.trees[i] <= t.trees[i - 1]) ||
                t.chunks.size() != t.trees.size() * cache::kChunkBytes)
                throw std::invalid_argument(
                    "addTrees: a tile's trees are not the added ones, "
                    "ascending, with one chunk each");
    for (size_t i = 0; i < before; ++i) trees_[i].denominator = added.denominatorsBefore[i];
    keys_.insert(keys_.end(), added.keys.begin(), added.keys.end());
    trees_.insert(trees_.end(), added.trees.begin(), added.trees.end());
    // e(s) of the new trees: ρ1, as for every tree without measured energies.
    for (const TreeFirstHit& t : added.trees)
        for (int c = 0; c < 3; ++c) energies_.push_back(t.rho1[c]);
    memoryTiles_.push_back(MemoryBatch{before, added.trees.size(), std::move(added.tiles)});
    // Every W(s) and coverage changes with the keys and D.
    std::lock_guard<std::mutex> lock(memoMutex_);
    memo_.clear();
}

void CachePlayer::adoptReader(std::unique_ptr<cache::CacheReader> grown) {
    const size_t stored = grown->trees().size();
    size_t covered = 0;  // batches now in the files
    while (covered < memoryTiles_.size() &&
           memoryTiles_[covered].firstTree + memoryTiles_[covered].trees <= stored)
        ++covered;
    const bool fits = grown->tileCount() == reader_->tileCount() &&
                      grown->info().sceneHash == reader_->info().sceneHash &&
                      stored >= reader_->trees().size() && stored <= trees_.size() &&
                      grown->keys().size() <= keys_.size() &&
                      (covered == memoryTiles_.size() ? stored == trees_.size()
                                                      : stored == memoryTiles_[covered].firstTree);
    if (!fits)
        throw std::invalid_argument(fmt::format(
            "adoptReader: a cache of {} trees does not end where a batch in memory does "
            "(the player holds {}, {} of them in its files)",
            stored, trees_.size(), reader_->trees().size()));
    reader_ = std::move(grown);
    memoryTiles_.erase(memoryTiles_.begin(),
                       memoryTiles_.begin() + static_cast<std::ptrdiff_t>(covered));
}

// ---------------------------------------------------------------------------
// Progressive combine (docs/player.md, "Progressive combine").
//
// The frame's indirect layer is F = Σ_s W(s) I_s. After pass k it is shown as
//   F_k = E_{k−1} + Σ_{s ∈ C_k} W(s) I_s + Σ_{s ∈ S_k} W(s)/π_s · I_s,
// E_{k−1} the exact sum over the trees read by the passes before (true
// weights), C_k the unread trees taken with certainty, S_k a sample of the
// other unread ones U_k, each in it with probability π_s (systematic sampling
// over the cumulative π, so Σ_{U_k} π_s = m exactly, the pass's budget less
// |C_k|, and tree s is drawn with probability exactly π_s). Given the trees
// read before, E[Σ_{S_k} W/π I] = Σ_{U_k} W I (Horvitz–Thompson), so every
// pass is unbiased for F, conditionally and hence unconditionally. The trees
// of C_k and S_k join E with their true weight W; the last pass has no U and
// shows E, every weighted tree summed once with weight W: the full combine,
// the same float products summed in another order.
//
// π_s ∝ q(s) = Σ_c |W_c(s)| · max(e_c(s), f_c). e(s) estimates the tree's
// image energy (ρ1 by default: I_s is linear in the first-hit albedo, the
// flux leaving x1); the floor f keeps every weighted tree drawable (a wrong
// energy estimate costs variance, never bias) and bounds the sampled weight:
// W_c/π_s ≤ Σ_U q / (m f_c).

void CachePlayer::setTreeEnergies(std::vector<float> energiesRgb) {
    const size_t n = trees_.size();
    if (energiesRgb.empty()) {
        energies_.assign(3 * n, 0.0f);
        for (size_t i = 0; i < n; ++i)
            for (int c = 0; c < 3; ++c)
                energies_[3 * i + static_cast<size_t>(c)] = trees_[i].rho1[c];
        // ρ1 ∈ [0, 1]: a black first hit is still drawn, as one of albedo 1/64.
        energyFloor_.assign(3, 1.0f / 64.0f);
        return;
    }
    if (energiesRgb.size() != 3 * n)
        throw std::invalid_argument(
            fmt::format("setTreeEnergies: {} values for {} trees (3 per tree expected)",
                        energiesRgb.size(), n));
    double mean[3] = {0, 0, 0};
    for (size_t i = 0; i < energiesRgb.size(); ++i) {
        const float e = energiesRgb[i];
        if (!(e >= 0.0f) || !std::isfinite(e))
            throw std::invalid_argument(fmt::format(
                "setTreeEnergies: tree {} has energy {} (finite, >= 0 expected)", i / 3, e));
        mean[i % 3] += static_cast<double>(e);
    }
    energyFloor_.assign(3, 1.0f);
    for (int c = 0; c < 3; ++c) {
        // A thousandth of the mean energy: a tree measured black is drawn as one
        // of that energy, which costs little and keeps W/π bounded.
        const double floor = 1e-3 * mean[c] / static_cast<double>(std::max<size_t>(n, 1));
        if (floor > 0 && floor < static_cast<double>(std::numeric_limits<float>::max()))
            energyFloor_[static_cast<size_t>(c)] =
                std::max(static_cast<float>(floor), std::numeric_limits<float>::min());
    }
    energies_ = std::move(energiesRgb);
}

std::vector<double> CachePlayer::importance(const std::vector<float>& weightsRgb) const {
    const size_t n = trees_.size();
    if (weightsRgb.size() != 3 * n)
        throw std::invalid_argument(
            fmt::format("importance: {} weights for {} trees", weightsRgb.size(), n));
    std::vector<double> q(n, 0.0);
    for (size_t i = 0; i < n; ++i) {
        double sum = 0;
        bool any = false;
        for (size_t c = 0; c < 3; ++c) {
            const float w = weightsRgb[3 * i + c];
            any |= w != 0.0f;
            sum += std::abs(static_cast<double>(w)) *
                   static_cast<double>(std::max(energies_[3 * i + c], energyFloor_[c]));
        }
        // Never 0 for a weighted tree (that would leave it undrawable).
        q[i] = any ? std::max(sum, std::numeric_limits<double>::min()) : 0.0;
    }
    return q;
}

std::vector<float> CachePlayer::measureTreeEnergies() const {
    const size_t n = trees_.size();
    const uint32_t tiles = reader_->tileCount();
    tbb::enumerable_thread_specific<std::vector<double>> sums(std::vector<double>(3 * n, 0.0));
    const cache::SimdPath path =
        options_.forceScalarCombine ? cache::SimdPath::Scalar : cache::bestSimdPath();
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<uint32_t>(0, tiles, 1), [&](const tbb::blocked_range<uint32_t>& r) {
                std::vector<double>& sum = sums.local();
                alignas(64) float planar[3 * cache::kPixelsPerTile];
                for (uint32_t t = r.begin(); t < r.end(); ++t)
                    forEachRun(t, [&](const uint8_t* run, const uint32_t* trees, uint32_t count) {
                        for (uint32_t i = 0; i < count; ++i) {
                            // Pixels outside the image are stored black.
                            cache::decodeRgbeChunk(run + uint64_t{i} * cache::kChunkBytes, planar,
                                                   path);
                            const size_t tree = trees[i];
                            for (uint32_t c = 0; c < 3; ++c) {
                                const float* plane = planar + c * cache::kPixelsPerTile;
                                sum[3 * tree + c] +=
                                    std::accumulate(plane, plane + cache::kPixelsPerTile, 0.0);
                            }
                        }
                    });
            });
    });
    std::vector<double> total(3 * n, 0.0);
    for (const std::vector<double>& s : sums)
        for (size_t i = 0; i < total.size(); ++i) total[i] += s[i];
    std::vector<float> energies(3 * n);
    for (size_t i = 0; i < total.size(); ++i)
        energies[i] = static_cast<float>(
            std::min(total[i], static_cast<double>(std::numeric_limits<float>::max())));
    return energies;
}

Frame CachePlayer::renderProgressive(const std::vector<PunctualLight>& lights,
                                     const ProgressiveOptions& po,
                                     const ProgressiveCallback& callback) {
    if (!(po.growth >= 1.0) || !std::isfinite(po.growth))
        throw std::invalid_argument(
            fmt::format("ProgressiveOptions::growth is {} (finite, >= 1 expected)", po.growth));
    if (!(po.budgetSeconds >= 0.0))
        throw std::invalid_argument(fmt::format(
            "ProgressiveOptions::budgetSeconds is {} (>= 0 expected)", po.budgetSeconds));
    const Stopwatch frameStart;
    Frame f;
    Stopwatch t;
    const std::shared_ptr<const std::vector<float>> memo = memoWeights(lights);
    const std::vector<float>& w = *memo;
    f.timing.visibility = t.seconds();
    const size_t n = trees_.size();
    const std::vector<double> q = importance(w);
    std::vector<uint32_t> weighted;    // ascending
    std::vector<double> norm(n, 0.0);  // ‖W(s)‖₁
    double weightTotal = 0, importanceTotal = 0;
    for (size_t i = 0; i < n; ++i) {
        if (!(q[i] > 0)) continue;
        weighted.push_back(static_cast<uint32_t>(i));
        norm[i] = std::abs(static_cast<double>(w[3 * i])) +
                  std::abs(static_cast<double>(w[3 * i + 1])) +
                  std::abs(static_cast<double>(w[3 * i + 2]));
        weightTotal += norm[i];
        importanceTotal += q[i];
    }
    f.timing.treesWeighted = weighted.size();
    t.restart();
    f.direct = direct(lights);
    const ImageRGB nearField = compensation(lights);  // added to every pass's indirect layer
    f.timing.direct = t.seconds();
    t.restart();
    f.coverage = coverages(lights);
    f.timing.coverage = t.seconds();

    // Weighted trees by importance, largest first (ties by index): the
    // candidates for certainty.
    std::vector<uint32_t> byImportance = weighted;
    std::stable_sort(byImportance.begin(), byImportance.end(),
                     [&](uint32_t a, uint32_t b) { return q[a] > q[b]; });
    enum : uint8_t { kUnread = 0, kChosen = 1, kRead = 2 };
    std::vector<uint8_t> state(n, kUnread);
    std::vector<float> exactWeights(3 * n, 0.0f), extraWeights(3 * n, 0.0f);
    const uint32_t tiles = reader_->tileCount();
    std::vector<float> exact(size_t{tiles} * 3 * cache::kPixelsPerTile,
                             0.0f);  // E, planar per tile
    f.indirect = ImageRGB(width(), height());
    const cache::SimdPath path =
        options_.forceScalarCombine ? cache::SimdPath::Scalar : cache::bestSimdPath();
    Rng rng(po.seed, 0x70726f67ull);  // "prog"

    const uint64_t weightedCount = weighted.size();
    uint64_t unread = weightedCount;
    double budget = po.firstPassTrees > 0
                        ? static_cast<double>(po.firstPassTrees)
                        : std::max(1.0, std::ceil(static_cast<double>(weightedCount) / 64.0));
    double readWeight = 0, readImportance = 0;
    for (uint32_t pass = 0;; ++pass) {
        ProgressivePass p;
        p.index = pass;
        p.treesWeighted = weightedCount;
        p.final = budget >= static_cast<double>(unread);
        auto choose = [&](uint32_t s, double pi) {
            state[s] = kChosen;
            for (size_t c = 0; c < 3; ++c) {
                exactWeights[3 * s + c] = w[3 * s + c];
                // W/π = W + W(1/π − 1): the second part is accumulated after E.
                if (pi < 1.0)
                    extraWeights[3 * s + c] =
                        static_cast<float>(static_cast<double>(w[3 * s + c]) * (1.0 / pi - 1.0));
            }
        };
        if (p.final) {
            for (uint32_t s : weighted)
                if (state[s] == kUnread) choose(s, 1.0);
        } else {
            auto m = static_cast<uint64_t>(budget);
            double rest = 0;  // Σ q over the unread trees not chosen
            for (uint32_t s : weighted)
                if (state[s] == kUnread) rest += q[s];
            // Certainty: while the largest unread tree would get π = m q / rest ≥ 1.
            for (uint32_t s : byImportance) {
                if (m == 0) break;
                if (state[s] != kUnread) continue;
                if (q[s] * static_cast<double>(m) < rest) break;
                choose(s, 1.0);
                rest -= q[s];
                --m;
            }
            if (m > 0) {
                rest = 0;  // afresh, free of the subtractions' rounding
                for (uint32_t s : weighted)
                    if (state[s] == kUnread) rest += q[s];
                // Systematic sampling in tree order (which groups trees by key:
                // the sample is spread over the keys): points u, u + 1, ...,
                // u + m − 1 on the cumulative π; tree s is drawn when a point
                // falls in its interval, of length π_s < 1 (probability π_s).
                const double u = (static_cast<double>(rng.next() >> 5) * 0x1p26 +
                                  static_cast<double>(rng.next() >> 6)) *
                                 0x1p-53;  // uniform in [0, 1), 53 bits
                double cumulative = 0, point = u;
                uint64_t drawn = 0;
                for (uint32_t s : weighted) {
                    if (state[s] != kUnread) continue;
                    const double pi = std::min(1.0, static_cast<double>(m) * q[s] / rest);
                    cumulative += pi;
                    if (drawn < m && point < cumulative) {
                        choose(s, pi);
                        point += 1.0;
                        ++drawn;
                        if (pi < 1.0) ++p.treesSampled;
                    }
                }
            }
        }
        for (uint32_t s : weighted)
            if (state[s] == kChosen) p.trees.push_back(s);

        // The pass: E += Σ_chosen W I (kept per tile), then the frame shows
        // E + Σ_sampled W(1/π − 1) I.
        std::atomic<uint64_t> chunks{0};
        const bool sampled = p.treesSampled > 0;
        Stopwatch passStart;
        pool_->arena.execute([&] {
            tbb::parallel_for(
                tbb::blocked_range<uint32_t>(0, tiles, 1),
                [&](const tbb::blocked_range<uint32_t>& r) {
                    alignas(64) float acc[3 * cache::kPixelsPerTile];
                    uint64_t local = 0;
                    for (uint32_t tile = r.begin(); tile < r.end(); ++tile) {
                        float* e = exact.data() + size_t{tile} * 3 * cache::kPixelsPerTile;
                        std::copy(e, e + 3 * cache::kPixelsPerTile, acc);
                        forEachRun(tile,
                                   [&](const uint8_t* run, const uint32_t* trees, uint32_t count) {
                                       local += cache::accumulateRgbeRun(
                                           run, trees, count, exactWeights.data(), acc, path);
                                   });
                        std::copy(acc, acc + 3 * cache::kPixelsPerTile, e);
                        if (sampled)
                            forEachRun(tile, [&](const uint8_t* run, const uint32_t* trees,
                                                 uint32_t count) {
                                cache::accumulateRgbeRun(run, trees, count, extraWeights.data(),
                                                         acc, path);
                            });
                        cache::TileRect rect = reader_->tileRect(tile);
                        for (uint32_t y = 0; y < rect.height; ++y)
                            for (uint32_t x = 0; x < rect.width; ++x) {
                                uint32_t px = y * cache::kTileSize + x;
                                const int ix = static_cast<int>(rect.x0 + x),
                                          iy = static_cast<int>(rect.y0 + y);
                                f.indirect.at(ix, iy) =
                                    glm::vec3(acc[px], acc[cache::kPixelsPerTile + px],
                                              acc[2 * cache::kPixelsPerTile + px]) +
                                    nearField.at(ix, iy);
                            }
                    }
                    chunks += local;
                });
        });
        p.passSeconds = passStart.seconds();
        f.timing.combine += p.passSeconds;
        f.timing.chunksRead += chunks.load();

        for (uint32_t s : p.trees) {
            state[s] = kRead;
            for (size_t c = 0; c < 3; ++c) exactWeights[3 * s + c] = extraWeights[3 * s + c] = 0;
            readWeight += norm[s];
            readImportance += q[s];
        }
        unread -= p.trees.size();
        p.treesRead = weightedCount - unread;
        p.final = unread == 0;
        p.weightFraction = p.final ? 1.0 : readWeight / weightTotal;
        p.importanceFraction = p.final ? 1.0 : readImportance / importanceTotal;
        p.seconds = frameStart.seconds();
        requireFinite(f);
        const uint64_t passTrees = p.trees.size();
        f.progress = std::move(p);
        const bool goOn = !callback || callback(f, f.progress);
        if (f.progress.final || !goOn) break;
        const double next = std::min(std::ceil(budget * po.growth), static_cast<double>(unread));
        if (po.budgetSeconds > 0) {
            // Stop when the budget is spent, or the next pass, at this pass's
            // rate per tree, would end past it.
            const double predicted = f.progress.passSeconds /
                                     static_cast<double>(std::max<uint64_t>(passTrees, 1)) * next;
            if (f.progress.seconds >= po.budgetSeconds ||
                f.progress.seconds + predicted > po.budgetSeconds)
                break;
        }
        budget = next;
    }
    return f;
}

}  // namespace relume
