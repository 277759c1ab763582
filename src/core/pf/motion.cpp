#include "satloc/pf/motion.h"

namespace satloc::pf {

void Particles::resize(std::size_t n) {
  x.resize(n);
  y.resize(n);
  theta.resize(n);
  v.resize(n);
  vo_scale.resize(n, 1.0);
  log_weight.resize(n);
}

uint64_t chunkSeed(uint64_t seed, uint64_t frame, uint64_t chunk) {
  // SplitMix64 finalizer over a combination of the three: well-spread, cheap seeds.
  uint64_t z = seed * 0x9E3779B97F4A7C15ULL + frame * 0xBF58476D1CE4E5B9ULL + chunk * 0x94D049BB133111EBULL + 1;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

}  // namespace satloc::pf
