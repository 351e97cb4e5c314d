// Runtime dispatch of a hot loop to AVX2 + FMA where the CPU has it: the shipped build targets
// baseline x86-64 (CMakeLists.txt), so the loops that gain from wider vectors are compiled
// twice and the loader picks the version the CPU runs. Other compilers get the baseline.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define PERSONA_SIMD_DISPATCH __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define PERSONA_SIMD_DISPATCH
#endif
