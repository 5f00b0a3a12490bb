#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace orthofuse {

// A seeded random source whose sequence is the same with every standard library:
// std::mt19937_64 is specified exactly, the std:: distributions are not, so the draws are made
// here. For simulators and tests that must be reproducible from a seed. Not thread-safe: one
// Rng per thread (seed each from the scenario seed and a stream number).
class Rng {
 public:
  explicit Rng(uint64_t seed, uint64_t stream = 0)
      : engine_(seed * 0x9E3779B97F4A7C15ULL + stream * 0xBF58476D1CE4E5B9ULL + 1) {}

  // Uniform in [lo, hi).
  double Uniform(double lo = 0.0, double hi = 1.0) {
    return lo + (hi - lo) * (static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0));
  }
  // Uniform integer in [lo, hi].
  int Int(int lo, int hi) {
    const uint64_t span = static_cast<uint64_t>(hi - lo) + 1;
    return lo + static_cast<int>(engine_() % span);
  }
  // Normal with mean 0 and standard deviation `sigma` (Box–Muller).
  double Gaussian(double sigma = 1.0) {
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    return sigma * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace orthofuse
