// Linear RGB images and their files: multi-layer OpenEXR (32-bit float or half) and
// tone-mapped sRGB PNG previews.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

struct ImageRGB {
    int width = 0;
    int height = 0;
    std::vector<glm::vec3> pixels;  // row-major, row 0 at the top; linear radiance W/(sr·m²)

    ImageRGB() = default;
    ImageRGB(int w, int h)
        : width(w), height(h), pixels(static_cast<size_t>(w) * h, glm::vec3(0.0f)) {}
    glm::vec3& at(int x, int y) { return pixels[static_cast<size_t>(y) * width + x]; }
    const glm::vec3& at(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
};

// One named layer of a multi-layer EXR. The layer named "" is written as the
// plain R, G, B channels (what viewers show first); others as NAME.R etc.
struct ExrLayer {
    std::string name;
    const ImageRGB* image;
};

// How an EXR is written. Every choice here gives the same bytes whatever the
// thread count (OpenEXR writes its blocks in order).
enum class ExrCompression { None, Rle, Zips, Zip, Piz, Pxr24, B44, B44a, Dwaa, Dwab };

// "none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab".
const char* exrCompressionName(ExrCompression c);
// The compression NAME names; UsageError naming `option` for any other name.
ExrCompression parseExrCompression(const std::string& name, const std::string& option);
// Whether decoding gives back exactly the pixels written (false for pxr24,
// b44, b44a, dwaa, dwab).
bool exrCompressionIsLossless(ExrCompression c);

struct ExrWriteOptions {
    ExrCompression compression = ExrCompression::Zip;
    // 16-bit half channels instead of float32: each value rounded to the
    // nearest half (ties to even). Finite values beyond the half range
    // (|v| > 65504) are clamped to ±65504, never turned into infinities;
    // values of magnitude at most 2^-25 become (signed) zero. Infinities and
    // NaN are kept as they are (the player never writes either).
    bool half = false;
};

struct ExrWriteStats {
    uint64_t clampedToHalfMax = 0;  // values that --half clamped to ±65504
};

// Writes the layers, with `attributes` as string attributes in the header.
// Writes to a temporary beside PATH, created exclusively (PATH.PID.N.tmp,
// never a link planted there: relume/core/file.h) and written through its
// descriptor, then renamed onto PATH (replacing a link there, not following
// it), so a reader never sees a half-written file; on any failure the
// temporary is removed and PATH is left as it was. Throws IoError naming the
// file.
ExrWriteStats writeExr(const std::string& path, const std::vector<ExrLayer>& layers,
                       const std::map<std::string, std::string>& attributes = {},
                       const ExrWriteOptions& options = {});

// The same, but PATH is never replaced: returns false, writing nothing there
// (and leaving no temporary), when a file or link named PATH exists (checked
// atomically by the commit: RENAME_NOREPLACE). *stats set on success.
bool writeExrNoReplace(const std::string& path, const std::vector<ExrLayer>& layers,
                       const std::map<std::string, std::string>& attributes = {},
                       const ExrWriteOptions& options = {}, ExrWriteStats* stats = nullptr);

// The EXR written into `file` (relume/core/file.h), not committed: the
// caller commits it, e.g. with file.commitNoReplace(name) for each candidate
// name in turn. Errors name file.finalPath().
class TemporaryFile;
ExrWriteStats writeExrInto(TemporaryFile& file, const std::vector<ExrLayer>& layers,
                           const std::map<std::string, std::string>& attributes = {},
                           const ExrWriteOptions& options = {});

namespace detail {
// --half's conversion (rounding and clamping as ExrWriteOptions::half says),
// with F16C where the CPU has it and allowSimd; both give the same bits.
void floatsToHalf(const float* in, uint16_t* out, size_t n, uint64_t& clamped,
                  bool allowSimd = true);
}  // namespace detail

// Threads OpenEXR compresses the blocks of one file with (its global thread
// pool; 0: the calling thread alone, the default).
void setExrThreads(int threads);

// Reads every RGB layer of an EXR ("" for the plain R, G, B). Throws IoError.
std::map<std::string, ImageRGB> readExr(const std::string& path,
                                        std::map<std::string, std::string>* attributes = nullptr);

// A line of text to draw into a PNG: baseline-left at pixel (x, y), `size`
// pixels high, sRGB colour in [0, 1].
struct TextLabel {
    int x = 0, y = 0;
    std::string text;
    glm::vec3 colour{1.0f};
    int size = 9;
};

// Tone-maps (scale by 2^exposure, clamp, sRGB encode) and writes an 8-bit PNG
// with OpenImageIO (encoded in memory, written as writeExr writes: a
// temporary created exclusively, renamed). Throws IoError.
void writePngPreview(const std::string& path, const ImageRGB& image, float exposureStops = 0.0f);

// The same with `labels` drawn into the 8-bit image by OpenImageIO
// (FreeType) in DejaVu Sans Mono (Debian fonts-dejavu-core). Returns false,
// writing the image without labels, when that font is not installed.
bool writePngPreview(const std::string& path, const ImageRGB& image, float exposureStops,
                     const std::vector<TextLabel>& labels);

// The 8-bit sRGB code of a linear value: lround(255 · linearToSrgb(v)), 0 for
// v ≤ 0 and NaN, 255 from 1 on; a table search instead of a pow (the same
// byte for every float as linearToSrgb8Reference, which uses the formula).
uint8_t linearToSrgb8(float linear);
uint8_t linearToSrgb8Reference(float linear);

// The same tone mapping, as 8-bit sRGB bytes (RGB, rows top to bottom).
std::vector<unsigned char> tonemapSrgb8(const ImageRGB& image, float exposureStops);

// A PNG of tonemapSrgb8(image, exposureStops) in memory (OpenImageIO), at zlib
// level `compressionLevel` (0-9; 1 is fast: interactive frames). Throws
// IoError naming "PNG" when OpenImageIO fails.
std::vector<unsigned char> encodePngPreview(const ImageRGB& image, float exposureStops,
                                            int compressionLevel = 1);

// The monospace font labels are drawn in, or "" when it is not installed.
std::string labelFontPath();

// An image decoded from PNG or JPEG bytes.
struct DecodedImage {
    int width = 0, height = 0, channels = 0;
    std::vector<float> pixels;  // width × height × channels in [0, 1], as stored (sRGB codes)
};

// Decodes a PNG (jpeg false) or JPEG held in memory with OpenImageIO.
// `check(width, height, channels)` is asked before the pixels are allocated;
// a non-empty answer is returned. Returns "" on success, else the reason.
// OpenImageIO lives in librelume_oiio.so beside librelume_core.so, loaded on
// the first PNG or texture (core/src/oiio_module.h says why); a module that
// cannot be loaded is an error like any other (IoError for the PNG writers).
std::string decodePngOrJpeg(const unsigned char* bytes, size_t size, bool jpeg,
                            const std::function<std::string(int, int, int)>& check,
                            DecodedImage& out);

}  // namespace relume
