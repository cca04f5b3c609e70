// The relume cache format, version 1: every constant and on-disk record of
// docs/cache-format.md, mirrored here. The spec wins over this header: when
// the two disagree, this header is the bug.
//
// All multi-byte fields are little-endian. The records below are the on-disk
// layout byte for byte (static_asserts pin every size and offset), so a reader
// on a little-endian host can use them in place in a memory-mapped file.
#pragma once

#include <cstddef>
#include <cstdint>

namespace relume::cache {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the cache is little-endian and records are used in place");

// ---- Files of a cache directory ------------------------------------------

inline constexpr const char* kManifestFileName = "manifest.rlm";
// Segment n is "segment-%06u.rlb" (n = its index in the SEGS table).
inline constexpr const char* kSegmentFilePrefix = "segment-";
inline constexpr const char* kSegmentFileSuffix = ".rlb";
// Suffix of files being written; a reader never opens them, a writer removes them.
inline constexpr const char* kTemporarySuffix = ".tmp";

// ---- Magic, version, features --------------------------------------------

// PNG-style: a non-ASCII first byte, the name, CR LF, ^Z, LF, so that text-mode
// transfers and truncation to 7 bits are detected by the magic alone.
inline constexpr unsigned char kManifestMagic[8] = {0x89, 'R', 'L', 'M', 0x0D, 0x0A, 0x1A, 0x0A};
inline constexpr unsigned char kSegmentMagic[8] = {0x89, 'R', 'L', 'B', 0x0D, 0x0A, 0x1A, 0x0A};

inline constexpr uint32_t kFormatVersion = 1;

// Feature bits. A reader rejects a file whose requiredFeatures has a bit it
// does not know, and ignores unknown optionalFeatures bits.
// Manifest bit 0, segment numbers: SEGS.segmentIndex is the segment's number
// (it names the file and equals its header's), distinct along the table but
// not its position. Shards of a distributed build (relume-precompute --shard
// I/N) number their segments I, I + N, I + 2N, ... so that the merged cache
// links every shard's files under their own names (docs/cache-format.md §4.6).
inline constexpr uint64_t kFeatureSegmentNumbers = uint64_t{1} << 0;
// Manifest bit 1, a surface cache (docs/cache-format.md §4.8): the images are
// not the camera's but a lightmap atlas on the scene's surfaces. INFO's width
// and height are the atlas' texels, GBUF holds one record per texel (the
// surface point it stands for, its normal on the side the light is stored
// for, its albedo), and the sections ATLS and ATRI say which triangle maps
// where. A reader that does not know the bit must not play the images as a
// screen.
inline constexpr uint64_t kFeatureSurfaceAtlas = uint64_t{1} << 1;
inline constexpr uint64_t kKnownRequiredFeatures = kFeatureSegmentNumbers | kFeatureSurfaceAtlas;

// ---- Checksums ------------------------------------------------------------

// Every checksum is XXH64 (xxHash 64-bit, seed 0) of the bytes it covers.
inline constexpr uint64_t kChecksumSeed = 0;

// ---- Tiles and chunks -----------------------------------------------------

inline constexpr uint32_t kTileSize = 32;                                // pixels per tile side
inline constexpr uint32_t kPixelsPerTile = kTileSize * kTileSize;        // 1024
inline constexpr uint32_t kBytesPerRgbe = 4;                             // R, G, B mantissas, E
inline constexpr uint32_t kChunkBytes = kPixelsPerTile * kBytesPerRgbe;  // 4096, one page
inline constexpr uint32_t kSegmentHeaderBytes = 4096;  // the data area starts here

// Alignment of every manifest section and of the arrays in a segment index.
inline constexpr uint32_t kRecordAlignment = 8;

// ---- Manifest -------------------------------------------------------------

struct ManifestHeader {
    unsigned char magic[8];         // kManifestMagic
    uint32_t formatVersion;         // kFormatVersion
    uint32_t headerSize;            // sizeof(ManifestHeader); the section table starts here
    uint64_t requiredFeatures;      // bits a reader must understand
    uint64_t optionalFeatures;      // bits a reader may ignore
    uint64_t fileSize;              // bytes in manifest.rlm
    uint32_t sectionCount;          // entries in the section table
    uint32_t generation;            // 1 for the first commit, +1 for each later one
    uint64_t sectionTableChecksum;  // XXH64 of the section table
    uint64_t headerChecksum;        // XXH64 of bytes [0, 56) of this header
};
static_assert(sizeof(ManifestHeader) == 64);
static_assert(offsetof(ManifestHeader, headerChecksum) == 56);

// Section types: four ASCII letters read as a little-endian u32, so they show
// up in a hex dump.
constexpr uint32_t fourCC(char a, char b, char c, char d) {
    return static_cast<uint32_t>(static_cast<unsigned char>(a)) |
           static_cast<uint32_t>(static_cast<unsigned char>(b)) << 8 |
           static_cast<uint32_t>(static_cast<unsigned char>(c)) << 16 |
           static_cast<uint32_t>(static_cast<unsigned char>(d)) << 24;
}
// In the order of the spec's table (§4.2); SectionId below names them.
inline constexpr uint32_t kSectionInfo = fourCC('I', 'N', 'F', 'O');
inline constexpr uint32_t kSectionCamera = fourCC('C', 'A', 'M', 'R');
inline constexpr uint32_t kSectionLayers = fourCC('L', 'A', 'Y', 'R');
inline constexpr uint32_t kSectionSegments = fourCC('S', 'E', 'G', 'S');
inline constexpr uint32_t kSectionKeys = fourCC('K', 'E', 'Y', 'S');
inline constexpr uint32_t kSectionTrees = fourCC('T', 'R', 'E', 'E');
inline constexpr uint32_t kSectionSettings = fourCC('S', 'E', 'T', 'T');
inline constexpr uint32_t kSectionGBuffer = fourCC('G', 'B', 'U', 'F');

struct SectionEntry {
    uint32_t type;         // kSection*; unknown types are skipped
    uint32_t recordSize;   // bytes per record (1 for SETT)
    uint64_t recordCount;  // records in the section
    uint64_t offset;       // from the start of the file, a multiple of 8
    uint64_t checksum;     // XXH64 of the recordSize × recordCount bytes at offset
};
static_assert(sizeof(SectionEntry) == 32);

// INFO: exactly one record.
struct InfoRecord {
    uint64_t cacheId;          // identifies the cache; every segment repeats it
    uint64_t sceneHash;        // the writer's 64-bit hash of scene geometry and camera
    uint32_t width;            // image width, pixels
    uint32_t height;           // image height, pixels
    uint32_t samplesPerPixel;  // G-buffer samples per pixel
    uint32_t tileSize;         // kTileSize
    uint32_t tilesX;           // ceil(width / tileSize)
    uint32_t tilesY;           // ceil(height / tileSize)
};
static_assert(sizeof(InfoRecord) == 40);

// CAMERA: exactly one record. A pinhole camera looking along its −Z.
struct CameraRecord {
    float eyeWorld[3];         // metres
    float worldFromCamera[9];  // column-major 3×3: columns right (+X), up (+Y), backward (+Z)
    float yfovRad;             // vertical field of view, radians
    uint32_t reserved;         // 0
};
static_assert(sizeof(CameraRecord) == 56);

enum class EmissionProfile : uint32_t { Point = 0, Spot = 1 };

// KEYS: one record per key (light placement the cache was built from).
struct KeyRecord {
    float positionWorld[3];   // z_k, metres
    float directionWorld[3];  // unit spot axis (ignored for Point)
    uint32_t profile;         // EmissionProfile
    uint32_t treesShot;       // n_k: shots from this key, hits and misses
    float innerConeRad;       // spot half-angles, 0 ≤ inner < outer ≤ π/2 (0 for Point)
    float outerConeRad;
    // Sampling density parameter: pl_k along the axis in 1/sr, so that
    // pl_k(ω) = densityPeakPerSr · attenuation(ω) (1/(4π) for Point).
    float densityPeakPerSr;
    float powerWatts[3];  // radiant power per RGB channel, W
    uint32_t flags;       // reserved, 0
    uint32_t reserved;    // 0
};
static_assert(sizeof(KeyRecord) == 64);

inline constexpr uint32_t kTreeFlagMissed = 1u << 0;  // the shot hit nothing: no x1, no image

// TREE: one record per tree. Tree i is "tree i" in every error message.
struct TreeRecord {
    uint32_t keyIndex;   // the key it was shot from, < key count
    uint32_t flags;      // kTreeFlag*; unknown bits are ignored
    float x1World[3];    // first hit point, metres
    float n1World[3];    // unit normal at x1, oriented towards the light's side
    float rho1[3];       // albedo at x1, RGB in [0, 1]
    uint32_t reserved;   // 0
    double denominator;  // D(s) = Σ_k n_k · pl_k · g_k, in 1/(sr·m²); finite, ≥ 0
    uint64_t reserved2;  // 0
};
static_assert(sizeof(TreeRecord) == 64);
static_assert(offsetof(TreeRecord, denominator) == 48);

// LAYERS: one record per build (the first precompute, then each append).
// Layer l owns trees [firstTree, firstTree + treeCount) and added keys
// [firstKey, firstKey + keyCount); layers tile both tables in order.
struct LayerRecord {
    uint64_t seed;  // the random seed of this build
    uint32_t firstKey;
    uint32_t keyCount;
    uint32_t firstTree;
    uint32_t treeCount;
    uint64_t settingsOffset;  // this build's settings: bytes of the SETT section
    uint64_t settingsSize;
};
static_assert(sizeof(LayerRecord) == 40);

// SEGS: one record per segment file, in index order.
struct SegmentRecord {
    uint32_t segmentIndex;   // its position in this table (its number, kFeatureSegmentNumbers);
                             // names the file
    uint32_t layerIndex;     // the layer whose tiles it holds
    uint64_t fileSize;       // bytes of the segment file
    uint64_t chunkCount;     // chunks in its data area
    uint32_t runCount;       // tile runs in its index
    uint32_t reserved;       // 0
    uint64_t indexChecksum;  // equal to the segment header's indexChecksum
};
static_assert(sizeof(SegmentRecord) == 40);

inline constexpr uint32_t kGBufferFlagHit = 1u << 0;  // the camera ray hit the scene

// GBUFFER: width × height × samplesPerPixel records; pixel-major, row 0 at the
// top, the samples of one pixel consecutive.
// Value ranges the reader enforces (docs/cache-format.md §9, semantic
// checks): every coordinate within ±kMaxCoordinate scene units, key power
// within [0, kMaxKeyPowerWatts] per channel, a key's peak density within
// [1/4π, kMaxDensityPeakPerSr] (a point light's exactly 1/4π up to float
// rounding), albedos within [0, 1], unit vectors within kUnitTolerance of
// length 1. The scene library's limits (relume/scene/limits.h) are the same.
inline constexpr double kMaxCoordinate = 1e9;
inline constexpr double kMaxKeyPowerWatts = 1.3e10;  // 4π sr × 1e9 W/sr
inline constexpr double kMaxDensityPeakPerSr = 1e12;
inline constexpr double kUnitTolerance = 1e-3;

struct GBufferSample {
    float positionWorld[3];  // metres
    float normalWorld[3];    // unit shading normal, facing the camera
    float albedo[3];         // diffuse albedo, RGB in [0, 1]
    uint32_t flags;          // kGBufferFlag*
};
static_assert(sizeof(GBufferSample) == 40);

// SETT: settings text (UTF-8), one byte per record; each layer names its slice.

// ---- The surface sections (kFeatureSurfaceAtlas only) -----------------------

// Two sections after the known eight, present exactly when the manifest sets
// kFeatureSurfaceAtlas (a reader refuses either one without the bit).
inline constexpr uint32_t kSectionAtlas = fourCC('A', 'T', 'L', 'S');
inline constexpr uint32_t kSectionAtlasTriangles = fourCC('A', 'T', 'R', 'I');

inline constexpr uint32_t kAtlasFlagUvsFromFile = 1u << 0;  // the file's TEXCOORD_1, not relume's
inline constexpr uint32_t kMaxAtlasPaddingTexels = 64;

// ATLS: exactly one record.
struct AtlasRecord {
    uint32_t triangleCount;  // the scene's triangles, in its triangle order: ATRI's records
    uint32_t chartCount;     // charts: connected pieces of the atlas, ≥ 1
    uint32_t paddingTexels;  // dilation rings around every chart, ≤ kMaxAtlasPaddingTexels
    uint32_t flags;          // kAtlasFlag*; unknown bits are refused
    // Scene units per texel side: the charts' scale (relume's own atlas), or
    // the mean over the scene's area (the file's UVs); > 0, finite.
    float texelSizeWorld;
    uint32_t reserved;   // 0
    uint64_t reserved2;  // 0
};
static_assert(sizeof(AtlasRecord) == 32);

// ATRI: one record per triangle of the scene. Texel (x, y) of the W × H atlas
// covers [x, x + 1)/W × [y, y + 1)/H of UV space (glTF's: u right, v down)
// and stands for its centre's point on the triangle whose UV image holds it.
struct AtlasTriangleRecord {
    float uv[3][2];     // per vertex, each within [0, 1]
    uint32_t chart;     // < chartCount; a lookup never mixes texels of two charts
    uint32_t reserved;  // 0
};
static_assert(sizeof(AtlasTriangleRecord) == 32);

// ---- The known sections, by name --------------------------------------------

// The sections of version 1, named. SectionId order is the spec's table
// (§4.2), which is also the order writers of version 1 put them in the section
// table and in the file (readers accept any order); kKnownSections[i]
// describes the section whose id is i.
enum class SectionId : uint32_t {
    Info,      // INFO
    Camera,    // CAMR
    Layers,    // LAYR
    Segments,  // SEGS
    Keys,      // KEYS
    Trees,     // TREE
    Settings,  // SETT
    GBuffer,   // GBUF
};
inline constexpr size_t kKnownSectionCount = 8;

struct KnownSection {
    SectionId id;
    uint32_t type;        // kSection*
    uint32_t recordSize;  // the record size a reader requires
    bool singleRecord;    // exactly one record (INFO, CAMR); otherwise any count
};

inline constexpr KnownSection kKnownSections[kKnownSectionCount] = {
    {SectionId::Info, kSectionInfo, sizeof(InfoRecord), true},
    {SectionId::Camera, kSectionCamera, sizeof(CameraRecord), true},
    {SectionId::Layers, kSectionLayers, sizeof(LayerRecord), false},
    {SectionId::Segments, kSectionSegments, sizeof(SegmentRecord), false},
    {SectionId::Keys, kSectionKeys, sizeof(KeyRecord), false},
    {SectionId::Trees, kSectionTrees, sizeof(TreeRecord), false},
    {SectionId::Settings, kSectionSettings, 1, false},
    {SectionId::GBuffer, kSectionGBuffer, sizeof(GBufferSample), false},
};

constexpr size_t sectionIndex(SectionId id) {
    return static_cast<size_t>(id);
}

constexpr const KnownSection& knownSection(SectionId id) {
    return kKnownSections[sectionIndex(id)];
}

constexpr bool knownSectionsAreInIdOrder() {
    for (size_t i = 0; i < kKnownSectionCount; ++i) {
        if (sectionIndex(kKnownSections[i].id) != i) return false;
    }
    return true;
}
static_assert(knownSectionsAreInIdOrder());

// ---- Segment --------------------------------------------------------------

struct SegmentHeader {
    unsigned char magic[8];     // kSegmentMagic
    uint32_t formatVersion;     // kFormatVersion
    uint32_t headerSize;        // kSegmentHeaderBytes
    uint64_t requiredFeatures;  // as in the manifest
    uint64_t cacheId;           // InfoRecord::cacheId of its cache
    uint32_t segmentIndex;
    uint32_t layerIndex;
    uint64_t chunkCount;  // chunks in the data area [4096, indexOffset)
    uint32_t runCount;
    uint32_t reserved;       // 0
    uint64_t indexOffset;    // 4096 + chunkCount × 4096
    uint64_t indexSize;      // runCount × 16 + align8(chunkCount × 4) + chunkCount × 8
    uint64_t indexChecksum;  // XXH64 of the index, [indexOffset, indexOffset + indexSize)
};
static_assert(sizeof(SegmentHeader) == 80);
// Bytes [80, 4088) of the header page are zero; the page ends with
// XXH64 of bytes [0, 4088).
inline constexpr uint32_t kSegmentHeaderChecksumOffset = kSegmentHeaderBytes - 8;

// A tile run: the chunks of one tile, one per present tree, in ascending tree
// order, contiguous in the data area. Runs follow each other in the data area
// in index order without gaps; a run may have no chunks (the tile is done and
// black for every tree of the layer).
struct RunEntry {
    uint32_t tileIndex;   // tileY × tilesX + tileX
    uint32_t chunkCount;  // present trees
    uint64_t firstChunk;  // chunk index in the data area; byte offset 4096 + 4096 × firstChunk
};
static_assert(sizeof(RunEntry) == 16);

// ---- Helpers ----------------------------------------------------------------

constexpr uint64_t alignUp8(uint64_t n) {
    return (n + 7) & ~uint64_t{7};
}

// Index bytes of a segment with `runCount` runs and `chunkCount` chunks, or 0
// when that overflows (callers reject it).
constexpr uint64_t segmentIndexSize(uint64_t runCount, uint64_t chunkCount) {
    if (runCount > (uint64_t{1} << 40) || chunkCount > (uint64_t{1} << 48)) return 0;
    return runCount * sizeof(RunEntry) + alignUp8(chunkCount * 4) + chunkCount * 8;
}

constexpr uint32_t tilesAlong(uint32_t pixels) {
    return (pixels + kTileSize - 1) / kTileSize;
}

// ---- The compact part (compact.rlc, docs/cache-format.md §10) -------------------

// An optional file beside the manifest, written after a build by
// relume-compact: per tile, a low-rank factorisation of the (3 · 1024
// pixel-channels × trees present) matrix A_t of the tile's tree images,
// A_t ≈ U_t · diag(σ_t) · V_tᵀ, with U_t and V_t stored as binary16.
inline constexpr const char* kCompactFileName = "compact.rlc";
inline constexpr unsigned char kCompactMagic[8] = {0x89, 'R', 'L', 'C', 0x0D, 0x0A, 0x1A, 0x0A};
inline constexpr uint32_t kCompactVersion = 1;
inline constexpr uint64_t kCompactKnownRequiredFeatures = 0;
inline constexpr uint32_t kCompactEncodingHalf = 0;  // U, V binary16; σ binary32
// Rows of A_t: the tile's pixels, channel-planar (R block, G block, B block),
// pixel p = 32 · yInTile + xInTile within each block, as the RGBE decoder writes them.
inline constexpr uint32_t kCompactRows = 3 * kPixelsPerTile;  // 3072
inline constexpr uint32_t kCompactMaxRank = kCompactRows;

struct CompactHeader {
    unsigned char magic[8];     // kCompactMagic
    uint32_t formatVersion;     // kCompactVersion
    uint32_t headerSize;        // sizeof(CompactHeader); the tile table starts here
    uint64_t requiredFeatures;  // 0 in version 1
    uint64_t cacheId;           // the manifest's INFO.cacheId
    // XXH64 of the manifest's SEGS section (its section-table checksum): the
    // image data the factors were computed from. A cache that has changed
    // since (resumed, grown) has another: the compact part is then stale.
    uint64_t imagesChecksum;
    uint32_t treeCount;  // the manifest's tree count when it was built
    uint32_t tileCount;  // tilesX × tilesY
    uint32_t encoding;   // kCompactEncodingHalf
    uint32_t maxRank;    // the largest rank any tile may have (≤ kCompactMaxRank)
    // Relative Frobenius tolerance per tile: ‖A_t − Â_t‖_F ≤ tolerance · ‖A_t‖_F.
    float tolerance;
    // Measured on the stored (quantised) factors: the largest per-tile
    // residual ‖A_t − Â_t‖_F / ‖A_t‖_F, and sqrt(Σ_t ‖A_t − Â_t‖² / Σ_t ‖A_t‖²).
    float worstTileResidual;
    float overallResidual;
    // Frames played both ways (exact and compact) by the builder; 0 when none.
    uint32_t checkFrames;
    float checkWorstRelativeRmse;  // worst indirect-layer RMSE / exact mean over them
    float checkWorstMeanError;     // worst |mean − exact mean| / exact mean over them
    uint64_t fileSize;             // bytes of compact.rlc
    uint64_t tileTableChecksum;    // XXH64 of the tile table
    uint64_t reserved[3];          // 0
    uint64_t headerChecksum;       // XXH64 of bytes [0, 120)
};
static_assert(sizeof(CompactHeader) == 128);
static_assert(offsetof(CompactHeader, fileSize) == 80);
static_assert(offsetof(CompactHeader, headerChecksum) == 120);

// One per tile, in tile order, from byte 128.
struct CompactTileEntry {
    uint32_t rank;      // r_t; 0: the tile is black for every tree
    uint32_t columns;   // n_t: trees in this tile's factorisation
    uint64_t offset;    // of the tile block, a multiple of 8
    uint64_t size;      // compactTileBytes(rank, columns)
    uint64_t checksum;  // XXH64 of the block's size bytes
};
static_assert(sizeof(CompactTileEntry) == 32);

// A tile block: f32 σ[r]; u32 tree[n] (ascending); zero padding to 8;
// u16 U[r][3072] (column j of U contiguous); u16 Vᵀ[r][n] (row j contiguous);
// zero padding to 8 (counted in the next block's offset, not in size).
constexpr uint64_t compactTileTreesOffset(uint64_t rank) {
    return 4 * rank;
}
constexpr uint64_t compactTileUOffset(uint64_t rank, uint64_t columns) {
    return alignUp8(4 * rank + 4 * columns);
}
constexpr uint64_t compactTileVOffset(uint64_t rank, uint64_t columns) {
    return compactTileUOffset(rank, columns) + 2 * uint64_t{kCompactRows} * rank;
}
// Bytes of a block (callers bound rank ≤ kCompactMaxRank and columns ≤ 2^28 first).
constexpr uint64_t compactTileBytes(uint64_t rank, uint64_t columns) {
    return compactTileVOffset(rank, columns) + 2 * rank * columns;
}

}  // namespace relume::cache
