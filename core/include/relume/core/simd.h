// Which of relume's own SIMD kernels may run: RELUME_SIMD=scalar|avx2|native.
//
// relume's kernels dispatch at run time on what the CPU has (AVX-512, AVX2 +
// FMA, AVX + F16C). RELUME_SIMD caps that choice for the whole process, so
// that a developer's machine runs the paths of a user's older CPU, in the
// order scalar < avx2 < native: "scalar" forces every kernel to its portable
// path; "avx2" lets each take the best the CPU has up to AVX2 + FMA (the
// AVX-512 kernels, those of the compact combine, step down to their AVX2
// path); "native" (or unset) the best the CPU has. Read once, at the first
// dispatch; thread-safe. cache_format, which depends on
// nothing of ours, reads the same variable by the same rule (rgbe.h).
// Embree's own ISA is RELUME_EMBREE_ISA (scene/ray_tracer.h).
#pragma once

namespace relume {

// Ordered: a kernel may use an instruction set when the limit is at least its own.
enum class SimdLimit { Scalar, Avx2, Native };

// RELUME_SIMD as a limit; an unknown value counts as Native (checkSimdEnvironment
// refuses it at program start).
SimdLimit simdLimit() noexcept;
// Throws UsageError naming RELUME_SIMD and the choices when its value is
// unknown; cli::guardedMain calls it before every program's body.
void checkSimdEnvironment();

}  // namespace relume
