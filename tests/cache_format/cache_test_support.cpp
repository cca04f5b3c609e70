#include "cache_test_support.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>

#include <stdlib.h>
#include <unistd.h>

#include <xxhash.h>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/parse.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"

#include "relume/cache_format/reseal.h"

namespace relume::cache::test {

namespace fs = std::filesystem;

TempDir::TempDir() {
    const std::string base = std::string(RELUME_BINARY_DIR) + "/test-tmp";
    fs::create_directories(base);
    std::string pattern = base + "/cache-XXXXXX";
    if (!::mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
}

TempDir::~TempDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
}

std::vector<uint8_t> readBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot read " + path);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

void writeBytes(const std::string& path, const std::vector<uint8_t>& bytes) {
    // Unlink rather than truncate: ext4 flushes a file truncated and rewritten
    // at close (auto_da_alloc), which made the many small rewrites of the
    // bad-cache tests wait on the disk.
    ::unlink(path.c_str());
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    if (!out) throw std::runtime_error("cannot write " + path);
}

void copyDirectory(const std::string& from, const std::string& to) {
    fs::create_directories(to);
    for (const auto& entry : fs::directory_iterator(from)) {
        fs::copy_file(entry.path(), fs::path(to) / entry.path().filename(),
                      fs::copy_options::overwrite_existing);
    }
}

uint64_t fileChecksum(const std::string& path) {
    const auto bytes = readBytes(path);
    return XXH64(bytes.data(), bytes.size(), 0);
}

template <class T>
T loadAt(const std::vector<uint8_t>& bytes, uint64_t offset) {
    T value;
    std::memcpy(&value, bytes.data() + offset, sizeof value);
    return value;
}
template <class T>
void storeAt(std::vector<uint8_t>& bytes, uint64_t offset, const T& value) {
    std::memcpy(bytes.data() + offset, &value, sizeof value);
}
template uint32_t loadAt<uint32_t>(const std::vector<uint8_t>&, uint64_t);
template uint64_t loadAt<uint64_t>(const std::vector<uint8_t>&, uint64_t);
template SectionEntry loadAt<SectionEntry>(const std::vector<uint8_t>&, uint64_t);
template void storeAt<uint32_t>(std::vector<uint8_t>&, uint64_t, const uint32_t&);
template void storeAt<uint64_t>(std::vector<uint8_t>&, uint64_t, const uint64_t&);
template void storeAt<double>(std::vector<uint8_t>&, uint64_t, const double&);
template void storeAt<float>(std::vector<uint8_t>&, uint64_t, const float&);

SectionEntry sectionOf(const std::vector<uint8_t>& m, uint32_t type) {
    return loadAt<SectionEntry>(m, sectionEntryOffset(m, type));
}

uint64_t sectionEntryOffset(const std::vector<uint8_t>& m, uint32_t type) {
    const uint32_t count = loadAt<uint32_t>(m, offsetof(ManifestHeader, sectionCount));
    for (uint32_t i = 0; i < count; ++i) {
        const uint64_t at = sizeof(ManifestHeader) + uint64_t{i} * sizeof(SectionEntry);
        if (loadAt<uint32_t>(m, at) == type) return at;
    }
    throw std::runtime_error("section not found");
}

void resealSegment(std::vector<uint8_t>& s, std::vector<uint8_t>& manifest, uint32_t segmentIndex) {
    const uint64_t indexChecksum = cache::resealSegment(s);
    const SectionEntry segs = sectionOf(manifest, kSectionSegments);
    storeAt(manifest,
            segs.offset + uint64_t{segmentIndex} * sizeof(SegmentRecord) +
                offsetof(SegmentRecord, indexChecksum),
            indexChecksum);
    cache::resealManifest(manifest);
}

namespace {

uint64_t mix(uint64_t a, uint64_t b, uint64_t c) {
    const uint64_t parts[3] = {a, b, c};
    return XXH64(parts, sizeof parts, 0x5eed);
}

}  // namespace

CacheSetup Synthetic::setup() const {
    CacheSetup s;
    s.width = width;
    s.height = height;
    s.samplesPerPixel = samplesPerPixel;
    s.camera = CameraRecord{{0.0f, 1.0f, 3.0f}, {1, 0, 0, 0, 1, 0, 0, 0, 1}, 0.7f, 0};
    s.sceneHash = mix(seed, 1, 2);
    return s;
}

std::vector<GBufferSample> Synthetic::gbuffer() const {
    std::vector<GBufferSample> samples(uint64_t{width} * height * samplesPerPixel);
    for (size_t i = 0; i < samples.size(); ++i) {
        const float f = static_cast<float>(i);
        // A hit's normal faces the camera at (0, 1, 3); a miss stores zeros (§9).
        if (i % 7)
            samples[i] =
                GBufferSample{{f, 0.5f * f, -f}, {0, 0, 1}, {0.5f, 0.25f, 0.125f}, kGBufferFlagHit};
    }
    return samples;
}

LayerSetup Synthetic::layer(uint32_t firstKey, uint32_t firstTree, uint32_t existingKeys) const {
    LayerSetup layer;
    layer.seed = seed;
    layer.settings = "{\"seed\": " + std::to_string(seed) + "}";
    for (uint32_t k = 0; k < keyCount; ++k) {
        const float x = static_cast<float>(firstKey + k);
        // 1/∫a dω of the cones (spec §4.7): 1/4π for a point.
        const float peak =
            k % 2 ? static_cast<float>(1.0 / spotSolidAngleSr(0.3f, 0.6f)) : 0.0795774715f;
        layer.keys.push_back(KeyRecord{{x, 2.0f, 0.0f},
                                       {0, -1, 0},
                                       static_cast<uint32_t>(k % 2),
                                       // n_k: the trees below that name this key
                                       treeCount / keyCount + (k < treeCount % keyCount ? 1 : 0),
                                       k % 2 ? 0.3f : 0.0f,
                                       k % 2 ? 0.6f : 0.0f,
                                       peak,
                                       {1.0f, 0.9f, 0.8f},
                                       0,
                                       0});
    }
    for (uint32_t t = 0; t < treeCount; ++t) {
        const float f = static_cast<float>(firstTree + t);
        // Each tree names a key of its own layer, round robin, so that every key's
        // treesShot counts exactly its trees (the reader checks it).
        layer.trees.push_back(TreeRecord{existingKeys + t % keyCount,
                                         0,
                                         {f, 0, 1},
                                         {0, 1, 0},
                                         {0.7f, 0.6f, 0.5f},
                                         0,
                                         0.25 + static_cast<double>(f),
                                         0});
    }
    return layer;
}

bool Synthetic::present(uint32_t tree, uint32_t tile) const {
    return static_cast<double>(mix(seed, tree, tile) % 1000000) < density * 1e6;
}

std::vector<uint8_t> Synthetic::chunk(uint32_t tree, uint32_t tile) const {
    std::vector<uint8_t> bytes(kChunkBytes, 0);
    std::mt19937_64 rng(mix(seed, tree, tile + 0x10000));
    const uint32_t tilesX = tilesAlong(width);
    const uint32_t x0 = tile % tilesX * kTileSize, y0 = tile / tilesX * kTileSize;
    for (int n = 0; n < 40; ++n) {
        // Pixel 0 (always inside the image) first, so that no chunk is black.
        const uint32_t p = n == 0 ? 0 : static_cast<uint32_t>(rng() % kPixelsPerTile);
        if (x0 + p % kTileSize >= width || y0 + p / kTileSize >= height) continue;
        const uint64_t r = rng();
        for (int c = 0; c < 4; ++c) bytes[4 * p + c] = static_cast<uint8_t>(r >> (8 * c));
        bytes[4 * p + 3] |= 1;  // never black
    }
    return bytes;
}

void Synthetic::writeTile(CacheWriter& writer, uint32_t tile, uint32_t firstTree) const {
    writer.beginTile(tile);
    for (uint32_t t = firstTree; t < firstTree + treeCount; ++t) {
        if (present(t, tile)) writer.addChunk(t, chunk(t, tile).data());
    }
    writer.endTile();
}

void writeGoldenCache(const std::string& directory) {
    CacheSetup setup;
    setup.width = 33;  // two tiles across, the second 1 pixel wide
    setup.height = 1;
    setup.samplesPerPixel = 1;
    setup.camera = CameraRecord{{0.0f, 1.0f, 4.0f}, {1, 0, 0, 0, 1, 0, 0, 0, 1}, 0.5f, 0};
    setup.sceneHash = 0x0123456789abcdefull;
    std::vector<GBufferSample> gbuffer(33);
    gbuffer[0] = GBufferSample{{0.0f, 0.0f, -1.0f}, {0, 0, 1}, {0.5f, 0.5f, 0.5f}, kGBufferFlagHit};
    gbuffer[32] =
        GBufferSample{{1.0f, 0.0f, -1.0f}, {0, 0, 1}, {0.75f, 0.5f, 0.25f}, kGBufferFlagHit};
    LayerSetup layer;
    layer.seed = 42;
    layer.settings = "{\"trees\":2}";
    layer.keys.push_back(KeyRecord{
        {0.0f, 1.0f, 0.0f}, {0, -1, 0}, 0, 2, 0.0f, 0.0f, 0.0795774715f, {1.0f, 1.0f, 1.0f}, 0, 0});
    layer.trees.push_back(TreeRecord{0, 0, {0, 0, -1}, {0, 0, 1}, {0.5f, 0.5f, 0.5f}, 0, 0.5, 0});
    layer.trees.push_back(
        TreeRecord{0, 0, {1, 0, -1}, {0, 0, 1}, {0.75f, 0.5f, 0.25f}, 0, 0.25, 0});
    WriterOptions options;
    options.syncToDisk = false;
    CacheWriter writer = CacheWriter::create(directory, setup, gbuffer, layer, options);
    std::vector<uint8_t> chunk(kChunkBytes, 0);
    // Tile 0: tree 0 lights pixel 0 (RGBE 128,64,32,129 = 1.0039, 0.5039, 0.2539);
    // tree 1 is black there and stores nothing.
    const uint8_t pixel0[4] = {128, 64, 32, 129};
    std::memcpy(chunk.data(), pixel0, 4);
    std::vector<uint8_t> black(kChunkBytes, 0);
    writer.beginTile(0);
    writer.addChunk(0, chunk.data());
    writer.addChunk(1, black.data());
    writer.endTile();
    // Tile 1 (pixel x = 32): both trees.
    std::vector<uint8_t> a(kChunkBytes, 0), b(kChunkBytes, 0);
    const uint8_t pa[4] = {200, 100, 50, 120}, pb[4] = {255, 255, 255, 136};
    std::memcpy(a.data(), pa, 4);
    std::memcpy(b.data(), pb, 4);
    writer.beginTile(1);
    writer.addChunk(0, a.data());
    writer.addChunk(1, b.data());
    writer.endTile();
    writer.commit();
    writeGoldenCompact(directory);
}

// The golden compact part: exact factors by hand. Every stored image is one
// pixel (pixel 0 of its tile), so column s of A_t is c_s at rows 0, 1024 and
// 2048: tile 0 is rank 1 (u = c_0/|c_0|, σ = |c_0|, v = 1), tile 1 rank 2
// (u_j = c_j/|c_j|, σ_j = |c_j|, V = I). The residuals in the header are
// measured in double on the binary16-rounded U.
void writeGoldenCompact(const std::string& directory) {
    const CacheReader reader(directory);
    CompactWriter writer(directory, reader.manifest(), false);
    double norm2 = 0, residual2 = 0, worst = 0;
    for (uint32_t t = 0; t < 2; ++t) {
        CompactTileFactors f;
        double tileNorm2 = 0, tileResidual2 = 0;
        for (const TileRun& run : reader.tile(t))
            for (uint32_t i = 0; i < run.chunkCount; ++i) {
                float plane[kCompactRows];
                decodeRgbeChunk(run.chunk(i), plane);
                double length2 = 0;
                for (int c = 0; c < 3; ++c)
                    length2 += double(plane[c * 1024]) * double(plane[c * 1024]);
                const float length = static_cast<float>(std::sqrt(length2));
                f.trees.push_back(run.treeIndices[i]);
                f.sigma.push_back(length);
                std::vector<float> u(kCompactRows, 0.0f);
                for (int c = 0; c < 3; ++c) u[c * 1024] = plane[c * 1024] / length;
                roundToHalf(u);
                for (int c = 0; c < 3; ++c) {
                    const double d = double(plane[c * 1024]) - double(length) * double(u[c * 1024]);
                    tileResidual2 += d * d;
                }
                tileNorm2 += length2;
                f.u.insert(f.u.end(), u.begin(), u.end());
            }
        const size_t r = f.trees.size();
        f.vt.assign(r * r, 0.0f);
        for (size_t j = 0; j < r; ++j) f.vt[j * r + j] = 1.0f;
        writer.writeTile(t, f);
        norm2 += tileNorm2, residual2 += tileResidual2;
        worst = std::max(worst, std::sqrt(tileResidual2 / tileNorm2));
    }
    CompactSummary summary;
    summary.tolerance = 0.01f;
    summary.worstTileResidual = static_cast<float>(worst);
    summary.overallResidual = static_cast<float>(std::sqrt(residual2 / norm2));
    writer.finish(summary);
}

std::string goldenDirectory() {
    return std::string(RELUME_SOURCE_DIR) + "/tests/cache_format/data/golden.relume";
}

CompactSummary syntheticCompactSummary() {
    CompactSummary summary;
    summary.tolerance = 0.02f;
    summary.worstTileResidual = 0.015f;
    summary.overallResidual = 0.01f;
    summary.checkFrames = 3;
    summary.checkWorstRelativeRmse = 0.007f;
    summary.checkWorstMeanError = 0.0004f;
    return summary;
}

}  // namespace relume::cache::test
