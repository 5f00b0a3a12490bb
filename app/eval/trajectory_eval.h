#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <string>
#include <vector>

#include "core/geometry/rigid3.h"
#include "core/geometry/timed_pose.h"
#include "core/geometry/sim3.h"
#include "core/base/time.h"

namespace orthofuse {

// Trajectory metrics of an estimated camera path against the simulator's ground truth, in
// one metric world frame (the truth's local ENU: x east, y north, z up, metres). Geodetic
// inputs are converted to that frame by the caller (app/eval_command.cc, via gps_sync).
//
//   std::vector<TimedPose> truth = ...;     // every simulated frame
//   std::vector<TimedPose> estimate = ...;  // keyframes.csv, converted to the truth ENU
//   TrajectoryEval eval = EvaluateTrajectory(truth, estimate, TrajectoryEvalOptions());
//   LOG(INFO) << eval.BriefReport();
//
// Everything here is a pure function of its arguments: thread-safe.

// One row of truth/poses.csv: the pose in the truth ENU frame and the camera centre in WGS84.
struct TruthPoseRow {
  TimedPose pose;
  double lat_deg = 0.0;  // WGS84
  double lon_deg = 0.0;  // WGS84
  double alt_m = 0.0;    // ellipsoidal height
};

// One row of a session's keyframes.csv: camera centre in WGS84 and the world_from_cam
// rotation in the local ENU frame at that point.
struct KeyframeRow {
  TimestampNs t_v_ns = 0;
  double lat_deg = 0.0;
  double lon_deg = 0.0;
  double alt_m = 0.0;  // ellipsoidal height, metres
  Eigen::Quaterniond world_from_cam_rotation = Eigen::Quaterniond::Identity();
  int64_t line = 0;  // 1-based line in the file, for messages
};

// Reads truth/poses.csv (header `time,x_east,y_north,z_up,qw,qx,qy,qz,lat,lon,alt`, columns
// in any order, other columns ignored; '#' lines and blank lines skipped). Quaternions are
// normalised. Throws InputError naming the file and line for: a missing file, a missing
// column (names it), a wrong field count, a non-number, a zero quaternion, times that do not
// strictly increase, or no row at all.
std::vector<TruthPoseRow> ReadTruthPosesCsv(const std::string& path);

// Reads a session's keyframes.csv (header `time,lat,lon,alt,qw,qx,qy,qz`), with the same
// rules and errors as ReadTruthPosesCsv except that times need not be sorted (rows are
// returned sorted by time).
std::vector<KeyframeRow> ReadKeyframesCsv(const std::string& path);

// Statistics of a list of non-negative errors (metres or degrees, as named by the field that
// holds it). All zero when count == 0.
struct ErrorStats {
  int count = 0;
  double rmse = 0.0;    // sqrt(mean(e^2))
  double mean = 0.0;
  double median = 0.0;  // middle value (mean of the two middle ones for an even count)
  double max = 0.0;

  static ErrorStats Of(std::vector<double> errors);
};

// Relative pose error over pairs of keyframes (i, j) a fixed step apart: with T the truth
// and E the estimate, err = (T_i^-1 T_j)^-1 (E_i^-1 E_j).
struct RpeStats {
  std::string delta;              // what the step is, e.g. "1 s" or "10 % of path (12.3 m)"
  int pairs = 0;                  // pairs used
  double translation_rmse_m = 0;  // RMSE of |t(err)|
  double translation_rmse_pct = 0;  // RMSE of 100 |t(err)| / (truth path length i..j)
  double rotation_rmse_deg = 0;   // RMSE of the rotation angle of err
};

// Errors at one matched keyframe.
struct KeyframeError {
  TimestampNs t_v_ns = 0;
  Eigen::Vector3d position_error_m = Eigen::Vector3d::Zero();  // estimate - truth, ENU
  double ate_error_m = 0.0;     // |truth_from_estimate * p_est - p_truth| after alignment
  double rotation_error_deg = 0.0;  // angle of truth^-1 * estimate rotation
};

// Options of EvaluateTrajectory.
struct TrajectoryEvalOptions {
  // A keyframe is matched only when the truth poses around its time are at most this far
  // apart (seconds, > 0) and it lies inside the truth's time span.
  double max_truth_gap_s = 1.0;
  double rpe_delta_s = 1.0;          // time step of the first RPE (seconds, > 0)
  double rpe_path_fraction = 0.10;   // distance step of the second RPE, fraction of path (0, 1]
  // A pair (i, j) counts only when its step is at most this factor times the wanted one
  // (keyframes are sparse; >= 1).
  double rpe_max_step_factor = 1.5;

  bool Check(std::string* reason) const;
};

// Every trajectory number; units in the field names.
struct TrajectoryEval {
  int keyframes_total = 0;
  int keyframes_matched = 0;      // inside the truth's time span and gaps
  double truth_path_length_m = 0.0;  // along the matched truth positions
  std::vector<KeyframeError> per_keyframe;  // matched keyframes, by time

  // Absolute errors, no alignment: |e|, |(e_east, e_north)|, |e_up| in metres.
  ErrorStats position_error_m;
  ErrorStats horizontal_error_m;
  ErrorStats vertical_error_m;
  ErrorStats rotation_error_deg;

  // ATE after the least-squares Sim3 (Umeyama) that maps the estimate onto the truth.
  bool ate_valid = false;         // false: fewer than 3 matches or a degenerate path
  Sim3d truth_from_estimate;      // the fitted alignment
  double estimate_scale = 1.0;    // size of the estimate / size of the truth (1 / fit scale)
  double ate_rmse_m = 0.0;        // RMSE after Sim3 alignment
  double ate_se3_rmse_m = 0.0;    // RMSE after rigid (scale 1) alignment

  RpeStats rpe_time;              // over rpe_delta_s
  RpeStats rpe_path;              // over rpe_path_fraction of the path length

  // "12/12 keyframes, abs rmse 0.52 m (h 0.40, v 0.33), ATE 0.10 m @ scale 1.002, ...".
  std::string BriefReport() const;
};

// Matches each estimated keyframe to the truth at the same time (slerp/lerp between the two
// neighbouring truth poses) and computes every metric above. `truth` must be sorted by time
// (ReadTruthPosesCsv guarantees it); `estimate` may be in any order.
TrajectoryEval EvaluateTrajectory(const std::vector<TimedPose>& truth,
                                  const std::vector<TimedPose>& estimate,
                                  const TrajectoryEvalOptions& options);

// The truth pose at t_v_ns, interpolated between its neighbours; false outside the truth's
// span or across a gap longer than max_gap_s. `truth` sorted by time.
bool InterpolateTruth(const std::vector<TimedPose>& truth, TimestampNs t_v_ns, double max_gap_s,
                      Rigid3d* world_from_cam);

}  // namespace orthofuse
