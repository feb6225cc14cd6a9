// File: random.h
// -----------------------------------------------------------------------------
// The simulator's random numbers: a small, platform-independent generator
// (xoshiro256**, seeded through SplitMix64; Blackman & Vigna, "Scrambled linear
// pseudorandom number generators", ACM TOMS 47(4), 2021) with uniform and normal
// draws implemented here, so the same seed gives the same bits with every
// compiler and standard library (std::normal_distribution is implementation
// defined). Independent sub-streams are derived from (seed, purpose, indices),
// so switching one effect on or off does not reshuffle the others.
//
// Example:
//   internal::SimRandom rng(internal::SubstreamSeed(seed, internal::kStreamNoise, device, person));
//   double n = rng.Normal();        // N(0, 1)
//   double u = rng.Uniform(-1, 1);  // U[-1, 1)
#pragma once

#include <cmath>
#include <cstdint>

namespace kinmocap::internal {

// Purposes of the sub-streams (part of the seed derivation: never renumber).
enum SimStreamPurpose : std::uint64_t {
  kStreamCalibration = 1,
  kStreamJitter = 2,
  kStreamDrops = 3,
  kStreamNoise = 4,
  kStreamBias = 5,
  kStreamDeviceBias = 6,
  kStreamSkeletonBias = 7,   // per device and person: bone scale, bone direction biases
  kStreamSkeletonNoise = 8,  // per device: the bone direction and body noise processes
};

inline std::uint64_t SplitMix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A well-mixed seed for the sub-stream (seed, purpose, a, b).
inline std::uint64_t SubstreamSeed(std::uint64_t seed,
                                   std::uint64_t purpose,
                                   std::uint64_t a = 0,
                                   std::uint64_t b = 0) {
  std::uint64_t state = seed;
  std::uint64_t h = SplitMix64(state);
  state = h ^ (purpose * 0xD1B54A32D192ED03ull);
  h = SplitMix64(state);
  state = h ^ (a * 0xABC98388FB8FAC03ull);
  h = SplitMix64(state);
  state = h ^ (b * 0x8CB92BA72F3D8DD7ull);
  return SplitMix64(state);
}

class SimRandom {
 public:
  explicit SimRandom(std::uint64_t seed) {
    std::uint64_t state = seed;
    for (std::uint64_t& s : s_) s = SplitMix64(state);
  }

  std::uint64_t Next() {
    const std::uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  // U[0, 1) with 53 random bits.
  double Uniform01() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double low, double high) { return low + (high - low) * Uniform01(); }
  bool Bernoulli(double probability) { return Uniform01() < probability; }

  // N(0, 1), Box-Muller (both values of a pair are used).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = Uniform01();
    while (u1 <= 0.0) u1 = Uniform01();
    const double u2 = Uniform01();
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 2.0 * M_PI * u2;
    spare_ = radius * std::sin(angle);
    has_spare_ = true;
    return radius * std::cos(angle);
  }

 private:
  static std::uint64_t Rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

  std::uint64_t s_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace kinmocap::internal
