// SplitMix64: the one seed mixer of the simulators, so a flight's random streams stay identical
// wherever they are drawn. Private to src/sim.
#pragma once

#include <cstdint>

namespace monoalt::sim {

inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace monoalt::sim
