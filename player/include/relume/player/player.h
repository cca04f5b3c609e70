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
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "relume/core/image.h"
#include "relume/estimator/key.h"
#include "relume/estimator/tree.h"
#include "relume/scene/camera.h"
#include "relume/scene/light.h"

namespace relume {

namespace cache {
class CacheReader;
}
class Scene;
class RayTracer;

struct PlayerOptions {
    std::string scenePath;  // empty: the scene recorded in the cache's settings
    int threads = 0;        // 0: all cores
    bool verifyChecksums = true;
    int coverageProbes = 256;         // probe rays per light for the coverage estimate
    bool forceScalarCombine = false;  // the scalar RGBE kernel even where AVX2 is available (tests)
};

struct FrameTiming {
    double visibility = 0, direct = 0, combine = 0, coverage = 0;  // seconds
    uint64_t chunksRead = 0;     // RGBE chunks accumulated (4 KiB each)
    uint64_t treesWeighted = 0;  // trees with a non-zero weight
};

struct Frame {
    ImageRGB direct, indirect;
    std::vector<double> coverage;  // per light, in [0, 1]
    FrameTiming timing;
};

class CachePlayer {
  public:
    // Opens the cache and its scene; checks the scene's hash against the
    // cache's. Throws cache errors, FileError (SceneError for the scene), or std::runtime_error.
    CachePlayer(const std::string& cacheDir, const PlayerOptions& options);
    ~CachePlayer();

    int width() const;
    int height() const;
    const Camera& camera() const { return camera_; }
    const Scene& scene() const { return *scene_; }
    const cache::CacheReader& reader() const { return *reader_; }

    // The keys the cache was built from, as playback lights.
    std::vector<PunctualLight> keyLights() const;

    // One frame for any set of lights (colours, intensities, cones all free).
    // Throws FileError naming the cache and the first tile when the frame
    // would hold a non-finite pixel (a chunk whose values overflow float once
    // weighted): never an image with NaN or Inf in it.
    // Thread-safe with respect to the cache; uses the player's thread pool.
    Frame render(const std::vector<PunctualLight>& lights);
    // The paper's baseline at key frame `key`: only that key's trees, with
    // W(s) = I_f(ω0) / (n_f · pl_f(ω0)).
    Frame renderNoReuse(uint32_t key);

    // Fraction of the light's emitted power that reaches the scene and whose
    // first hit has D > 0 (some key could have shot it), from `probes` rays.
    double coverage(const PunctualLight& light, uint64_t seed = 1) const;

    // The per-tree weights (RGB, interleaved) for `lights`: exposed for tests.
    std::vector<float> weights(const std::vector<PunctualLight>& lights) const;
    // The indirect layer for given per-tree RGB weights.
    ImageRGB combine(const std::vector<float>& weightsRgb, FrameTiming* timing = nullptr) const;
    ImageRGB direct(const std::vector<PunctualLight>& lights) const;

    // Runs `job` in the player's own thread pool (TBB arena): a frame written
    // this way, from another thread, while the next frame renders, takes one
    // of the pool's threads instead of competing with all of them.
    void runInPool(const std::function<void()>& job) const;

  private:
    void requireFinite(const Frame& frame) const;

    std::string cacheDir_;
    std::unique_ptr<cache::CacheReader> reader_;
    std::vector<Key> keys_;            // the cache's keys (its layer-0 records)
    std::vector<TreeFirstHit> trees_;  // every tree's first hit and D, in tree order
    std::unique_ptr<Scene> scene_;
    std::unique_ptr<RayTracer> tracer_;
    Camera camera_;
    PlayerOptions options_;
    struct Pool;
    std::unique_ptr<Pool> pool_;
};

// The command-line program relume-player; returns the exit code.
int playerMain(int argc, const char* const* argv);

}  // namespace relume
