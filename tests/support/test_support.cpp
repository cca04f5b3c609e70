#include "test_support.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <random>
#include <stdexcept>

#include "relume/core/image.h"

namespace relume::test {

namespace {

uint32_t crc32(const unsigned char* bytes, size_t n, uint32_t crc = 0) {
    crc = ~crc;
    for (size_t i = 0; i < n; ++i) {
        crc ^= bytes[i];
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

void putBigEndian32(std::string& out, uint32_t v) {
    for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<char>(v >> shift));
}

// One PNG chunk: length, type, data, CRC-32 over type and data.
void putChunk(std::string& out, const char* type, const std::string& data) {
    putBigEndian32(out, static_cast<uint32_t>(data.size()));
    const std::string typed = std::string(type, 4) + data;
    out += typed;
    putBigEndian32(out, crc32(reinterpret_cast<const unsigned char*>(typed.data()), typed.size()));
}

}  // namespace

void writePngRgb8(const std::string& path, int width, int height, const unsigned char* rgb) {
    // Filter byte 0 (none) before each row, then a zlib stream of stored
    // blocks (at most 65535 bytes each) with the Adler-32 of the raw bytes.
    std::string raw;
    const size_t row = static_cast<size_t>(width) * 3;
    for (int y = 0; y < height; ++y) {
        raw.push_back('\0');
        raw.append(reinterpret_cast<const char*>(rgb) + y * row, row);
    }
    std::string z = "\x78\x01";
    for (size_t at = 0; at == 0 || at < raw.size(); at += 65535) {
        const size_t n = std::min<size_t>(65535, raw.size() - at);
        const bool last = at + n >= raw.size();
        z.push_back(last ? '\x01' : '\x00');
        z.push_back(static_cast<char>(n & 0xFF));
        z.push_back(static_cast<char>(n >> 8));
        z.push_back(static_cast<char>(~n & 0xFF));
        z.push_back(static_cast<char>((~n >> 8) & 0xFF));
        z.append(raw, at, n);
    }
    uint32_t a = 1, b = 0;
    for (unsigned char c : raw) a = (a + c) % 65521, b = (b + a) % 65521;
    putBigEndian32(z, (b << 16) | a);

    std::string png = "\x89PNG\r\n\x1a\n", header;
    putBigEndian32(header, static_cast<uint32_t>(width));
    putBigEndian32(header, static_cast<uint32_t>(height));
    header +=
        std::string("\x08\x02\x00\x00\x00", 5);  // 8 bits, RGB, deflate, no filter, no interlace
    putChunk(png, "IHDR", header);
    putChunk(png, "IDAT", z);
    putChunk(png, "IEND", "");
    std::ofstream out(path, std::ios::binary);
    out.write(png.data(), static_cast<std::streamsize>(png.size()));
    if (!out) throw std::runtime_error(path + ": cannot write the PNG");
}

std::vector<unsigned char> decodePngRgb8(const std::string& pngBytes, int* width, int* height) {
    DecodedImage image;
    const std::string error = decodePngOrJpeg(
        reinterpret_cast<const unsigned char*>(pngBytes.data()), pngBytes.size(), false,
        [](int, int, int) { return std::string(); }, image);
    if (!error.empty()) throw std::runtime_error("PNG: " + error);
    if (image.channels != 3)
        throw std::runtime_error("PNG: " + std::to_string(image.channels) + " channels, not 3");
    *width = image.width;
    *height = image.height;
    std::vector<unsigned char> rgb(image.pixels.size());
    for (size_t i = 0; i < rgb.size(); ++i)
        rgb[i] = static_cast<unsigned char>(std::lround(image.pixels[i] * 255.0f));
    return rgb;
}

std::vector<unsigned char> readPngRgb8(const std::string& path, int* width, int* height) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open");
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    return decodePngRgb8(bytes, width, height);
}

TempDir::TempDir() {
    static std::atomic<int> counter{0};
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("relume-test-" + std::to_string(rd()) + "-" + std::to_string(counter++));
    std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
}

CapturedLog::CapturedLog() {
    previous_ = log::setSink([this](log::Level level, const std::string& m) {
        if (level != log::Level::Info) warnings_.push_back(m);
    });
}

CapturedLog::~CapturedLog() {
    log::setSink(previous_);
}

bool CapturedLog::contains(const std::string& text) const {
    for (const auto& w : warnings_)
        if (w.find(text) != std::string::npos) return true;
    return false;
}

std::string sourceDir() {
    return RELUME_SOURCE_DIR;
}

std::string badScene(const std::string& name) {
    return sourceDir() + "/tests/data/bad-scenes/" + name;
}

std::string sharedScene(const std::string& relative) {
    std::filesystem::path p =
        std::filesystem::path(sourceDir()) / ".." / "shared" / "scenes" / relative;
    return std::filesystem::exists(p) ? p.string() : std::string();
}

}  // namespace relume::test
