// The baseline-ISA copy of the SGM kernels, the scalar reference, and the run-time choice
// (sgm_kernels.h).
#include <algorithm>
#include <cstring>
#include <vector>

#include "sgm_kernels.h"
#include "sgm_lanes.h"

#define SATLOC_KERNELS_NS base
#define SATLOC_KERNELS_LANES Lanes
#include "sgm_kernels.inc"
#undef SATLOC_KERNELS_NS
#undef SATLOC_KERNELS_LANES

#define SATLOC_KERNELS_NS scalar
#define SATLOC_KERNELS_LANES Scalar
#include "sgm_kernels.inc"

namespace satloc::stereo::detail {

namespace {

bool cpuHasAvx2() {
#if SATLOC_SGM_HAVE_AVX2_COPY
  __builtin_cpu_init();
  // The parts of x86-64-v3 the compiler uses for these loops.
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2") &&
         __builtin_cpu_supports("fma") && __builtin_cpu_supports("popcnt");
#else
  return false;
#endif
}

}  // namespace

namespace {

const SgmKernels kScalar{"scalar",           scalar::horizontalRows, scalar::verticalRow,
                         scalar::winnersRow, scalar::costRow,        scalar::censusRow};
const SgmKernels kBase{"baseline",     base::horizontalRows, base::verticalRow,
                       base::winnersRow, base::costRow,        base::censusRow};
const SgmKernels kAvx2{"avx2",         avx2::horizontalRows, avx2::verticalRow,
                       avx2::winnersRow, avx2::costRow,        avx2::censusRow};

}  // namespace

const SgmKernels& sgmKernels(bool scalar_reference) {
  static const bool avx2 = cpuHasAvx2();
  if (scalar_reference) return kScalar;
  return avx2 ? kAvx2 : kBase;
}

std::vector<const SgmKernels*> sgmKernelCopies() {
  std::vector<const SgmKernels*> copies{&kScalar, &kBase};
  if (cpuHasAvx2()) copies.push_back(&kAvx2);
  return copies;
}

}  // namespace satloc::stereo::detail
