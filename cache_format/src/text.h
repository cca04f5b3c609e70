// How the cache library prints numbers in its messages and file names.
#pragma once

#include <cstdint>
#include <string>

#include <fmt/format.h>

namespace relume::cache::detail {

// "0x" and 16 hex digits: checksums, cache ids and feature masks.
inline std::string hex64(uint64_t v) {
    return fmt::format("{:#018x}", v);
}

}  // namespace relume::cache::detail
