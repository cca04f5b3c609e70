#include "relume/core/simd.h"

#include <cstdlib>
#include <cstring>
#include <string>

#include "relume/core/error.h"

namespace relume {

namespace {

// nullptr when unset; the value otherwise.
const char* simdVariable() {
    return std::getenv("RELUME_SIMD");
}

bool known(const char* v) {
    return !v || !std::strcmp(v, "") || !std::strcmp(v, "native") || !std::strcmp(v, "avx2") ||
           !std::strcmp(v, "scalar");
}

}  // namespace

SimdLimit simdLimit() noexcept {
    static const SimdLimit limit = [] {
        const char* v = simdVariable();
        if (v && !std::strcmp(v, "scalar")) return SimdLimit::Scalar;
        if (v && !std::strcmp(v, "avx2")) return SimdLimit::Avx2;
        return SimdLimit::Native;
    }();
    return limit;
}

void checkSimdEnvironment() {
    const char* v = simdVariable();
    if (!known(v))
        throw UsageError(std::string("RELUME_SIMD=") + v,
                         "expected one of native, avx2, scalar (relume's own kernels)");
}

}  // namespace relume
