#include "box_cache.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "relume/precompute/precompute.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume::test {

namespace fs = std::filesystem;

namespace {

// Bakes the box scene into DIR/box.gltf and DIR/<cache name>.
void bakeBoxCache(const fs::path& dir, const std::string& cacheName, int width, int height,
                  uint64_t seed, uint32_t compensationRays) {
    const std::string scenePath = (dir / "box.gltf").string();
    defaultCornellScene(6).write(scenePath);
    Scene scene = loadGltf(scenePath);
    std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 24);
    PrecomputeSettings s;
    s.width = width;
    s.height = height;
    s.seed = seed;
    s.quiet = true;
    s.syncToDisk = false;
    s.clampDistance = defaultClampDistance(scene);
    s.compensationRays = compensationRays;
    runPrecompute(scene, scene.camera(), keys, s, (dir / cacheName).string(),
                  recordedSettings(s, keys, scenePath), false);
}

std::string environment(const char* name) {
    const char* value = std::getenv(name);
    return value ? value : "";
}

// What makes one bake of the same parameters differ from another: the test
// program itself (relinked whenever a library it uses changes) and the ISAs
// the passes force (scripts/check.sh), which change the bake's bits.
struct BakeIdentity {
    std::string program;  // "-relume_view_tests-"
    std::string build;    // the program's size and modification time
    std::string isa;      // the forced ISAs
    std::string name() const { return program + build + isa; }
};

BakeIdentity bakeIdentity() {
    std::error_code ec;
    const fs::path self = fs::read_symlink("/proc/self/exe", ec);
    struct stat st {};
    ::stat(self.c_str(), &st);
    return {"-" + self.filename().string() + "-",
            std::to_string(st.st_size) + "-" + std::to_string(st.st_mtim.tv_sec) + "." +
                std::to_string(st.st_mtim.tv_nsec),
            "-isa" + environment("RELUME_EMBREE_ISA") + "-simd" + environment("RELUME_SIMD")};
}

// The bakes (and their lock files) of earlier builds of this program: stale
// for good, removed so that the build tree does not grow with every relink.
void removeEarlierBuildsBakes(const fs::path& root, const BakeIdentity& id) {
    std::error_code ec;
    std::vector<fs::path> stale;
    for (const fs::directory_entry& e : fs::directory_iterator(root, ec)) {
        const std::string name = e.path().filename().string();
        if (name.find(id.program) != std::string::npos &&
            name.find(id.program + id.build) == std::string::npos)
            stale.push_back(e.path());
    }
    for (const fs::path& p : stale) fs::remove_all(p, ec);
}

}  // namespace

std::string buildBoxCache(const TempDir& dir, int width, int height, uint64_t seed,
                          uint32_t compensationRays) {
    // Baked once per test program, parameters and forced ISA, under the build
    // tree, and copied into DIR for each caller: every case is a process of
    // its own (ctest), and the suites' fixtures would otherwise bake the same
    // cache again in each (0.2 s in Release, 0.7 s under ASan). The bake is
    // deterministic, so a copy is the cache the caller would have baked, with
    // its scene recorded at the shared copy's box.gltf.
    const std::string cacheName = compensationRays > 0 ? "compensated" : "cache";
    const fs::path root = fs::path(RELUME_BINARY_DIR) / "tests" / "box-caches";
    const BakeIdentity id = bakeIdentity();
    const fs::path shared =
        root / (std::to_string(width) + "x" + std::to_string(height) + "-seed" +
                std::to_string(seed) + "-c" + std::to_string(compensationRays) + id.name());
    fs::create_directories(root);
    const std::string lockPath = shared.string() + ".lock";
    const int lock = ::open(lockPath.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock < 0 || ::flock(lock, LOCK_EX) != 0)
        throw std::runtime_error(lockPath + ": cannot lock");
    try {
        if (!fs::exists(shared / "complete")) {
            fs::remove_all(shared);
            fs::create_directories(shared);
            bakeBoxCache(shared, cacheName, width, height, seed, compensationRays);
            std::ofstream(shared / "complete") << "baked\n";
            removeEarlierBuildsBakes(root, id);
        }
        fs::copy(shared / "box.gltf", dir.file("box.gltf"), fs::copy_options::overwrite_existing);
        fs::copy(shared / cacheName, dir.file(cacheName), fs::copy_options::recursive);
    } catch (...) {
        ::close(lock);
        throw;
    }
    ::close(lock);
    return dir.file(cacheName);
}

}  // namespace relume::test
