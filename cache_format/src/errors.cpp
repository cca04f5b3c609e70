#include "relume/cache_format/errors.h"

namespace relume::cache {

namespace {
std::string describe(const std::string& file, const std::string& element, uint64_t offset,
                     const std::string& message) {
    std::string text = file;
    if (!element.empty()) text += ": " + element;
    if (offset != kNoOffset) text += " (byte " + std::to_string(offset) + ")";
    return text + ": " + message;
}
}  // namespace

CacheError::CacheError(const std::string& file, const std::string& element, uint64_t offset,
                       const std::string& message)
    : std::runtime_error(describe(file, element, offset, message)),
      file_(file),
      element_(element),
      offset_(offset),
      message_(message) {}

}  // namespace relume::cache
