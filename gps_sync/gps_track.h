#pragma once

#include <Eigen/Core>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "core/base/time.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// A C1 piecewise cubic Hermite curve through 3-D samples at strictly increasing, irregular
// times (seconds from any origin). Tangents are the three-point non-uniform finite
// differences (exact for a quadratic), one-sided at the ends of a piece. The curve is split
// into pieces wherever two consecutive samples are more than `max_gap_s` apart: inside such
// a gap there is no value (an outage). A time within kNodeToleranceS of a sample always
// evaluates to that sample, even for an isolated one (photos: one fix per image).
//
// Evaluate is templated so that Ceres jets flow through it: the segment is chosen from the
// scalar part of the time and the cubic is evaluated in T, so the derivative with respect
// to the time (e.g. a clock offset) is exact. Immutable after construction: thread-safe.
//
//   HermiteTrack track(times_s, points, /*max_gap_s=*/3.0);
//   Eigen::Vector3d p, v;
//   if (track.Evaluate(12.3, &p, &v)) { ... }  // v in units per second
class HermiteTrack {
 public:
  static constexpr double kNodeToleranceS = 1e-6;

  HermiteTrack() = default;
  // times_s strictly increasing and finite, points finite, equal sizes; max_gap_s > 0.
  // Violations throw std::invalid_argument (a programming error: callers validate input).
  HermiteTrack(std::vector<double> times_s, std::vector<Eigen::Vector3d> points,
               double max_gap_s);

  size_t size() const { return t_.size(); }
  bool empty() const { return t_.empty(); }
  double start_s() const { return t_.empty() ? 0.0 : t_.front(); }
  double end_s() const { return t_.empty() ? 0.0 : t_.back(); }
  const std::vector<double>& times_s() const { return t_; }

  // Position (and velocity per second, when asked) at t_s; false outside the samples or in
  // a gap longer than max_gap_s.
  bool Evaluate(double t_s, Eigen::Vector3d* p, Eigen::Vector3d* v = nullptr) const;

  // The same for a Ceres jet (or double) time: writes p[0..2].
  template <typename T>
  bool Evaluate(const T& t_s, T* p) const;

 private:
  // Segment index i (interpolate on [t_i, t_i+1]) or, for a time on an isolated sample,
  // the sample index with *node_only set. -1 when there is no value at t.
  int Locate(double t_s, bool* node_only) const;
  static double ScalarPart(double t) { return t; }
  template <typename T>
  static double ScalarPart(const T& t) { return t.a; }

  std::vector<double> t_;
  std::vector<Eigen::Vector3d> p_;
  std::vector<Eigen::Vector3d> m_;  // tangents, units per second
  double max_gap_s_ = 0.0;
};

template <typename T>
bool HermiteTrack::Evaluate(const T& t_s, T* p) const {
  bool node_only = false;
  const int i = Locate(ScalarPart(t_s), &node_only);
  if (i < 0) return false;
  if (node_only) {
    for (int k = 0; k < 3; ++k) p[k] = T(p_[i][k]);
    return true;
  }
  const double h = t_[i + 1] - t_[i];
  const T s = (t_s - T(t_[i])) / T(h);
  const T s2 = s * s;
  const T s3 = s2 * s;
  const T h00 = T(2.0) * s3 - T(3.0) * s2 + T(1.0);
  const T h10 = s3 - T(2.0) * s2 + s;
  const T h01 = T(-2.0) * s3 + T(3.0) * s2;
  const T h11 = s3 - s2;
  for (int k = 0; k < 3; ++k) {
    p[k] = h00 * T(p_[i][k]) + h10 * T(h * m_[i][k]) + h01 * T(p_[i + 1][k]) +
           h11 * T(h * m_[i + 1][k]);
  }
  return true;
}

// Where a GpsTrack takes its heights from.
enum class VerticalSource {
  kAbsolute,  // the fixes' alt_m (ellipsoid or MSL: a constant offset within a flight)
  kRelative,  // rel_alt_m (height above take-off) on top of the ENU origin's height
  kNone,      // no usable height: the up component carries (almost) no information
};
const char* ToString(VerticalSource source);

struct GpsTrackOptions {
  double default_hacc_m = 2.0;  // horizontal 1-sigma per axis when a fix reports none, > 0
  double default_vacc_m = 4.0;  // vertical 1-sigma when a fix reports none, > 0
  double max_gap_s = 3.0;       // consecutive usable fixes further apart: an outage, > 0
  bool Check(std::string* reason) const;
};

// One fix in ENU with its 1-sigma per axis (east, north, up).
struct GpsSample {
  TimestampNs t_g_ns = 0;
  Eigen::Vector3d p_in_enu = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_m = Eigen::Vector3d::Ones();  // east, north, up; metres
  bool has_vertical = true;  // false: up is a placeholder with sigma kNoVerticalSigmaM
  int64_t source_line = 0;
};

// The GPS positions of a log in ENU on the GPS clock: interpolation at any time (cubic
// Hermite through the usable fixes), its time derivative, per-time covariance, and outage
// detection. Fixes with a non-finite latitude/longitude are dropped (counted). Heights: when
// at least half of the fixes have a finite alt_m they are used (fixes without one get no
// vertical information); else when at least half have rel_alt_m that is used; else none
// (VerticalSource). Horizontal accuracy hacc is taken as the 1-sigma of each horizontal
// axis. Not thread-safe for SetUsable; the const methods may be called concurrently.
//
//   GpsTrack track(log.fixes, enu, GpsTrackOptions());
//   Eigen::Vector3d p_in_enu, v_in_enu;
//   if (track.PositionAt(t_g_ns, &p_in_enu, &v_in_enu)) { ... }  // false in an outage
class GpsTrack {
 public:
  // Up sigma of a sample without usable height: large enough to carry no information, small
  // enough to keep a least-squares problem regular.
  static constexpr double kNoVerticalSigmaM = 1000.0;

  GpsTrack(const std::vector<GpsFix>& fixes, const LocalEnu& enu, const GpsTrackOptions& options);

  const std::vector<GpsSample>& samples() const { return samples_; }
  int num_dropped() const { return num_dropped_; }
  VerticalSource vertical() const { return vertical_; }
  const GpsTrackOptions& options() const { return options_; }

  // Marks samples unusable (outliers): usable.size() == samples().size(), else ignored.
  // The interpolant is rebuilt over the usable samples.
  void SetUsable(const std::vector<bool>& usable);
  bool usable(size_t i) const { return usable_[i]; }

  // ENU position (metres) and velocity (m/s) at t_g; false outside the usable fixes or in
  // an outage (the bracketing usable fixes are more than max_gap_s apart).
  bool PositionAt(TimestampNs t_g_ns, Eigen::Vector3d* p_in_enu,
                  Eigen::Vector3d* v_in_enu = nullptr) const;
  // Covariance (m^2, ENU) at t_g: the bracketing fixes' diagonal covariances blended
  // linearly (not reduced: neighbouring interpolated values share the same fixes).
  bool CovarianceAt(TimestampNs t_g_ns, Eigen::Matrix3d* covariance) const;
  // True when t_g lies inside the log's span but in an outage.
  bool InOutage(TimestampNs t_g_ns) const;
  // The outages [start, end] in t_g: gaps between consecutive usable fixes > max_gap_s.
  std::vector<std::pair<TimestampNs, TimestampNs>> Outages() const;

  TimestampNs start_ns() const;  // first / last usable fix; 0 when none
  TimestampNs end_ns() const;

 private:
  void Rebuild();
  double ToTrackSeconds(TimestampNs t_g_ns) const { return NsToSeconds(t_g_ns - origin_ns_); }

  GpsTrackOptions options_;
  std::vector<GpsSample> samples_;
  std::vector<bool> usable_;
  std::vector<size_t> usable_index_;  // track sample k -> samples_ index
  HermiteTrack track_;
  TimestampNs origin_ns_ = 0;
  VerticalSource vertical_ = VerticalSource::kNone;
  int num_dropped_ = 0;
};

}  // namespace orthofuse
