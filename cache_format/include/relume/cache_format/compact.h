// The compact part of a cache (compact.rlc, docs/cache-format.md §10): per
// tile, a low-rank factorisation A_t ≈ U_t · diag(σ_t) · V_tᵀ of the tile's
// (3072 pixel-channels × n_t trees) image matrix, so that a frame's tile is
// U_t · (diag(σ_t) · V_tᵀ · W_t) for the tile's per-tree RGB weights W_t
// (n_t × 3): O(r_t · (3072 + 3 n_t)) instead of O(3072 · n_t).
//
// This library only stores and validates the factors; computing them (Eigen)
// is the player library's relume-compact. A compact part belongs to one
// state of its cache's images: it names the manifest's cacheId and the
// checksum of its SEGS section, and a cache resumed or grown since has
// another, which makes the part *stale* (ignored by the player, reported by
// inspect), never wrong.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "relume/cache_format/format.h"
#include "relume/cache_format/parse.h"
#include "relume/cache_format/span.h"

namespace relume::cache {

// IEEE 754 binary16 from binary32, rounding to nearest even; overflow gives
// ±infinity, NaN stays NaN (Imath's half). And back, exactly.
uint16_t halfFromFloat(float value);
float floatFromHalf(uint16_t half);
// Rounds every value to the nearest binary16 (as stored), in place.
void roundToHalf(std::vector<float>& values);

// The identity of a manifest's images: XXH64 of its SEGS records, which is
// the SEGS section's checksum in the section table.
uint64_t compactImagesChecksum(const ManifestView& manifest);

// One tile's factors in float: what a builder hands the writer and what a
// reader decodes. rank r, n = trees.size().
struct CompactTileFactors {
    std::vector<uint32_t> trees;  // n global tree indices, strictly ascending
    std::vector<float> sigma;     // r singular values, finite, ≥ 0
    std::vector<float> u;         // r × 3072: column j at [3072 j, 3072 (j + 1))
    std::vector<float> vt;        // r × n: row j at [n j, n (j + 1))
    uint32_t rank() const { return static_cast<uint32_t>(sigma.size()); }
};

// What the builder measured, written into the header (§10.1).
struct CompactSummary {
    uint32_t maxRank = 0;
    float tolerance = 0;
    float worstTileResidual = 0;
    float overallResidual = 0;
    uint32_t checkFrames = 0;
    float checkWorstRelativeRmse = 0;
    float checkWorstMeanError = 0;
};

// A validated compact.rlc held in memory (views into its bytes, which must
// outlive it).
struct CompactView {
    CompactHeader header{};
    Span<CompactTileEntry> tiles;
    const uint8_t* bytes = nullptr;

    const float* sigma(uint32_t tile) const;
    const uint32_t* trees(uint32_t tile) const;
    const uint16_t* u(uint32_t tile) const;   // rank × 3072 halves
    const uint16_t* vt(uint32_t tile) const;  // rank × columns halves
    CompactTileFactors decode(uint32_t tile) const;
};

// Parses and validates a compact part against its cache's manifest. A part
// for other image data (imagesChecksum or tree count differ) sets *stale and
// returns after the header checks, its tiles unchecked. Every failure is a
// CorruptCacheError naming the file, the element ("header", "tile table",
// "tile 17"), the offset and expected versus found (UnsupportedCacheError for
// a newer version or an unknown required feature). `bytes` is 8-aligned.
CompactView parseCompact(const uint8_t* bytes, uint64_t size, const std::string& fileName,
                         const ManifestView& manifest, bool* stale);

enum class CompactState {
    Absent,   // no compact.rlc: the cache plays exactly
    Stale,    // built for an earlier state of the cache's images
    Current,  // valid for this cache
};

// A cache's compact.rlc, memory-mapped and validated on open. Thread-safe
// for reading once constructed.
class CompactFile {
  public:
    // Throws CorruptCacheError (a damaged part) or CacheIoError.
    CompactFile(const std::string& cacheDirectory, const ManifestView& manifest);
    ~CompactFile();
    CompactFile(CompactFile&&) noexcept;
    CompactFile& operator=(CompactFile&&) noexcept;

    CompactState state() const;
    const std::string& path() const;
    uint64_t fileBytes() const;
    // Valid when state() is Current (the header alone when Stale).
    const CompactView& view() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Writes DIR/compact.rlc tile by tile, atomically: blocks stream into
// compact.rlc.tmp, finish() writes the tile table and header, fsyncs and
// renames it into place (fsync of the directory). A crash before that leaves
// the previous compact.rlc, or none. Not thread-safe. Factors are rounded to
// binary16 here (roundToHalf first for the exact stored values).
// One tile's block as the file holds it (§10.3), encoded by
// CompactWriter::encodeTile and written by writeEncodedTile.
struct EncodedCompactTile {
    uint32_t rank = 0, columns = 0;
    uint64_t size = 0;           // the block's bytes, before its padding to 8
    uint64_t checksum = 0;       // XXH64 of those
    std::vector<uint8_t> bytes;  // the block padded to a multiple of 8 bytes
};

class CompactWriter {
  public:
    // `manifest`: the cache's, as read now (its cacheId, images and tiles).
    CompactWriter(const std::string& cacheDirectory, const ManifestView& manifest,
                  bool syncToDisk = true);
    ~CompactWriter();  // removes the temporary file unless finished
    CompactWriter(const CompactWriter&) = delete;
    CompactWriter& operator=(const CompactWriter&) = delete;

    // Tiles in ascending order, each exactly once. Throws
    // std::invalid_argument for factors of the wrong shape, and
    // std::range_error (one line: the file, the tile, the value) for values
    // the reader would refuse once stored (§10.3: σ not finite or negative, a
    // U or V value not finite in binary16): the part is then never committed.
    void writeTile(uint32_t tileIndex, const CompactTileFactors& factors);
    // writeTile in two steps, so that a builder encodes tiles in parallel
    // and writes them in order: encodeTile checks and encodes (binary16
    // factors, the checksum) and throws what writeTile throws; it is const
    // and thread-safe. writeEncodedTile writes tiles in ascending order, each
    // exactly once (std::invalid_argument otherwise).
    EncodedCompactTile encodeTile(uint32_t tileIndex, const CompactTileFactors& factors) const;
    void writeEncodedTile(uint32_t tileIndex, const EncodedCompactTile& tile);
    // After the last tile; returns the file's size. Throws std::range_error,
    // committing nothing, for a summary the reader would refuse (§10.1: the
    // measured fields finite and ≥ 0, the tolerance within (0, 1]).
    uint64_t finish(const CompactSummary& summary);

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Recomputes every checksum of an edited compact part in memory (tests and
// the fuzz target reach the checks behind them). Ranges that do not fit are
// left alone.
void resealCompact(std::vector<uint8_t>& compact);

}  // namespace relume::cache
