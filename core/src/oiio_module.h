// The interface of librelume_oiio.so, the one module that links OpenImageIO
// (core/src/oiio_module.cpp), and of its loader (core/src/oiio_loader.cpp).
//
// Why a module: Debian's OpenImageIO pulls in some 250 shared libraries
// (OpenCV, FFmpeg, GStreamer, DCMTK, ...), all bound at load time; linked into
// every program, they cost each process start about 0.4 s of CPU before main.
// Most runs of relume never touch an 8-bit image, so the module is loaded on
// the first PNG or texture, from the directory of librelume_core.so.
// Same compiler and standard library on both sides: C++ types cross freely.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "relume/core/image.h"

namespace relume::oiio_module {

inline constexpr int kApiVersion = 2;

struct Label {
    int x = 0, y = 0, size = 9;  // baseline origin and height, pixels
    std::string text;
    float colour[3] = {1, 1, 1};
};

using relume::DecodedImage;

// Every function returns "" on success, else OpenImageIO's message.
struct Api {
    int version = kApiVersion;
    // An 8-bit RGB PNG of rgb8 (width × height × 3, rows top to bottom) into png.
    std::string (*encodePng)(const unsigned char* rgb8, int width, int height, int zlibLevel,
                             std::vector<unsigned char>& png);
    // The same at OpenImageIO's default level, with labels (when any and font
    // is not "") drawn into rgb8 first; labelled says whether every label was
    // drawn. In memory: the caller writes the file (core/include/relume/core/file.h).
    std::string (*renderPng)(unsigned char* rgb8, int width, int height,
                             const std::vector<Label>& labels, const std::string& font,
                             bool& labelled, std::vector<unsigned char>& png);
    // Decodes a PNG or JPEG in memory (`formatName`: "image.png" or
    // "image.jpg"). `check(width, height, channels)` is asked before the
    // pixels are allocated; a non-empty answer is returned as the error.
    std::string (*decode)(const unsigned char* bytes, size_t size, const char* formatName,
                          const std::function<std::string(int, int, int)>& check,
                          DecodedImage& out);
};

// The module, loaded on first use (thread-safe). Throws std::runtime_error
// naming the module's path and dlopen's message when it cannot be loaded.
const Api& api();

}  // namespace relume::oiio_module

// The module's one exported symbol.
extern "C" const relume::oiio_module::Api* relume_oiio_module_api();
