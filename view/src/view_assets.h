// relume-view's page (view/web), embedded by cmake/EmbedFiles.cmake.
#pragma once

#include <cstddef>

namespace relume::view {

struct EmbeddedFile {
    const char* name;  // the file name in view/web ("index.html")
    const unsigned char* bytes;
    size_t size;
};

extern const EmbeddedFile kEmbeddedFiles[];
extern const unsigned kEmbeddedFileCount;

}  // namespace relume::view
