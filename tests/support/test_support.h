// Helpers shared by the test binaries: temporary files, captured warnings, and
// the paths of the project's and the shared data.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "relume/core/log.h"

namespace relume::test {

// A fresh directory under the system temp dir, removed on destruction.
class TempDir {
  public:
    TempDir();
    ~TempDir();
    std::string file(const std::string& name) const { return (path_ / name).string(); }

  private:
    std::filesystem::path path_;
};

// Captures relume::log warnings for its lifetime.
class CapturedLog {
  public:
    CapturedLog();
    ~CapturedLog();
    const std::vector<std::string>& warnings() const { return warnings_; }
    bool contains(const std::string& text) const;

  private:
    std::vector<std::string> warnings_;
    log::Sink previous_;
};

// 8-bit RGB images as PNG files without linking OpenImageIO into the test
// binaries (its ~250 Debian libraries cost every test process 0.5-1 s to
// start): writePngRgb8 encodes itself (stored deflate blocks, CRC-32 and
// Adler-32 computed here, so that the files a test makes do not come from the
// code under test); decodePngRgb8 decodes through relume's OpenImageIO module
// (decodePngOrJpeg), loaded by the cases that call it. `rgb`: width × height
// × 3 bytes, rows top to bottom. Both throw std::runtime_error on failure.
void writePngRgb8(const std::string& path, int width, int height, const unsigned char* rgb);
std::vector<unsigned char> decodePngRgb8(const std::string& pngBytes, int* width, int* height);
std::vector<unsigned char> readPngRgb8(const std::string& path, int* width, int* height);

std::string sourceDir();
std::string badScene(const std::string& name);  // tests/data/bad-scenes/NAME
// ../shared/scenes/NAME relative to the source tree; empty if absent.
std::string sharedScene(const std::string& relative);

}  // namespace relume::test
