// libFuzzer target over the cache's metadata and index parsers: the input is
// one file of a cache, a manifest (manifest.rlm), a segment (*.rlb) or a
// compact part (compact.rlc, parsed against the golden cache's manifest),
// told apart by its magic. Every input must end in success or a CacheError; any
// other exception, crash, out-of-bounds read, leak or undefined behaviour is
// a finding. Seed the corpus with the golden cache's files.
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <vector>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/parse.h"
#include "relume/cache_format/reseal.h"

#include <xxhash.h>

using namespace relume::cache;

namespace {

// Reads every record a parsed manifest exposes, so that ASan sees the ranges.
uint64_t touchManifest(const ManifestView& view) {
    uint64_t sum = view.info->cacheId + view.camera->reserved;
    for (const KeyRecord& key : view.keys) sum += key.treesShot;
    for (const TreeRecord& tree : view.trees) sum += tree.keyIndex;
    for (const SegmentRecord& segment : view.segments) sum += segment.fileSize;
    for (const GBufferSample& sample : view.gbuffer) sum += sample.flags;
    for (uint32_t l = 0; l < view.layers.size(); ++l) sum += view.layerSettings(l).size();
    return sum;
}

uint64_t parseSegment(const uint8_t* bytes, size_t size) {
    const SegmentHeader header = parseSegmentHeader(bytes, size, "fuzz.rlb");
    // Rules a small cache could have: the run checks are then reachable.
    const SegmentRules rules{64, 0, 1024};
    std::vector<uint32_t> marks(rules.tileCount, 0);
    const auto runs =
        parseSegmentIndex(header, bytes + header.indexOffset, rules, &marks, "fuzz.rlb");
    // What the reader does on first use of each tile: checksum its chunks.
    const uint8_t* checksums = bytes + header.indexOffset + runs.size() * sizeof(RunEntry) +
                               alignUp8(4 * header.chunkCount);
    uint64_t mismatches = 0;
    for (const RunEntry& run : runs) {
        for (uint32_t i = 0; i < run.chunkCount; ++i) {
            const uint64_t chunk = run.firstChunk + i;
            uint64_t expected;
            std::memcpy(&expected, checksums + 8 * chunk, 8);
            mismatches += XXH64(bytes + kSegmentHeaderBytes + chunk * kChunkBytes, kChunkBytes,
                                kChecksumSeed) != expected;
        }
    }
    return mismatches;
}

// The golden cache's manifest (tests/cache_format/data/golden.relume), which
// a compact part is checked against: its seed in the corpus is that cache's.
const ManifestView& goldenManifest() {
    static const std::vector<uint8_t> bytes = [] {
        std::ifstream in(RELUME_SOURCE_DIR "/tests/cache_format/data/golden.relume/manifest.rlm",
                         std::ios::binary);
        return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
    }();
    static const ManifestView view = parseManifest(bytes.data(), bytes.size(), "golden.rlm");
    return view;
}

uint64_t parseCompactPart(const uint8_t* bytes, size_t size) {
    bool stale = false;
    const CompactView view = parseCompact(bytes, size, "fuzz.rlc", goldenManifest(), &stale);
    if (stale) return 1;
    // What the player does on opening: decode every value.
    uint64_t sum = 0;
    for (uint32_t t = 0; t < view.tiles.size(); ++t) {
        const CompactTileFactors f = view.decode(t);
        sum += f.trees.size() + f.u.size() + f.vt.size() + (f.sigma.empty() ? 0 : 1);
    }
    return sum;
}

// Parses one file; a CacheError is the expected way to refuse it.
uint64_t parseOne(const std::vector<uint8_t>& copy) {
    const uint8_t* bytes = copy.data();
    const size_t size = copy.size();
    try {
        if (size >= 8 && std::memcmp(bytes, kSegmentMagic, 8) == 0)
            return parseSegment(bytes, size);
        if (size >= 8 && std::memcmp(bytes, kCompactMagic, 8) == 0)
            return parseCompactPart(bytes, size);
        ReaderLimits limits;  // smaller than the defaults, to keep each run fast
        limits.maxWidth = 4096;
        limits.maxHeight = 4096;
        limits.maxSamplesPerPixel = 16;
        return touchManifest(parseManifest(bytes, size, "fuzz.rlm", limits));
    } catch (const CacheError&) {
        return 0;
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    // The parsers view records in place and require 8-byte alignment: an
    // exact-size heap copy (operator new aligns to 16) keeps ASan's redzone
    // right after the last byte, so even a 1-byte over-read is caught.
    std::vector<uint8_t> copy(data, data + size);
    volatile uint64_t sink = parseOne(copy);
    // Random mutations almost never keep the checksums right, so parse a
    // copy with recomputed checksums too: that reaches the checks behind them.
    if (size >= 8 && std::memcmp(copy.data(), kSegmentMagic, 8) == 0) {
        resealSegment(copy);
    } else if (size >= 8 && std::memcmp(copy.data(), kCompactMagic, 8) == 0) {
        resealCompact(copy);
    } else {
        resealManifest(copy);
    }
    sink = sink + parseOne(copy);
    (void)sink;
    return 0;
}
