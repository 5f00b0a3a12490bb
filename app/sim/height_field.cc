#include "app/sim/height_field.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

namespace orthofuse {

HeightField::HeightField(cv::Mat heights_m, const Eigen::Vector2d& origin_m, double spacing_m)
    : heights_(std::move(heights_m)), origin_(origin_m), spacing_(spacing_m) {
  CHECK_EQ(heights_.type(), CV_32F);
  CHECK(heights_.cols >= 2 && heights_.rows >= 2);
  CHECK_GT(spacing_, 0);
  if (!heights_.isContinuous()) heights_ = heights_.clone();
  double lo = 0, hi = 0;
  cv::minMaxLoc(heights_, &lo, &hi);
  CHECK(std::isfinite(lo) && std::isfinite(hi)) << "heights must be finite";
  min_height_ = lo, max_height_ = hi;
  // Inside a cell the bilinear surface's dz/dx is a blend of the cell's two x-differences
  // (and likewise for y), so the largest differences bound the gradient.
  double slope2 = 0;
  for (int r = 0; r + 1 < heights_.rows; ++r) {
    const float* a = heights_.ptr<float>(r);
    const float* b = heights_.ptr<float>(r + 1);
    for (int c = 0; c + 1 < heights_.cols; ++c) {
      const double gx = std::max(std::abs(a[c + 1] - a[c]), std::abs(b[c + 1] - b[c]));
      const double gy = std::max(std::abs(b[c] - a[c]), std::abs(b[c + 1] - a[c + 1]));
      slope2 = std::max(slope2, gx * gx + gy * gy);
    }
  }
  max_slope_ = std::sqrt(slope2) / spacing_;
}

Eigen::Vector2d HeightField::max_m() const {
  return origin_ + spacing_ * Eigen::Vector2d(heights_.cols - 1, heights_.rows - 1);
}

double HeightField::HeightAt(double x_m, double y_m) const {
  const double u = std::clamp((x_m - origin_.x()) / spacing_, 0.0, heights_.cols - 1.0);
  const double v = std::clamp((y_m - origin_.y()) / spacing_, 0.0, heights_.rows - 1.0);
  const int c = std::min(static_cast<int>(u), heights_.cols - 2);
  const int r = std::min(static_cast<int>(v), heights_.rows - 2);
  const double fu = u - c, fv = v - r;
  const float* a = heights_.ptr<float>(r) + c;
  const float* b = heights_.ptr<float>(r + 1) + c;
  return (1 - fv) * ((1 - fu) * a[0] + fu * a[1]) + fv * ((1 - fu) * b[0] + fu * b[1]);
}

Eigen::Vector2d HeightField::GradientAt(double x_m, double y_m) const {
  const double u = (x_m - origin_.x()) / spacing_, v = (y_m - origin_.y()) / spacing_;
  if (u < 0 || v < 0 || u > heights_.cols - 1 || v > heights_.rows - 1) return Eigen::Vector2d::Zero();
  const int c = std::min(static_cast<int>(u), heights_.cols - 2);
  const int r = std::min(static_cast<int>(v), heights_.rows - 2);
  const double fu = u - c, fv = v - r;
  const float* a = heights_.ptr<float>(r) + c;
  const float* b = heights_.ptr<float>(r + 1) + c;
  return Eigen::Vector2d((1 - fv) * (a[1] - a[0]) + fv * (b[1] - b[0]),
                         (1 - fu) * (b[0] - a[0]) + fu * (b[1] - a[1])) / spacing_;
}

bool HeightField::Intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t_hit,
                            double tolerance_m) const {
  if (heights_.empty()) return false;
  // The part of the ray inside the box grid extent x [min_height, max_height] (slabs).
  const Eigen::Vector2d lo = min_m(), hi = max_m();
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  const double box_lo[3] = {lo.x(), lo.y(), min_height_ - 1e-3};
  const double box_hi[3] = {hi.x(), hi.y(), max_height_ + 1e-3};
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (o[k] < box_lo[k] || o[k] > box_hi[k]) return false;
      continue;
    }
    double a = (box_lo[k] - o[k]) / d[k], b = (box_hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a), t1 = std::min(t1, b);
  }
  if (!(t0 <= t1)) return false;
  // Along the ray the height above the surface h(t) = z(t) − H(x(t), y(t)) falls at most at
  // rate −d_z + L·|d_xy| (L = max_slope): a step of h / rate cannot cross the surface.
  const double horizontal = std::hypot(d.x(), d.y());
  const double rate = -d.z() + max_slope_ * horizontal;
  if (rate <= 0) return false;  // climbs faster than any slope: never meets the surface
  double t = t0;
  const double dn = d.norm();
  // h(t) in grid units (the hot loop: no Eigen, no division, rows by pointer stride).
  const double inv = 1.0 / spacing_;
  const double ou = (o.x() - origin_.x()) * inv, ov = (o.y() - origin_.y()) * inv;
  const double du = d.x() * inv, dv = d.y() * inv;
  const double u_hi = heights_.cols - 1.0, v_hi = heights_.rows - 1.0;
  const float* base = heights_.ptr<float>(0);
  const size_t stride = heights_.step1();
  auto height_above = [&](double at) {
    const double u = std::clamp(ou + at * du, 0.0, u_hi), v = std::clamp(ov + at * dv, 0.0, v_hi);
    const int c = std::min(static_cast<int>(u), heights_.cols - 2);
    const int r = std::min(static_cast<int>(v), heights_.rows - 2);
    const double fu = u - c, fv = v - r;
    const float* a = base + r * stride + c;
    const float* b = a + stride;
    const double z = (1 - fv) * (a[0] + fu * (a[1] - a[0])) + fv * (b[0] + fu * (b[1] - b[0]));
    return o.z() + at * d.z() - z;
  };
  constexpr double kExact = 1e-4;  // metres: a hit this close above (or below) the surface
  constexpr int kMaxSteps = 4000;  // only grazing rays need many; they end as misses
  for (int step = 0; step < kMaxSteps && t <= t1 + 1e-9; ++step) {
    const double h = height_above(t);
    if (h <= tolerance_m) {
      if (h < -kExact) return step == 0 && t == 0 ? false : (*t_hit = t, true);  // starts under it
      if (h <= kExact) return *t_hit = t, true;
      // Close above the surface: bracket the crossing by a Newton overshoot along the tangent
      // plane (at most 0.5 m on, so it cannot jump a hill), then regula falsi (Illinois) to
      // 0.1 mm. A ray that does not cross there (grazing) goes on with safe steps.
      const Eigen::Vector3d p = o + t * d;
      const Eigen::Vector2d g = GradientAt(p.x(), p.y());
      const double dh_dt = d.z() - g.x() * d.x() - g.y() * d.y();
      if (dh_dt < 0) {
        double b = t + std::min(1.5 * h / -dh_dt, 0.5 / dn), hb = height_above(b);
        if (hb < 0) {
          double a = t, ha = h;
          int side = 0;
          for (int k = 0; k < 30 && std::min(ha, -hb) > kExact; ++k) {
            const double m = b - hb * (b - a) / (hb - ha);
            const double hm = height_above(m);
            if (hm >= 0) {
              a = m, ha = hm;
              if (side == 1) hb *= 0.5;
              side = 1;
            } else {
              b = m, hb = hm;
              if (side == -1) ha *= 0.5;
              side = -1;
            }
          }
          *t_hit = ha <= -hb ? a : b;
          return true;
        }
      }
    }
    t += h / rate;
  }
  return false;
}

bool HillsOptions::Check(std::string* reason) const {
  if (!(amplitude_m >= 0 && amplitude_m <= 1000)) {
    *reason = "relief_amplitude_m: must be in [0, 1000] m";
    return false;
  }
  if (!(wavelength_m >= 20 && wavelength_m <= 100000)) {
    *reason = "relief_wavelength_m: must be in [20, 100000] m";
    return false;
  }
  if (!(spacing_m > 0 && spacing_m <= wavelength_m / 8)) {
    *reason = "relief spacing: must be in (0, wavelength / 8] m";
    return false;
  }
  return true;
}

namespace {

// SplitMix64 of the lattice point, octave and seed: a value in [-1, 1].
double LatticeValue(int64_t i, int64_t j, int octave, uint64_t seed) {
  uint64_t z = seed * 0x9E3779B97F4A7C15ULL + static_cast<uint64_t>(i) * 0xBF58476D1CE4E5B9ULL +
               static_cast<uint64_t>(j) * 0x94D049BB133111EBULL + static_cast<uint64_t>(octave) * 0x2545F4914F6CDD1DULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

double Fade(double f) { return f * f * f * (f * (f * 6 - 15) + 10); }  // C2-smooth

// Value noise in [-1, 1] with lattice spacing 1 at (x, y).
double ValueNoise(double x, double y, int octave, uint64_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t i = static_cast<int64_t>(fx), j = static_cast<int64_t>(fy);
  const double u = Fade(x - fx), v = Fade(y - fy);
  const double a = LatticeValue(i, j, octave, seed), b = LatticeValue(i + 1, j, octave, seed);
  const double c = LatticeValue(i, j + 1, octave, seed), e = LatticeValue(i + 1, j + 1, octave, seed);
  return (1 - v) * ((1 - u) * a + u * b) + v * ((1 - u) * c + u * e);
}

double Hills(double x, double y, const HillsOptions& o) {
  constexpr double kWeights[3] = {1.0, 0.35, 0.12};
  double sum = 0, total = 0;
  for (int k = 0; k < 3; ++k) {
    const double scale = (1 << k) / o.wavelength_m;
    // Each octave's lattice is shifted by a seeded offset, so no lattice point sits on the origin.
    const double ox = 1000 * LatticeValue(k, 7, 99, o.seed), oy = 1000 * LatticeValue(7, k, 99, o.seed);
    sum += kWeights[k] * ValueNoise(x * scale + ox, y * scale + oy, k, o.seed);
    total += kWeights[k];
  }
  return o.amplitude_m * sum / total;
}

}  // namespace

HeightField MakeProceduralHills(const HillsOptions& options, const Eigen::Vector2d& min_m,
                                const Eigen::Vector2d& max_m) {
  const double s = options.spacing_m;
  const Eigen::Vector2d origin(std::floor(min_m.x() / s) * s, std::floor(min_m.y() / s) * s);
  const int cols = std::max(2, static_cast<int>(std::ceil((max_m.x() - origin.x()) / s)) + 1);
  const int rows = std::max(2, static_cast<int>(std::ceil((max_m.y() - origin.y()) / s)) + 1);
  const double h0 = Hills(0, 0, options);
  cv::Mat heights(rows, cols, CV_32F);
  cv::parallel_for_(cv::Range(0, rows), [&](const cv::Range& range) {
    for (int r = range.start; r < range.end; ++r) {
      float* row = heights.ptr<float>(r);
      for (int c = 0; c < cols; ++c)
        row[c] = static_cast<float>(Hills(origin.x() + c * s, origin.y() + r * s, options) - h0);
    }
  });
  return HeightField(heights, origin, s);
}

}  // namespace orthofuse
