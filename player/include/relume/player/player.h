// Playback of a cache for any lights (docs/estimator.md, "Playback").
//
// For playback lights l (position z_l, radiant intensity I_l(ω), RGB), every
// tree's weight is the balance heuristic of estimator::balanceWeights,
//   W(s) = Σ_l I_l(ω_{z_l→x1}) · g_{z_l}(s) / D(s),
// one visibility ray per (tree, light), and the frame is
//   L(x) = Σ_l direct_l(x) + Σ_s W(s) · I_s(x),
// the direct term evaluated on the stored G-buffer. The combine streams, per
// tile, the chunks of the trees with non-zero weight and accumulates their
// decoded RGBE in float (AVX2 when the CPU has it); chunks of zero-weight
// trees are never touched.
//
// renderProgressive shows the same frame in passes: the first from a sample of
// the trees chosen by importance (unbiased), each later one adding more trees,
// the last one having read every tree (the full combine, to float rounding).
// docs/player.md, "Progressive combine", gives the scheme and why it is unbiased.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "relume/cache_format/format.h"
#include "relume/core/image.h"
#include "relume/core/stopwatch.h"
#include "relume/estimator/key.h"
#include "relume/estimator/tree.h"
#include "relume/scene/camera.h"
#include "relume/scene/light.h"

namespace relume {

namespace cache {
class CacheReader;
class CompactFile;
enum class CompactState;
}  // namespace cache
class Scene;
class RayTracer;
struct Compensation;

// What CachePlayer checks of a cache against its scene when it opens it, on
// top of the reader's checks (docs/cache-format.md §9, "With the scene"): for
// a fixed sample of trees, x1 lies on a surface and D is the keys' sum at x1;
// for a fixed sample of G-buffer samples, the position lies in its own pixel,
// on a surface, with the albedo of an untextured surface there. Either one
// refuses the cache with a CorruptCacheError naming the manifest, the record
// and the value.
// Trees checked: all up to this many, else this many chosen by a fixed seed
// (fewer with more than 4096 keys: at most 2^20 key terms in all).
inline constexpr uint32_t kSceneCheckTrees = 256;
inline constexpr uint32_t kSceneCheckGBufferSamples = 1024;
// A stored D passes when within this relative difference of the keys' sum
// recomputed at x1 (or of that sum with one key's visibility the other way:
// another Embree ISA may decide a grazing shadow ray otherwise). The sums are
// in double over float inputs with a few float steps (the spot falloff, ω):
// another build of the same code differs by ~1e-7, far below this.
inline constexpr double kSceneCheckDenominatorTolerance = 1e-4;
// Distinct light sets whose weights and coverages a player keeps
// (CachePlayer::weights): a viewer's current lights and the few it compares.
inline constexpr size_t kLightSetMemo = 4;

// The compact combine's kernel (docs/player.md, "Compact combine"). Best: the
// fastest this CPU runs under RELUME_SIMD (core/simd.h); the others force one
// (tests and benchmarks compare them): Scalar decodes the binary16 factors to
// float once, at load (twice the memory); F16c (AVX + F16C), Avx2 (AVX2 + FMA)
// and Avx512 (F, BW, VL) read them in place.
enum class CompactKernel { Best, Scalar, F16c, Avx2, Avx512 };

struct PlayerOptions {
    std::string scenePath;  // empty: the scene recorded in the cache's settings
    int threads = 0;        // 0: all cores
    bool verifyChecksums = true;
    int coverageProbes = 256;         // probe rays per light for the coverage estimate
    bool forceScalarCombine = false;  // the scalar RGBE kernel even where AVX2 is available (tests)
    // Play the indirect layer from the cache's compact part (compact.rlc,
    // built by relume-compact) when it has a current one; false (--exact):
    // always the full combine of every tree's image.
    bool useCompact = true;
    // The compact combine's kernel; forceScalarCombine means Scalar. One this
    // CPU lacks: the constructor of a player that plays a compact part throws
    // std::invalid_argument naming it.
    CompactKernel compactKernel = CompactKernel::Best;
    // Camera samples per pixel of the direct layer: −1, the cache's recorded
    // default (relume-precompute --direct-spp, --quality final); 0, the
    // G-buffer's own samples; N > 0, N stratified samples per pixel that the
    // player traces when it opens the cache (antialiased edges for N above
    // the G-buffer's; the same pixel filter).
    int directSamplesPerPixel = -1;
};

struct FrameTiming {
    double visibility = 0, direct = 0, combine = 0, coverage = 0;  // seconds
    uint64_t chunksRead = 0;     // RGBE chunks accumulated (4 KiB each)
    uint64_t treesWeighted = 0;  // trees with a non-zero weight
    bool compact = false;        // the indirect layer came from the compact part
};

// One pass of a progressive combine (CachePlayer::renderProgressive).
struct ProgressivePass {
    uint32_t index = 0;  // 0 for the first pass
    // Every tree with a non-zero weight has been read: the frame is the full
    // combine (to float rounding; bit for bit when this is pass 0).
    bool final = true;
    uint64_t treesWeighted = 0;  // trees with a non-zero weight
    uint64_t treesRead = 0;      // of those, read so far (this pass included)
    uint64_t treesSampled = 0;   // of this pass's trees, those drawn by sampling (weighted W/π)
    // Σ_read ‖W(s)‖₁ / Σ_s ‖W(s)‖₁ over the trees read so far: the weight mass
    // whose images are in the frame exactly; the rest is estimated. 1 when final.
    double weightFraction = 1.0;
    // The same for the importance q(s) that chose the trees (docs/player.md).
    double importanceFraction = 1.0;
    double seconds = 0;      // since the frame began (visibility and direct included)
    double passSeconds = 0;  // this pass's combine
    // The trees this pass read, ascending (each tree is read by one pass only).
    std::vector<uint32_t> trees;
};

struct Frame {
    ImageRGB direct, indirect;
    std::vector<double> coverage;  // per light, in [0, 1]
    FrameTiming timing;
    // The last pass shown (render(): a single, final pass).
    ProgressivePass progress;
    // The per-tree RGB weights (interleaved) the indirect layer was combined
    // with: render(), renderWindow() and renderSubset() fill it; empty for
    // progressive passes and renderNoReuse().
    std::vector<float> weights;
};

struct ProgressiveOptions {
    // Seeds the sampling: equal seeds and lights give equal passes.
    uint64_t seed = 1;
    // Trees read by pass 0; 0: automatic, ceil(weighted trees / 64) (at least 1).
    uint32_t firstPassTrees = 0;
    // Pass k + 1 reads ceil(growth × the trees of pass k); >= 1.
    double growth = 2.0;
    // > 0: stop refining once the frame has taken this long, or when the next
    // pass is predicted (from the read rate so far) to end past it. Pass 0 is
    // always shown.
    double budgetSeconds = 0.0;
};

// Called with the frame after each pass (the same Frame object, updated in
// place); return false to stop refining (an interactive viewer does so when
// the lights change). May be empty.
using ProgressiveCallback = std::function<bool(const Frame&, const ProgressivePass&)>;

// One tile's chunks of a batch of trees held in memory (TreesInMemory): the
// non-black RGBE chunks (cache::kChunkBytes each) of `trees`, ascending.
struct TileChunks {
    std::vector<uint32_t> trees;  // global tree indices
    std::vector<uint8_t> chunks;  // trees.size() × kChunkBytes
};

// Trees added to a player in memory, played as if the cache held them as its
// last layer (a live engine's new trees, relume/live/live_engine.h): new keys
// with their trees, and the D of the trees before them grown by those keys.
struct TreesInMemory {
    std::vector<Key> keys;            // appended to the key table
    std::vector<TreeFirstHit> trees;  // appended to the trees; D over every key
    // D of every tree the player held before, over every key with the new
    // ones: one per tree (CachePlayer::treeCount() before the addition).
    std::vector<double> denominatorsBefore;
    // Per tile (reader().tileCount() of them); shared, read-only: a writer
    // behind the frames may hold the same chunks.
    std::shared_ptr<const std::vector<TileChunks>> tiles;
};

class CachePlayer {
  public:
    // Opens the cache and its scene; checks the scene's hash against the
    // cache's. Throws cache errors, FileError (SceneError for the scene), or std::runtime_error.
    CachePlayer(const std::string& cacheDir, const PlayerOptions& options);
    ~CachePlayer();

    // The image size (fixed for the player's life: thread-safe).
    int width() const;
    int height() const;
    const Camera& camera() const { return camera_; }
    const Scene& scene() const { return *scene_; }
    const cache::CacheReader& reader() const { return *reader_; }
    // The scene's ray tracer (Embree): thread-safe queries.
    const RayTracer& tracer() const { return *tracer_; }

    // The keys the cache was built from (and those added in memory), as playback lights.
    std::vector<PunctualLight> keyLights() const;
    // The key table and every tree's first hit and D (D over every key), the
    // cache's and those added in memory, in tree order.
    const std::vector<Key>& keys() const { return keys_; }
    const std::vector<TreeFirstHit>& trees() const { return trees_; }
    size_t treeCount() const { return trees_.size(); }
    // Trees held in memory (addTrees), not in the cache's files.
    size_t treesInMemory() const;

    // Adds keys and their trees held in memory (TreesInMemory): from then on
    // every frame, window and coverage plays them with the cache's. Throws
    // std::invalid_argument when the sizes disagree. Not thread-safe: no frame
    // may render meanwhile (a viewer applies it between frames).
    void addTrees(TreesInMemory added);
    // Plays the trees a reader of the grown cache holds from its files and
    // frees their chunks in memory: `grown` must be this cache after layers
    // were appended that hold exactly the first batches added in memory
    // (a live engine's writer opens it after a commit). Throws
    // std::invalid_argument when it does not fit. Not thread-safe: no frame
    // may render meanwhile.
    void adoptReader(std::unique_ptr<cache::CacheReader> grown);

    // One frame for any set of lights (colours, intensities, cones all free).
    // Throws FileError naming the cache and the first tile when the frame
    // would hold a non-finite pixel (a chunk whose values overflow float once
    // weighted): never an image with NaN or Inf in it.
    // Thread-safe with respect to the cache; uses the player's thread pool.
    Frame render(const std::vector<PunctualLight>& lights);
    // A moving frame for `lights`: render(lights)'s frame with the direct
    // layer from one sample per pixel, directPreview(lights, frameNumber),
    // instead of direct(lights). The same weights (memoised per light set),
    // the same indirect layer (combine(), plus the compensation's near field
    // where the cache holds one) summed in the same order, the same timings
    // (seconds) and the same FileError for a non-finite pixel; no coverage
    // (Frame::coverage empty: its probes, traced once per new light set,
    // would cost a dragged light a trace every frame). W × H shadow rays per
    // light. Thread-safe as render().
    Frame renderPreview(const std::vector<PunctualLight>& lights, uint64_t frameNumber);
    // renderPreview at 1/factor of the resolution on each axis, for a viewer
    // that scales it up while a light moves (factor 1: the frame above): a
    // frame of ⌈W/factor⌉ × ⌈H/factor⌉ pixels whose pixel (x, y) stands for
    // the factor × factor block at (factor·x, factor·y). Its direct layer is
    // one pixel's preview: the block's pixel (m mod factor, ⌊m / factor⌋)
    // (clamped to the image), m = frameNumber mod factor², its sample
    // k_p(⌊frameNumber / factor²⌋ mod S) (directPreview's rotation), so
    // factor² · S successive frames take every pixel and sample of a block
    // once; its indirect layer is the mean of the block's pixels of the full
    // indirect layer (from the compact factors' block means where the cache
    // plays compact and factor divides the tile's 32 pixels, at about
    // 1/factor² of U's products: combineReduced; W × H / factor² shadow rays
    // per light). Non-finite check and coverage as renderPreview. Throws
    // std::invalid_argument for factor < 1. Thread-safe as render().
    Frame renderPreview(const std::vector<PunctualLight>& lights, uint64_t frameNumber, int factor);
    // Makes what renderPreview(…, factor) keeps for its indirect layer now
    // (U's block means: on a 720p cache ~0.4 s and 4/factor² bytes per factor
    // value), so that the first reduced frame does not wait for it. Returns
    // whether there is such a thing (a compact cache without added trees,
    // factor dividing 32). Thread-safe.
    bool prepareReducedPreview(int factor) const;
    // The paper's baseline at key frame `key`: only that key's trees, with
    // W(s) = I_f(ω0) / (n_f · pl_f(ω0)).
    Frame renderNoReuse(uint32_t key);
    // The paper's sliding window: only the trees of the keys `windowKeys`
    // (indices into the key table), weighted by the balance heuristic over
    // those keys alone, D_w(s) = Σ_{k ∈ window} n_k pl_k g_k(s) (one visibility
    // ray per (tree, window key)). A window of one key at the light's position
    // is the no-reuse baseline; a window of every key is render(). The
    // indirect layer comes from the compact part when it plays one. Throws
    // std::out_of_range for an index beyond the key table.
    Frame renderWindow(const std::vector<PunctualLight>& lights,
                       const std::vector<uint32_t>& windowKeys);
    // The frame of the trees `treeIndices` alone (ascending), each with the D
    // given in `denominators` instead of its own: a window whose D the caller
    // keeps (relume::live's sliding window sums the same terms renderWindow
    // traces, so both give the same frame). Throws std::invalid_argument when
    // the sizes differ or an index is beyond the trees.
    Frame renderSubset(const std::vector<PunctualLight>& lights,
                       const std::vector<uint32_t>& treeIndices,
                       const std::vector<double>& denominators);

    // The same frame as render(lights), progressively: pass 0 reads a sample
    // of the weighted trees chosen by importance and shows an unbiased estimate
    // of the full combine; each later pass reads more, until every weighted
    // tree has been read once, where the frame equals render()'s (to float
    // rounding: the same products summed in another order). Returns the last
    // pass shown: the final one unless the callback or the budget stopped it.
    // Errors as render(), raised between passes, never inside the combine.
    Frame renderProgressive(const std::vector<PunctualLight>& lights,
                            const ProgressiveOptions& options,
                            const ProgressiveCallback& callback = {});

    // The importance the progressive combine samples trees by, per tree, for
    // given weights (docs/player.md): q(s) = Σ_c |W_c(s)| · max(e_c(s), f_c),
    // e(s) the tree's image energy estimate. 0 exactly where W(s) = 0.
    std::vector<double> importance(const std::vector<float>& weightsRgb) const;
    // Each tree's image energy Σ_x I_s(x) (RGB, interleaved), measured by
    // decoding every chunk once: the cost of one full combine. Not cached.
    std::vector<float> measureTreeEnergies() const;
    // The energy estimate e(s) the importance uses: the tree's first-hit
    // albedo ρ1 by default (its image is linear in ρ1); measured energies
    // (measureTreeEnergies) sample better. Empty: back to ρ1. Size 3 × trees.
    void setTreeEnergies(std::vector<float> energiesRgb);

    // Fraction of the light's emitted power that reaches the scene and whose
    // first hit has D > 0 (some key could have shot it), from `probes` rays.
    // Traced on every call (no memo).
    double coverage(const PunctualLight& light, uint64_t seed = 1) const;
    // coverage(l) (seed 1) of every light, in order: what a frame reports.
    // Memoised with weights() per light set (below). Thread-safe.
    std::vector<double> coverages(const std::vector<PunctualLight>& lights) const;

    // The per-tree weights W(s) (RGB, interleaved, 3 × treeCount()) for
    // `lights`: one visibility ray per (tree, light). Memoised per light set:
    // the last kLightSetMemo distinct sets (lights equal in every field but
    // the name) keep their weights and coverages, so the passes and frames of
    // the same lights (a still light refining, several viewers on one light)
    // trace them once; addTrees() forgets them. The memo gives the same bits
    // as tracing again (the same rays, summed in the same order). Thread-safe:
    // concurrent calls may trace the same set once each; one result is kept.
    std::vector<float> weights(const std::vector<PunctualLight>& lights) const;
    // The indirect layer for given per-tree RGB weights: from the compact part
    // when playsCompact(), else combineExact.
    ImageRGB combine(const std::vector<float>& weightsRgb, FrameTiming* timing = nullptr) const;
    // Σ_s W(s) · I_s over every stored chunk.
    ImageRGB combineExact(const std::vector<float>& weightsRgb,
                          FrameTiming* timing = nullptr) const;
    // Per tile U · (diag(σ) Vᵀ · W_t): the compact part's approximation of
    // combineExact. Requires playsCompact() (std::logic_error otherwise).
    ImageRGB combineCompact(const std::vector<float>& weightsRgb,
                            FrameTiming* timing = nullptr) const;
    // Whether frames' indirect layers come from the compact part: the cache
    // has a current one and PlayerOptions::useCompact.
    bool playsCompact() const { return compact_ != nullptr; }
    // The kernel the compact combine runs (never Best); Scalar when !playsCompact().
    CompactKernel compactKernel() const;
    // The cache's compact part as found on opening (Absent when useCompact was off).
    cache::CompactState compactState() const { return compactState_; }
    const cache::CompactFile* compactFile() const { return compactFile_.get(); }
    // The direct layer for `lights`: S × W × H shadow rays per light (S =
    // directSamplesPerPixel()), summed as directPreview() below says. The
    // last one is kept: the same lights again (a still light while trees
    // arrive, a pass of a progressive frame) get it without a ray. Thread-safe.
    ImageRGB direct(const std::vector<PunctualLight>& lights) const;
    // The light-dependent part of the bias compensation (docs/estimator.md,
    // "Bias compensation"): at every chain point y_j of the cache's
    // compensation chains, T_j · (ρ_{y_j}/π) · E_l(y_j), E_l the lights'
    // direct irradiance, averaged over the pixel's samples. Part of the
    // indirect layer; black when the cache was built without --compensation.
    ImageRGB compensation(const std::vector<PunctualLight>& lights) const;
    // Whether the cache's images hold a compensation (the player adds this part).
    bool compensates() const { return compensation_ != nullptr; }
    // The chain points rebuilt on opening (0 without compensation).
    uint64_t compensationPoints() const;
    // Camera samples per pixel of the direct layer (S below).
    uint32_t directSamplesPerPixel() const { return directSpp_; }

    // The direct layer from fewer samples (docs/player.md, "The direct layer
    // in passes"). Every pixel p holds S = directSamplesPerPixel() camera
    // samples (the G-buffer's, or the player's own: stratified over the
    // pixel), taken in an order of the pixel's own, a cyclic rotation
    //   k_p(j) = (o_p + j) mod S,  j = 0 … S − 1,
    // with o_p in [0, S) a fixed hash of the pixel's index (independent from
    // pixel to pixel, uniform). direct(lights) is, per pixel, the mean over
    // j of sample k_p(j)'s direct light Σ_l (ρ/π) E_l V_l, summed in the
    // order (j, then the lights as given), each term weighted 1/S.
    //
    // One sample per pixel: sample k_p(frameNumber mod S) of every pixel,
    // weighted 1 (so each pixel's value is its whole estimate). Over the
    // rotation o_p each is an unbiased estimate of direct(lights); successive
    // frame numbers take different samples of every pixel (while S > 1), and
    // any S successive frame numbers average to direct(lights) within float
    // rounding: per pixel and channel |mean − direct| ≤ (S + 2) L 2^−23 ·
    // direct, L the lights (every term is ≥ 0; the mean taken in double).
    // W × H shadow rays per light, traced in packets; not
    // memoised; S = 1 gives direct(lights) bit for bit. Thread-safe (calls
    // from several threads at once run in the player's pool).
    ImageRGB directPreview(const std::vector<PunctualLight>& lights, uint64_t frameNumber) const;

    // The direct layer refined pass by pass (refineDirect): the running sum of
    // samples j < samples of every pixel, each term weighted 1/S, in
    // direct(lights)'s own order, so the last pass is direct(lights) bit for bit.
    struct DirectRefinement {
        std::vector<PunctualLight> lights;  // the lights summed (refineDirect sets them)
        uint32_t samples = 0;               // samples per pixel summed so far
        uint32_t samplesPerPixel = 0;       // S of the player that refined it
        ImageRGB sum;                       // Σ_{j < samples} Σ_l term / S, per pixel
        // Every sample is in: image() is direct(lights).
        bool final() const { return samplesPerPixel > 0 && samples == samplesPerPixel; }
        // The estimate from the samples so far, sum × S / samples: unbiased
        // over the rotations o_p; when final(), sum itself (direct(lights)
        // bit for bit). Black before the first pass.
        ImageRGB image() const;
    };
    // Adds the next `count` samples per pixel (j = r.samples … r.samples +
    // count − 1, stopping at S; count 0: none) to `r` for `lights`: count × W
    // × H shadow rays per light. An `r` of other lights (or of another player,
    // or default-constructed) starts again from j = 0 for `lights`. When r
    // becomes final its sum is kept as direct()'s memo (a render() of the same
    // lights then traces no direct ray). Returns r.final(). Thread-safe for
    // distinct `r`; one `r` must not be refined from two threads at once.
    bool refineDirect(const std::vector<PunctualLight>& lights, uint32_t count,
                      DirectRefinement& r) const;
    // A pass of a still frame whose direct layer refines: refineDirect(lights,
    // count, r) first, then render(lights)'s frame with r.image() as its direct
    // layer (coverage included). Once r.final(), the frame is render(lights)'s
    // bit for bit. count × W × H shadow rays per light and one combine.
    // Thread-safe as render() for distinct `r`.
    Frame renderRefined(const std::vector<PunctualLight>& lights, uint32_t count,
                        DirectRefinement& r);

    // Runs `job` in the player's own thread pool (TBB arena): a frame written
    // this way, from another thread, while the next frame renders, takes one
    // of the pool's threads instead of competing with all of them.
    void runInPool(const std::function<void()>& job) const;

  private:
    // A frame for weights `w` (the direct layer, the combine, coverage).
    // `directLayer` given: the frame's direct layer is what it returns
    // instead of direct(lights); `withCoverage` false: no coverage.
    Frame frameFromWeights(const std::vector<PunctualLight>& lights, const std::vector<float>& w,
                           double visibilitySeconds, const Stopwatch& frameStart,
                           const std::function<ImageRGB()>& directLayer = {},
                           bool withCoverage = true, int indirectFactor = 1);
    // The indirect layer at 1/factor of the resolution per axis: each pixel
    // the mean of its factor × factor block of combine()'s (the blocks cut at
    // the image's edge: the mean of their pixels inside). A compact cache's
    // from U's block means (made on the first call per factor, then kept:
    // 4/factor² bytes per binary16 factor value), else the whole combine's.
    ImageRGB combineReduced(const std::vector<float>& weightsRgb, int factor,
                            FrameTiming* timing) const;
    struct CompactBlockMeans;
    // U's block means for `factor` (made on the first call, then kept);
    // requires prepareReducedPreview's conditions.
    const CompactBlockMeans* reducedPreviewMeans(int factor) const;
    void requireFinite(const Frame& frame) const;
    // The frame of the trees `index` with D `d` (renderWindow, renderSubset).
    Frame subsetFrame(const std::vector<PunctualLight>& lights, const std::vector<uint32_t>& index,
                      const std::vector<double>& d, const Stopwatch& frameStart);
    void loadCompact();
    // The checks against the scene above (kSceneCheck*); throws CorruptCacheError.
    void checkAgainstScene() const;

    std::string cacheDir_;
    std::unique_ptr<cache::CacheReader> reader_;
    int width_ = 0, height_ = 0;
    // Calls f(chunks, treeIndices, count) for every run of tile `tile`: the
    // cache's runs in layer order, then the trees in memory, batch by batch.
    template <class F>
    void forEachRun(uint32_t tile, F&& f) const;

    std::vector<Key> keys_;            // the cache's keys, then those added in memory
    std::vector<TreeFirstHit> trees_;  // every tree's first hit and D, in tree order
    // The trees added in memory and not yet in the reader, batch by batch
    // (addTrees): the first tree, the count, per tile their chunks.
    struct MemoryBatch {
        size_t firstTree = 0, trees = 0;
        std::shared_ptr<const std::vector<TileChunks>> tiles;
    };
    std::vector<MemoryBatch> memoryTiles_;
    std::vector<float> energies_;      // e(s), RGB per tree (see importance())
    std::vector<float> energyFloor_;   // f, RGB
    std::unique_ptr<Scene> scene_;
    std::unique_ptr<RayTracer> tracer_;
    Camera camera_;
    PlayerOptions options_;
    struct Pool;
    std::unique_ptr<Pool> pool_;
    std::unique_ptr<cache::CompactFile> compactFile_;
    cache::CompactState compactState_{};
    struct Compact;  // the compact part decoded to float, with per-thread scratch
    std::unique_ptr<Compact> compact_;
    // The compensation chains (rebuilt from the G-buffer and the build's
    // seed: the same points the precompute gathered); null when off.
    std::unique_ptr<Compensation> compensation_;
    std::vector<uint32_t> compensatedSamples_;  // samples with at least one chain point
    // Adds, to every pixel of `sum`, the terms of its samples j ∈ [jBegin,
    // jEnd) (the rotation of directPreview) for every light, each × `scale`,
    // in the order (j, light): shadow rays in packets of 16 over 4 × 4 pixel
    // blocks, one (j, light) at a time. Pixel (x, y) of `sum` takes the
    // samples of the image's pixel (factor·x + offsetX, factor·y + offsetY),
    // clamped to the image (factor 1, offsets 0: sum is the image's size).
    void accumulateDirect(const std::vector<PunctualLight>& lights, uint32_t jBegin, uint32_t jEnd,
                          float scale, ImageRGB& sum, int factor = 1, int offsetX = 0,
                          int offsetY = 0) const;
    // Memoised weights and coverages of the last kLightSetMemo light sets
    // (weights(), coverages()), most recent last.
    struct LightSetMemo {
        std::vector<PunctualLight> lights;
        std::shared_ptr<const std::vector<float>> weights;    // null until asked
        std::shared_ptr<const std::vector<double>> coverage;  // null until asked
    };
    std::shared_ptr<const std::vector<float>> memoWeights(
        const std::vector<PunctualLight>& lights) const;
    mutable std::mutex memoMutex_;
    mutable std::vector<LightSetMemo> memo_;
    // The last direct layer and its lights (direct()).
    mutable std::mutex directMutex_;
    mutable std::vector<PunctualLight> directLights_;
    mutable std::shared_ptr<const ImageRGB> directImage_;
    // The direct layer's own camera samples (empty: the G-buffer's) and their count per pixel.
    std::vector<cache::GBufferSample> directSamples_;
    uint32_t directSpp_ = 0;
};

}  // namespace relume
