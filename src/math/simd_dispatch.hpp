// Runtime dispatch of a hot loop to AVX2 + FMA where the CPU has it: the shipped build targets
// baseline x86-64 (CMakeLists.txt), so the loops that gain from wider vectors are compiled
// twice and the loader picks the version the CPU runs. Other compilers get the baseline.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define PERSONA_SIMD_DISPATCH __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define PERSONA_SIMD_DISPATCH
#endif

// Hand-written AVX2 + FMA kernels: compiled with this attribute beside a generic version, and
// chosen at run time by cpu_has_avx2_fma().
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define PERSONA_X86_INTRINSICS 1
#define PERSONA_AVX2 __attribute__((target("avx2,fma")))
// AVX2 without FMA, for kernels that must give their generic loop's results to the bit: with
// no FMA in the target the compiler cannot fuse a multiply and an add (with it, it may).
#define PERSONA_AVX2_EXACT __attribute__((target("avx2")))
namespace persona {
inline bool cpu_has_avx2_fma() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}
inline bool avx2_fma_here() {
  static const bool yes = cpu_has_avx2_fma();
  return yes;
}
}  // namespace persona
// The kernel a call runs: the AVX2 one where `simd` asks for it and the CPU has it, else the
// generic one (on other targets the AVX2 one is not compiled).
#define PERSONA_KERNEL(simd, avx2, generic) \
  ((simd) && ::persona::avx2_fma_here() ? (avx2) : (generic))
#else
#define PERSONA_X86_INTRINSICS 0
#define PERSONA_KERNEL(simd, avx2, generic) ((void)(simd), (generic))
#endif
