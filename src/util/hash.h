#pragma once
// SplitMix64's finaliser: the one hash behind scene seeds, the renderer's
// counter-based noise and the trainer's per-micro-batch dropout seeds.
// Header-only so that the LibTorch-only cores can use it.
#include <cstdint>

namespace hsure {

inline std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace hsure
