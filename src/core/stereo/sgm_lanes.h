#pragma once
/// @file
/// 16 lanes of int16 for the coarse-to-fine SGM: the unit of its search intervals. Two
/// implementations with one interface: `Vector`, GCC's vector extensions (one AVX2 register,
/// or two SSE2 ones, picked by the compiler for the function's target), and `Scalar`, plain
/// loops, the reference the tests compare `Vector` with (integer arithmetic: the same
/// results bit for bit). `Lanes` is the one the matcher runs. An includer compiled for
/// x86-64-v3 (the AVX2 copy: GCC's target pragma does not define __AVX2__ nor __SSE4_1__) defines
/// SATLOC_KERNELS_AVX2 first.

#include <cstdint>
#include <cstring>
#if defined(SATLOC_KERNELS_AVX2)
#include <immintrin.h>
#endif

namespace satloc::stereo::lanes {
// Internal linkage: each kernel source compiles these for its own ISA (sgm_kernels.inc).
namespace {

constexpr int kCount = 16;

struct Scalar {
  struct V {
    int16_t x[kCount];
  };
  template <class F>
  static V map(F f) {
    V r;
    for (int i = 0; i < kCount; ++i) r.x[i] = f(i);
    return r;
  }
  static V load(const int16_t* p) { return map([&](int i) { return p[i]; }); }
  static V widen(const uint8_t* p) { return map([&](int i) { return static_cast<int16_t>(p[i]); }); }
  static void store(int16_t* p, const V& v) { std::memcpy(p, v.x, sizeof v.x); }
  static V splat(int16_t a) { return map([&](int) { return a; }); }
  static V add(const V& a, const V& b) { return map([&](int i) { return static_cast<int16_t>(a.x[i] + b.x[i]); }); }
  static V sub(const V& a, const V& b) { return map([&](int i) { return static_cast<int16_t>(a.x[i] - b.x[i]); }); }
  static V min(const V& a, const V& b) { return map([&](int i) { return a.x[i] < b.x[i] ? a.x[i] : b.x[i]; }); }
  /// Lanes first + i for i in [lo, hi] become `value`.
  static V maskRange(const V& a, int first, int lo, int hi, int16_t value) {
    return map([&](int i) { return first + i >= lo && first + i <= hi ? value : a.x[i]; });
  }
  /// first + i where lane i equals `value`, INT16_MAX elsewhere.
  static V indexWhereEqual(const V& a, int16_t value, int first) {
    return map([&](int i) { return a.x[i] == value ? static_cast<int16_t>(first + i) : int16_t{INT16_MAX}; });
  }
  static int16_t least(const V& a) {
    int16_t m = a.x[0];
    for (int i = 1; i < kCount; ++i) m = a.x[i] < m ? a.x[i] : m;
    return m;
  }
  /// Lane i of a shifted by K lanes: a[i + K], or `fill` beyond the ends.
  template <int K>
  static V shift(const V& a, int16_t fill) {
    return map([&](int i) { return i + K >= 0 && i + K < kCount ? a.x[i + K] : fill; });
  }
  /// The first lane of the least value (lanes never negative); *value gets it.
  static int argLeast(const V& a, int16_t* value) {
    int j = 0;
    for (int i = 1; i < kCount; ++i) j = a.x[i] < a.x[j] ? i : j;
    *value = a.x[j];
    return j;
  }
};

#if defined(__GNUC__) && !defined(__clang__)
// 32-byte vectors by value would change the calling convention between the baseline and the
// AVX copies; these functions are inlined into each copy and never called across them, so
// the sources that include this header are compiled with -Wno-psabi (CMakeLists.txt).
struct Vector {
  typedef int16_t V __attribute__((vector_size(32)));
  typedef uint8_t Bytes __attribute__((vector_size(16)));
  static V load(const int16_t* p) {
    V v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
  static V widen(const uint8_t* p) {
    Bytes b;
    std::memcpy(&b, p, sizeof b);
    return __builtin_convertvector(b, V);
  }
  static void store(int16_t* p, V v) { std::memcpy(p, &v, sizeof v); }
  static V splat(int16_t a) { return V{a, a, a, a, a, a, a, a, a, a, a, a, a, a, a, a}; }
  static V add(V a, V b) { return a + b; }
  static V sub(V a, V b) { return a - b; }
  static V min(V a, V b) { return a < b ? a : b; }
  static V maskRange(V a, int first, int lo, int hi, int16_t value) {
    const V index = V{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15} + static_cast<int16_t>(first);
    return (index >= static_cast<int16_t>(lo)) & (index <= static_cast<int16_t>(hi)) ? splat(value) : a;
  }
  static V indexWhereEqual(V a, int16_t value, int first) {
    const V index = V{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15} + static_cast<int16_t>(first);
    return a == splat(value) ? index : splat(INT16_MAX);
  }
  static int16_t least(V a) {
#if defined(SATLOC_KERNELS_AVX2)
    // The lanes are never negative here (costs, sums, INT16_MAX): SSE4.1's unsigned minimum
    // of 8 lanes in one instruction, after folding the upper half onto the lower.
    __m128i lo, hi;
    std::memcpy(&lo, &a, sizeof lo);
    std::memcpy(&hi, reinterpret_cast<const char*>(&a) + sizeof lo, sizeof hi);
    return static_cast<int16_t>(_mm_extract_epi16(_mm_minpos_epu16(_mm_min_epu16(lo, hi)), 0));
#else
    // Halve the lanes four times: the minimum ends in lane 0.
    a = min(a, __builtin_shuffle(a, V{8, 9, 10, 11, 12, 13, 14, 15, 0, 1, 2, 3, 4, 5, 6, 7}));
    a = min(a, __builtin_shuffle(a, V{4, 5, 6, 7, 0, 1, 2, 3, 12, 13, 14, 15, 8, 9, 10, 11}));
    a = min(a, __builtin_shuffle(a, V{2, 3, 0, 1, 6, 7, 4, 5, 10, 11, 8, 9, 14, 15, 12, 13}));
    a = min(a, __builtin_shuffle(a, V{1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10, 13, 12, 15, 14}));
    return a[0];
#endif
  }
  template <int K>
  static V shift(V a, int16_t fill) {
    // Lane i + K of a, or lane 16 (the first of the fill vector) beyond the ends: two
    // instructions with AVX2.
    constexpr auto at = [](int i) { return static_cast<int16_t>(i + K >= 0 && i + K < kCount ? i + K : kCount); };
    constexpr V index{at(0), at(1), at(2),  at(3),  at(4),  at(5),  at(6),  at(7),
                      at(8), at(9), at(10), at(11), at(12), at(13), at(14), at(15)};
    return __builtin_shuffle(a, splat(fill), index);
  }
  static int argLeast(V a, int16_t* value) {
#if defined(SATLOC_KERNELS_AVX2)
    // SSE4.1's unsigned minimum gives the first lane of each half's; the upper half's wins
    // only when strictly less.
    __m128i lo, hi;
    std::memcpy(&lo, &a, sizeof lo);
    std::memcpy(&hi, reinterpret_cast<const char*>(&a) + sizeof lo, sizeof hi);
    const int ml = _mm_cvtsi128_si32(_mm_minpos_epu16(lo)), mh = _mm_cvtsi128_si32(_mm_minpos_epu16(hi));
    const int vl = ml & 0xffff, vh = mh & 0xffff;
    *value = static_cast<int16_t>(vh < vl ? vh : vl);
    return vh < vl ? 8 + (mh >> 16 & 7) : (ml >> 16 & 7);
#else
    const int16_t m = least(a);
    *value = m;
    return least(indexWhereEqual(a, m, 0));
#endif
  }
};
using Lanes = Vector;
#else
using Lanes = Scalar;
#endif

}  // namespace
}  // namespace satloc::stereo::lanes
