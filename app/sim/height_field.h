#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>

namespace orthofuse {

// Terrain relief for the simulator: a dense grid of heights over a local ENU frame (x east,
// y north, z up, metres), interpolated bilinearly, so the surface is continuous, exactly
// defined everywhere and cheap to intersect with a ray.
//
// Node (col, row) lies at ENU (x0 + col·s, y0 + row·s), s = spacing_m: rows go north. Outside
// the grid the height is that of the nearest border point (clamped).
//
//   HillsOptions o;  o.amplitude_m = 15;  o.wavelength_m = 200;
//   HeightField hills = MakeProceduralHills(o, {-400, -300}, {400, 300});
//   double z = hills.HeightAt(10, 20);
//   double t;
//   if (hills.Intersect(camera_centre, ray_direction, &t)) ...  // first hit along the ray
//
// Immutable after construction: every method is const and thread-safe.
class HeightField {
 public:
  HeightField() = default;
  // heights_m: CV_32F, at least 2x2, every value finite; spacing_m > 0.
  HeightField(cv::Mat heights_m, const Eigen::Vector2d& origin_m, double spacing_m);

  bool empty() const { return heights_.empty(); }
  // Height at ENU (x, y), metres (bilinear between nodes; clamped outside the grid).
  double HeightAt(double x_m, double y_m) const;
  // Gradient (dz/dx, dz/dy) of the bilinear surface at (x, y) (0 outside the grid).
  Eigen::Vector2d GradientAt(double x_m, double y_m) const;

  // The first point where the ray origin + t·direction (t >= 0; direction need not be unit)
  // meets the surface, as the smallest such t: the nearest surface wins, so hills occlude
  // what is behind them. False when the ray leaves the grid's extent (or goes up) without
  // meeting it. The ray must start above the surface. Sphere tracing with the surface's
  // Lipschitz bound (a step never passes through the surface) until within `tolerance_m`
  // above it (vertical distance), then the crossing is bracketed by a Newton overshoot
  // (<= 0.5 m) and found by regula falsi to 0.1 mm. A ray passing within the tolerance over a
  // ridge without crossing goes on with safe steps. Thread-safe.
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double* t,
                 double tolerance_m = 0.01) const;

  const cv::Mat& heights() const { return heights_; }
  const Eigen::Vector2d& origin_m() const { return origin_; }
  double spacing_m() const { return spacing_; }
  // ENU extent of the grid (node positions), metres.
  Eigen::Vector2d min_m() const { return origin_; }
  Eigen::Vector2d max_m() const;
  double min_height_m() const { return min_height_; }
  double max_height_m() const { return max_height_; }
  // Upper bound of |gradient| anywhere on the surface (from the largest node differences).
  double max_slope() const { return max_slope_; }

 private:
  cv::Mat heights_;  // CV_32F
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  double spacing_ = 1.0;
  double min_height_ = 0, max_height_ = 0, max_slope_ = 0;
};

// Procedural hills: smooth multi-octave value noise (quintic interpolation of hashed lattice
// values at the wavelength, half and a quarter of it, weights 1, 0.35, 0.12). Deterministic
// from the seed and independent of the extent asked for (the noise is a function of the ENU
// position), so a larger world has the same hills where they overlap. Heights are scaled so
// that the noise's nominal range is ±amplitude_m and shifted so HeightAt(0, 0) = 0: the ENU
// origin (the world origin, the take-off point) stays on the ground.
struct HillsOptions {
  double amplitude_m = 15.0;    // nominal half range of the heights, metres [0, 1000]
  double wavelength_m = 250.0;  // distance between neighbouring hill tops, metres [20, 100000]
  uint64_t seed = 1;            // any value
  double spacing_m = 1.0;       // grid node spacing, metres (0, wavelength/8]
  bool Check(std::string* reason) const;
};

// The hills sampled on a grid covering at least [min_m, max_m] (ENU metres).
HeightField MakeProceduralHills(const HillsOptions& options, const Eigen::Vector2d& min_m,
                                const Eigen::Vector2d& max_m);

}  // namespace orthofuse
