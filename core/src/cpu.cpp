#include "relume/core/cpu.h"

#if defined(__x86_64__)
#include <cpuid.h>
#endif

namespace relume::cpu {

#if defined(__x86_64__)

bool hasSse2() {
    return __builtin_cpu_supports("sse2");
}
bool hasSse42() {
    return __builtin_cpu_supports("sse4.2");
}
bool hasAvx() {
    return __builtin_cpu_supports("avx");
}
bool hasAvxF16c() {
    // clang 14 does not know "f16c" for __builtin_cpu_supports: CPUID leaf 1,
    // ECX bit 29 says it (AVX, which the OS must enable, is checked as usual).
    unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
    if (!__get_cpuid(1, &eax, &ebx, &ecx, &edx)) return false;
    return __builtin_cpu_supports("avx") && (ecx & bit_F16C) != 0;
}
bool hasAvx2Fma() {
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}
bool hasAvx512Skx() {
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512cd") &&
           __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw") &&
           __builtin_cpu_supports("avx512vl");
}

#else

bool hasSse2() {
    return false;
}
bool hasSse42() {
    return false;
}
bool hasAvx() {
    return false;
}
bool hasAvxF16c() {
    return false;
}
bool hasAvx2Fma() {
    return false;
}
bool hasAvx512Skx() {
    return false;
}

#endif

}  // namespace relume::cpu
