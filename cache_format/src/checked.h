// Overflow-checked 64-bit arithmetic for sizes and offsets read from a file.
// Every product or sum of untrusted values goes through these before it is
// compared with a file size or used as an offset.
#pragma once

#include <cstdint>
#include <optional>

namespace relume::cache::detail {

inline std::optional<uint64_t> checkedAdd(uint64_t a, uint64_t b) {
    uint64_t r;
    if (__builtin_add_overflow(a, b, &r)) return std::nullopt;
    return r;
}

inline std::optional<uint64_t> checkedMul(uint64_t a, uint64_t b) {
    uint64_t r;
    if (__builtin_mul_overflow(a, b, &r)) return std::nullopt;
    return r;
}

// True when [offset, offset + size) lies within [0, limit), without overflow.
inline bool rangeWithin(uint64_t offset, uint64_t size, uint64_t limit) {
    return offset <= limit && size <= limit - offset;
}

}  // namespace relume::cache::detail
