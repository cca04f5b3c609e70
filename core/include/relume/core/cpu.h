// What the CPU running this process can execute: the features relume's
// kernels and Embree's ISA choice dispatch on. Each answer is the CPU's and the
// operating system's (AVX needs the OS to save its registers, which
// __builtin_cpu_supports checks); RELUME_SIMD's cap (simd.h) is applied by the
// callers, not here. Thread-safe. cache_format, which depends on nothing of
// ours, asks for AVX2 itself (rgbe.cpp) by the same rule.
#pragma once

namespace relume::cpu {

bool hasSse2();
bool hasSse42();
bool hasAvx();
// AVX and F16C (the float↔binary16 conversions).
bool hasAvxF16c();
// AVX2 and FMA: Embree's "avx2" ISA and relume's AVX2 kernels. Embree's AVX2
// kernels also use BMI, LZCNT and F16C, which every AVX2 CPU it meets has.
bool hasAvx2Fma();
// The Skylake-X set, Embree's "avx512" and relume's AVX-512 kernels (the
// compact combine's, which also need BW and VL for masked 16-bit loads): F,
// CD, DQ, BW and VL.
bool hasAvx512Skx();

}  // namespace relume::cpu
