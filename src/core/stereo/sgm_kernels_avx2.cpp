// The x86-64-v3 (AVX2, BMI2, POPCNT) copy of the SGM kernels (sgm_kernels.h). Where the
// compiler cannot target it (not GCC, not x86-64), this copy is the baseline one again and
// sgmKernels() never picks it.
#include <algorithm>
#include <cstring>

#include "sgm_kernels.h"

// After the standard headers: their inline functions keep the baseline ISA, so the linker
// can never take an AVX2 copy of one for the baseline code.
#if SATLOC_SGM_HAVE_AVX2_COPY
// The features of x86-64-v3 by name (GCC 9, Noetic's Ubuntu, has no "arch=x86-64-v3").
#pragma GCC target("avx,avx2,bmi,bmi2,fma,popcnt,lzcnt,movbe,f16c")
#define SATLOC_KERNELS_AVX2 1
#endif
#include "sgm_lanes.h"

#define SATLOC_KERNELS_NS avx2
#define SATLOC_KERNELS_LANES Lanes
#include "sgm_kernels.inc"
