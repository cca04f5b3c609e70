// Helpers for the cache_format tests: temporary directories, file bytes,
// deterministic synthetic caches, the golden cache, and resealing edited
// files (recomputing checksums) so that a test can reach the check behind them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/format.h"
#include "relume/cache_format/reseal.h"
#include "relume/cache_format/writer.h"

namespace relume::cache::test {

// A fresh directory under the build tree, removed (with its contents) on destruction.
class TempDir {
  public:
    TempDir();
    ~TempDir();
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    const std::string& path() const { return path_; }
    std::string operator/(const std::string& name) const { return path_ + "/" + name; }

  private:
    std::string path_;
};

std::vector<uint8_t> readBytes(const std::string& path);
void writeBytes(const std::string& path, const std::vector<uint8_t>& bytes);
void copyDirectory(const std::string& from, const std::string& to);
uint64_t fileChecksum(const std::string& path);

template <class T>
T loadAt(const std::vector<uint8_t>& bytes, uint64_t offset);
template <class T>
void storeAt(std::vector<uint8_t>& bytes, uint64_t offset, const T& value);

// cache::resealManifest (reseal.h), for the tests' unqualified calls.
inline void resealManifest(std::vector<uint8_t>& manifest) {
    cache::resealManifest(manifest);
}
// Recomputes a segment's index checksum and header checksum, and copies the
// new index checksum into the manifest's record of segment `segmentIndex`
// (then reseals the manifest).
void resealSegment(std::vector<uint8_t>& segment, std::vector<uint8_t>& manifest,
                   uint32_t segmentIndex);
// The section entry of `type` in a manifest's bytes.
SectionEntry sectionOf(const std::vector<uint8_t>& manifest, uint32_t type);
uint64_t sectionEntryOffset(const std::vector<uint8_t>& manifest, uint32_t type);

// Deterministic synthetic content: whether tree `tree` is present in tile
// `tile` (with probability `density`), and its chunk (a few non-black pixels,
// random exponents, black outside the image).
struct Synthetic {
    uint64_t seed = 1;
    uint32_t width = 100;
    uint32_t height = 70;
    uint32_t samplesPerPixel = 2;
    uint32_t keyCount = 3;
    uint32_t treeCount = 40;
    double density = 0.3;

    CacheSetup setup() const;
    std::vector<GBufferSample> gbuffer() const;
    LayerSetup layer(uint32_t firstKey, uint32_t firstTree, uint32_t existingKeys) const;
    bool present(uint32_t tree, uint32_t tile) const;
    std::vector<uint8_t> chunk(uint32_t tree, uint32_t tile) const;
    // Writes tile `tile` for the trees [firstTree, firstTree + treeCount).
    void writeTile(CacheWriter& writer, uint32_t tile, uint32_t firstTree) const;
};

// The golden cache of tests/cache_format/data/golden.relume and of the hex
// dump in docs/cache-format.md.
void writeGoldenCache(const std::string& directory);
// Its compact part (writeGoldenCache writes it too).
void writeGoldenCompact(const std::string& directory);
// The summary the synthetic compact parts of the tests carry (T = 0.02).
CompactSummary syntheticCompactSummary();
std::string goldenDirectory();  // in the source tree

}  // namespace relume::cache::test
