#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <map>
#include <string>

#include "core/slam/bundle_adjuster.h"
#include "core/geometry/sim3.h"
#include "core/base/time.h"
#include "gps_sync/time_sync.h"

namespace orthofuse {

// The GPS term of bundle adjustment (core/bundle_adjuster.h's extension point). For each
// keyframe of the problem that has GPS at t_v + t_vg (TimeSync::GpsAtVideoTime with the
// published t_vg; none in an outage) and whose map is georeferenced, one residual
//   r = L^-1 (S_vg * c_local - P_gps(t_j + t_vg)),   c_local = -(R^T t)
// on the keyframe's pose blocks (cam_from_world), L the Cholesky factor of the GPS
// covariance, S_vg the published enu_from_local of the keyframe's map held fixed, and a Huber
// loss. The scale and drift of the SLAM map then follow the GPS along the whole flight.
// Everything is taken from the TimeSync at construction: build one per BA solve, on the
// thread that owns the TimeSync; the extension itself is then independent of it.
//
//   std::map<int64_t, GpsKeyframeClock> clocks = {{kf.id, {kf.t_v_ns, kf.map_id}}, ...};
//   GpsAlignmentExtension gps(sync, clocks);
//   SolveBundleAdjustment(options, &problem, &gps, &summary, nullptr);
struct GpsKeyframeClock {
  TimestampNs t_v_ns = 0;  // video clock
  int map_id = 0;          // SLAM map of the keyframe
};

struct GpsAlignmentOptions {
  // Huber threshold on the normalised residual (sqrt of chi2(3) 95 %), > 0.
  double huber_threshold = 2.7955;
  // FixesGauge needs the GPS positions to span more than a line: second singular value of
  // the centred positions over the first above this, and ...
  double min_planarity = 0.01;
  // ... the RMS spread along the second direction above this (m) and above spread_sigmas
  // times the GPS's horizontal 1-sigma (noise alone must not make a line look planar).
  double min_spread_m = 1.0;
  double spread_sigmas = 3.0;
  bool Check(std::string* reason) const;
};

class GpsAlignmentExtension : public BundleAdjustmentExtension {
 public:
  GpsAlignmentExtension(const TimeSync& sync, const std::map<int64_t, GpsKeyframeClock>& keyframes,
                        const GpsAlignmentOptions& options = GpsAlignmentOptions());

  void AddResiduals(const std::map<int64_t, BaPoseBlock*>& poses, ceres::Problem* problem) override;
  void OnSolved(const std::map<int64_t, BaPoseBlock*>& poses) override;
  // True when >= 3 keyframes with a GPS term are not collinear: those of the last
  // AddResiduals, or before the first call those of the constructor.
  bool FixesGauge() const override { return fixes_gauge_; }

  bool HasGps(int64_t keyframe_id) const { return terms_.count(keyframe_id) > 0; }
  int num_keyframes_with_gps() const { return static_cast<int>(terms_.size()); }
  int num_residuals_added() const { return num_added_; }  // by the last AddResiduals
  // RMS (metres, ENU) of S_vg * c_local - P_gps over the keyframes of the last OnSolved.
  double solved_rms_m() const { return solved_rms_m_; }

 private:
  struct Term {
    Eigen::Vector3d p_in_enu = Eigen::Vector3d::Zero();
    Eigen::Matrix3d sqrt_information = Eigen::Matrix3d::Identity();  // L^-1
    double sigma_h_m = 0.0;  // horizontal 1-sigma, sqrt of the mean east/north variance
    Sim3d enu_from_local;
  };
  bool Spans(const std::vector<int64_t>& ids) const;

  GpsAlignmentOptions options_;
  std::map<int64_t, Term> terms_;
  bool fixes_gauge_ = false;
  int num_added_ = 0;
  double solved_rms_m_ = 0.0;
};

}  // namespace orthofuse
