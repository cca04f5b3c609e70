#include "relume/core/image.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>
#include <ImfThreading.h>
#include <half.h>

#include "oiio_module.h"
#include "relume/core/color.h"
#include "relume/core/cpu.h"
#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/core/parse.h"
#include "relume/core/simd.h"

namespace relume {

namespace {

std::string channelName(const std::string& layer, char c) {
    return layer.empty() ? std::string(1, c) : layer + "." + c;
}

// OpenEXR's output stream over a TemporaryFile's descriptor (pwrite at our own
// position): by default OpenEXR opens the file by name, which would follow a
// link planted there (relume/core/file.h says why not).
class TemporaryFileOStream : public Imf::OStream {
  public:
    explicit TemporaryFileOStream(TemporaryFile& file)
        : Imf::OStream(file.path().c_str()), file_(file) {}
    void write(const char c[], int n) override {
        file_.writeAt(position_, c, static_cast<size_t>(n));
        position_ += static_cast<uint64_t>(n);
    }
    uint64_t tellp() override { return position_; }
    void seekp(uint64_t pos) override { position_ = pos; }

  private:
    TemporaryFile& file_;
    uint64_t position_ = 0;
};

}  // namespace

namespace {

struct CompressionName {
    ExrCompression value;
    const char* name;
    Imf::Compression imf;
    bool lossless;
};
constexpr CompressionName kCompressions[] = {
    {ExrCompression::None, "none", Imf::NO_COMPRESSION, true},
    {ExrCompression::Rle, "rle", Imf::RLE_COMPRESSION, true},
    {ExrCompression::Zips, "zips", Imf::ZIPS_COMPRESSION, true},
    {ExrCompression::Zip, "zip", Imf::ZIP_COMPRESSION, true},
    {ExrCompression::Piz, "piz", Imf::PIZ_COMPRESSION, true},
    {ExrCompression::Pxr24, "pxr24", Imf::PXR24_COMPRESSION, false},
    {ExrCompression::B44, "b44", Imf::B44_COMPRESSION, false},
    {ExrCompression::B44a, "b44a", Imf::B44A_COMPRESSION, false},
    {ExrCompression::Dwaa, "dwaa", Imf::DWAA_COMPRESSION, false},
    {ExrCompression::Dwab, "dwab", Imf::DWAB_COMPRESSION, false},
};

const CompressionName& entry(ExrCompression c) {
    for (const auto& e : kCompressions)
        if (e.value == c) return e;
    return kCompressions[0];
}

// Round to the nearest half; finite values beyond its range clamp to ±65504.
constexpr float kHalfMax = 65504.0f;  // the largest finite half (HALF_MAX)

void floatsToHalfScalar(const float* in, uint16_t* out, size_t n, uint64_t& clamped) {
    for (size_t i = 0; i < n; ++i) {
        float v = in[i];
        if (std::isfinite(v) && std::fabs(v) > kHalfMax) {
            ++clamped;
            v = std::copysign(kHalfMax, v);
        }
        out[i] = half(v).bits();
    }
}

#if defined(__x86_64__)
// The same with the CPU's own conversion (F16C, round to nearest even, as
// Imath's half(float)); 8 values at a time.
__attribute__((target("avx,f16c"))) void floatsToHalfF16c(const float* in, uint16_t* out, size_t n,
                                                          uint64_t& clamped) {
    const __m256 sign = _mm256_set1_ps(-0.0f), maxv = _mm256_set1_ps(kHalfMax),
                 inf = _mm256_set1_ps(std::numeric_limits<float>::infinity());
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        __m256 v = _mm256_loadu_ps(in + i);
        const __m256 a = _mm256_andnot_ps(sign, v);
        const __m256 over =
            _mm256_and_ps(_mm256_cmp_ps(a, maxv, _CMP_GT_OQ), _mm256_cmp_ps(a, inf, _CMP_LT_OQ));
        if (const int mask = _mm256_movemask_ps(over)) {
            clamped += static_cast<uint64_t>(__builtin_popcount(static_cast<unsigned>(mask)));
            v = _mm256_blendv_ps(v, _mm256_or_ps(_mm256_and_ps(v, sign), maxv), over);
        }
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i),
                         _mm256_cvtps_ph(v, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC));
    }
    floatsToHalfScalar(in + i, out + i, n - i, clamped);
}
#endif

}  // namespace

namespace detail {

void floatsToHalf(const float* in, uint16_t* out, size_t n, uint64_t& clamped, bool allowSimd) {
#if defined(__x86_64__)
    static const bool f16c = cpu::hasAvxF16c() && simdLimit() != SimdLimit::Scalar;
    if (allowSimd && f16c) return floatsToHalfF16c(in, out, n, clamped);
#endif
    floatsToHalfScalar(in, out, n, clamped);
}

}  // namespace detail

const char* exrCompressionName(ExrCompression c) {
    return entry(c).name;
}

ExrCompression parseExrCompression(const std::string& name, const std::string& option) {
    std::string all;
    for (const auto& e : kCompressions) {
        if (name == e.name) return e.value;
        all += std::string(all.empty() ? "" : ", ") + e.name;
    }
    throw UsageError(option,
                     "unknown compression '" + parse::quoted(name) + "' (expected " + all + ")");
}

bool exrCompressionIsLossless(ExrCompression c) {
    return entry(c).lossless;
}

void setExrThreads(int threads) {
    Imf::setGlobalThreadCount(std::max(0, threads));
}

ExrWriteStats writeExrInto(TemporaryFile& file, const std::vector<ExrLayer>& layers,
                           const std::map<std::string, std::string>& attributes,
                           const ExrWriteOptions& options) {
    const std::string& path = file.finalPath();
    if (layers.empty()) throw IoError(path, "no layers to write");
    const int w = layers.front().image->width, h = layers.front().image->height;
    Imf::Header header(w, h);
    header.compression() = entry(options.compression).imf;
    for (const auto& [key, value] : attributes) header.insert(key, Imf::StringAttribute(value));
    ExrWriteStats stats;
    Imf::FrameBuffer fb;
    // With `half`, each layer's pixels converted, interleaved like ImageRGB's.
    std::vector<std::vector<uint16_t>> halves;
    halves.reserve(layers.size());
    for (const auto& layer : layers) {
        if (layer.image->width != w || layer.image->height != h)
            throw IoError(path, "layer '" + layer.name + "' has a different size");
        const std::vector<glm::vec3>& px = layer.image->pixels;
        char* base = reinterpret_cast<char*>(const_cast<glm::vec3*>(px.data()));
        size_t stride = sizeof(glm::vec3), component = sizeof(float);
        Imf::PixelType type = Imf::FLOAT;
        if (options.half) {
            std::vector<uint16_t>& hv = halves.emplace_back(3 * px.size());
            detail::floatsToHalf(&px.data()->x, hv.data(), hv.size(), stats.clampedToHalfMax);
            base = reinterpret_cast<char*>(hv.data());
            stride = 3 * sizeof(uint16_t), component = sizeof(uint16_t);
            type = Imf::HALF;
        }
        for (int c = 0; c < 3; ++c) {
            std::string name = channelName(layer.name, "RGB"[c]);
            header.channels().insert(name, Imf::Channel(type));
            fb.insert(name, Imf::Slice(type, base + static_cast<size_t>(c) * component, stride,
                                       stride * static_cast<size_t>(w)));
        }
    }
    try {
        TemporaryFileOStream stream(file);
        Imf::OutputFile out(stream, header);
        out.setFrameBuffer(fb);
        out.writePixels(h);
    } catch (const std::exception& e) {
        throw IoError(path, std::string("cannot write EXR: ") + e.what());
    }
    return stats;
}

ExrWriteStats writeExr(const std::string& path, const std::vector<ExrLayer>& layers,
                       const std::map<std::string, std::string>& attributes,
                       const ExrWriteOptions& options) {
    if (layers.empty()) throw IoError(path, "no layers to write");
    TemporaryFile file(path);  // removed on any failure
    const ExrWriteStats stats = writeExrInto(file, layers, attributes, options);
    file.commit();
    return stats;
}

bool writeExrNoReplace(const std::string& path, const std::vector<ExrLayer>& layers,
                       const std::map<std::string, std::string>& attributes,
                       const ExrWriteOptions& options, ExrWriteStats* stats) {
    if (layers.empty()) throw IoError(path, "no layers to write");
    TemporaryFile file(path);
    const ExrWriteStats written = writeExrInto(file, layers, attributes, options);
    if (!file.commitNoReplace()) return false;  // the temporary goes with `file`
    if (stats) *stats = written;
    return true;
}

std::map<std::string, ImageRGB> readExr(const std::string& path,
                                        std::map<std::string, std::string>* attributes) {
    std::map<std::string, ImageRGB> result;
    try {
        Imf::InputFile file(path.c_str());
        const Imf::Header& header = file.header();
        Imath::Box2i dw = header.dataWindow();
        int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
        if (attributes)
            for (auto it = header.begin(); it != header.end(); ++it)
                if (const auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
                    (*attributes)[it.name()] = s->value();
        std::set<std::string> layerNames;
        for (auto it = header.channels().begin(); it != header.channels().end(); ++it) {
            std::string n = it.name();
            size_t dot = n.rfind('.');
            layerNames.insert(dot == std::string::npos ? "" : n.substr(0, dot));
        }
        Imf::FrameBuffer fb;
        for (const auto& layer : layerNames) {
            ImageRGB& img = result[layer] = ImageRGB(w, h);
            for (int c = 0; c < 3; ++c) {
                char* base =
                    reinterpret_cast<char*>(img.pixels.data()) + c * sizeof(float) -
                    (static_cast<ptrdiff_t>(dw.min.x) + static_cast<ptrdiff_t>(dw.min.y) * w) *
                        static_cast<ptrdiff_t>(sizeof(glm::vec3));
                fb.insert(channelName(layer, "RGB"[c]),
                          Imf::Slice(Imf::FLOAT, base, sizeof(glm::vec3),
                                     sizeof(glm::vec3) * static_cast<size_t>(w)));
            }
        }
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
    } catch (const std::exception& e) {
        throw IoError(path, std::string("cannot read EXR: ") + e.what());
    }
    return result;
}

std::string labelFontPath() {
    for (const char* candidate : {"/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf",
                                  "/usr/local/share/fonts/DejaVuSansMono.ttf"}) {
        std::error_code ec;
        if (std::filesystem::is_regular_file(candidate, ec)) return candidate;
    }
    return "";
}

void writePngPreview(const std::string& path, const ImageRGB& image, float exposureStops) {
    writePngPreview(path, image, exposureStops, {});
}

namespace {

// The 8-bit sRGB code of a linear value, lround(255 · linearToSrgb(v)), without
// a pow per value: code(v) is the number of thresholds t_k ≤ v, t_k the
// smallest float whose code exceeds k, found once by bisection over the
// (ordered) bit patterns of the positive floats with the formula itself, so
// both give the same byte for every float (a test compares them).
uint8_t srgbCodeByFormula(float v) {
    return static_cast<uint8_t>(std::lround(linearToSrgb(v) * 255.0f));
}

const std::array<float, 255>& srgbThresholds() {
    static const std::array<float, 255> thresholds = [] {
        std::array<float, 255> t{};
        uint32_t oneBits = 0;
        const float one = 1.0f;
        std::memcpy(&oneBits, &one, sizeof one);
        for (int k = 0; k < 255; ++k) {
            uint32_t lo = 0, hi = oneBits;  // code(lo) <= k < code(hi) = 255
            while (hi - lo > 1) {
                const uint32_t mid = lo + (hi - lo) / 2;
                float v = 0;
                std::memcpy(&v, &mid, sizeof v);
                (srgbCodeByFormula(v) > k ? hi : lo) = mid;
            }
            std::memcpy(&t[static_cast<size_t>(k)], &hi, sizeof hi);
        }
        return t;
    }();
    return thresholds;
}

}  // namespace

// The code of the smallest float of each run of 2^16 bit patterns below 1.0
// (the sign, exponent and top 7 mantissa bits): a value's code is that one
// or, past a threshold in the run, a step or two higher.
const std::vector<uint8_t>& srgbBucketCodes() {
    static const std::vector<uint8_t> codes = [] {
        const float one = 1.0f;
        uint32_t oneBits = 0;
        std::memcpy(&oneBits, &one, sizeof one);
        std::vector<uint8_t> c((oneBits >> 16) + 1);
        for (uint32_t b = 0; b < c.size(); ++b) {
            const uint32_t bits = b << 16;
            float v = 0;
            std::memcpy(&v, &bits, sizeof v);
            c[b] = v > 0.0f ? srgbCodeByFormula(v) : 0;
        }
        return c;
    }();
    return codes;
}

uint8_t linearToSrgb8(float v) {
    if (!(v > 0.0f)) return 0;  // negative, zero and NaN
    if (v >= 1.0f) return 255;
    static const std::array<float, 255>& t = srgbThresholds();
    static const std::vector<uint8_t>& buckets = srgbBucketCodes();
    uint32_t bits = 0;
    std::memcpy(&bits, &v, sizeof v);
    unsigned code = buckets[bits >> 16];
    while (code < 255 && v >= t[code]) ++code;
    return static_cast<uint8_t>(code);
}

uint8_t linearToSrgb8Reference(float v) {
    if (!(v > 0.0f)) return 0;
    return srgbCodeByFormula(v);
}

std::vector<unsigned char> tonemapSrgb8(const ImageRGB& image, float exposureStops) {
    const float scale = std::exp2(exposureStops);
    std::vector<unsigned char> bytes(image.pixels.size() * 3);
    for (size_t i = 0; i < image.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c)
            bytes[3 * i + static_cast<size_t>(c)] = linearToSrgb8(image.pixels[i][c] * scale);
    return bytes;
}

namespace {

// call(api) with the OpenImageIO module, loaded on first use; its error, or
// the module's failure to load, as the message ("" on success).
template <class Call>
std::string withOiio(Call&& call) {
    try {
        return call(oiio_module::api());
    } catch (const std::runtime_error& e) {
        return e.what();
    }
}

}  // namespace

std::vector<unsigned char> encodePngPreview(const ImageRGB& image, float exposureStops,
                                            int compressionLevel) {
    std::vector<unsigned char> bytes = tonemapSrgb8(image, exposureStops);
    std::vector<unsigned char> png;
    const std::string error = withOiio([&](const oiio_module::Api& oiio) {
        return oiio.encodePng(bytes.data(), image.width, image.height,
                              std::clamp(compressionLevel, 0, 9), png);
    });
    if (!error.empty()) throw IoError("PNG", error);
    return png;
}

bool writePngPreview(const std::string& path, const ImageRGB& image, float exposureStops,
                     const std::vector<TextLabel>& labels) {
    std::vector<unsigned char> bytes = tonemapSrgb8(image, exposureStops);
    std::vector<oiio_module::Label> drawn;
    for (const TextLabel& l : labels)
        drawn.push_back(
            oiio_module::Label{l.x, l.y, l.size, l.text, {l.colour.r, l.colour.g, l.colour.b}});
    bool labelled = false;
    std::vector<unsigned char> png;
    const std::string error = withOiio([&](const oiio_module::Api& oiio) {
        return oiio.renderPng(bytes.data(), image.width, image.height, drawn,
                              labels.empty() ? "" : labelFontPath(), labelled, png);
    });
    if (!error.empty()) throw IoError(path, error);
    writeFileAtomically(path, png.data(), png.size());  // never opened by name (file.h)
    return labelled;
}

std::string decodePngOrJpeg(const unsigned char* bytes, size_t size, bool jpeg,
                            const std::function<std::string(int, int, int)>& check,
                            DecodedImage& out) {
    return withOiio([&](const oiio_module::Api& oiio) {
        return oiio.decode(bytes, size, jpeg ? "image.jpg" : "image.png", check, out);
    });
}

}  // namespace relume
