#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <atomic>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/geometry/rigid3.h"

namespace ceres {
class Problem;
}

namespace orthofuse {

// Bundle adjustment for the feature SLAM (Ceres): local BA over a window of keyframes and the
// points they see, and pose-only optimisation for tracking. All pixels are in the SLAM's
// working image: undistorted, pinhole, at the working resolution.
//
//   BundleAdjustmentProblem ba;
//   ba.intrinsics = {fx, fy, cx, cy};
//   ba.keyframes.push_back({kf_id, cam_from_world, /*fixed=*/false});
//   ba.points.push_back({point_id, p_in_world});
//   ba.observations.push_back({kf_id, point_id, pixel, sigma_px});
//   BundleAdjustmentSummary summary;
//   std::vector<int> outliers;
//   SolveBundleAdjustment(BundleAdjustmentOptions(), &ba, /*extension=*/nullptr, &summary,
//                         &outliers);
//
// The functions are reentrant: two threads may solve two different problems at once.
//
// Gauge: a monocular problem is defined up to a similarity (7 DoF). Holding one keyframe
// fixed (the default when none is) removes rotation and translation but NOT scale: the scale
// direction stays free and is only held by Levenberg-Marquardt's damping, so it drifts a
// little from solve to solve. Hold two keyframes (ORB-SLAM: the covisible keyframes outside
// the local window) or use an extension with a scale term (GPS) to pin it.
//
// Cost per observation: the reprojection residual (analytic derivatives, in units of sigma_px,
// core/bundle_adjuster_cost.h) under a
// Huber loss of width huber_threshold; Ceres' Schur complement with the points eliminated
// first (DENSE_SCHUR up to dense_schur_max_keyframes free keyframes, else SPARSE_SCHUR).

// A pinhole camera (no distortion: the SLAM works on undistorted images).
struct PinholeIntrinsics {
  double fx = 1.0;  // pixels
  double fy = 1.0;  // pixels
  double cx = 0.0;  // pixels, OpenCV pixel-centre convention
  double cy = 0.0;  // pixels
};

// The Ceres parameter blocks of one keyframe's pose, cam_from_world: an Eigen quaternion in
// Eigen's storage order (x, y, z, w) on ceres::EigenQuaternionManifold, and a translation.
// The camera centre in the world is -(R^T t). Both blocks are always in the Ceres problem
// (also for a keyframe without observations), so an extension can attach residuals to them.
struct BaPoseBlock {
  double q[4] = {0.0, 0.0, 0.0, 1.0};  // x y z w
  double t[3] = {0.0, 0.0, 0.0};
};

struct BaKeyframe {
  int64_t id = 0;
  Rigid3d cam_from_world;
  bool fixed = false;  // held constant (the window's periphery, or the gauge)
};

struct BaPoint {
  int64_t id = 0;
  Eigen::Vector3d p_in_world = Eigen::Vector3d::Zero();
  bool fixed = false;
};

struct BaObservation {
  int64_t keyframe_id = 0;
  int64_t point_id = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // working-image pixels
  double sigma_px = 1.0;                            // 1-sigma, e.g. the pyramid scale of the octave
};

struct BundleAdjustmentProblem {
  PinholeIntrinsics intrinsics;
  std::vector<BaKeyframe> keyframes;
  std::vector<BaPoint> points;
  std::vector<BaObservation> observations;
};

// The extension point for residuals on keyframe poses, e.g. the GPS alignment term of the
// time sync (gps_sync). SolveBundleAdjustment calls AddResiduals once per solve, after the
// reprojection residuals are in and before solving; the implementation may add residual
// blocks and parameter blocks of its own (a Sim3, a time offset) but must not remove or
// re-parameterise the pose blocks. After the solve, OnSolved is called with the same map so
// that the extension can read back its own parameters (only when Ceres' solution is usable;
// the problem's keyframes are updated from the blocks after OnSolved returns). The Ceres
// problem takes ownership of the cost functions, loss functions and manifolds the extension
// adds (Ceres' default ownership), and of nothing else. AddResiduals runs on the solving
// thread; an extension instance must not be used by two solves at once.
class BundleAdjustmentExtension {
 public:
  virtual ~BundleAdjustmentExtension() = default;
  // `poses`: every keyframe id of the problem -> its pose blocks (already in `problem`,
  // constant when the keyframe is fixed).
  virtual void AddResiduals(const std::map<int64_t, BaPoseBlock*>& poses,
                            ceres::Problem* problem) = 0;
  virtual void OnSolved(const std::map<int64_t, BaPoseBlock*>& poses) { (void)poses; }
  // True when the extension's residuals fix the gauge (scale and position), so that the
  // solver does not need to hold a keyframe fixed.
  virtual bool FixesGauge() const { return false; }
};

struct BundleAdjustmentOptions {
  double huber_threshold = 2.4477;  // robust loss on normalised residuals (sqrt of chi2(2) 95 %), > 0
  double outlier_chi2 = 5.991;      // after solving, |r/sigma|^2 above this marks an outlier, > 0
  int max_iterations = 20;          // Levenberg-Marquardt iterations, >= 1
  int num_threads = 1;              // Ceres threads, >= 1 (OptimizePose is single-threaded)
  double max_solver_time_s = 1.0;   // wall-clock cap on the Ceres passes of one call, > 0
  // Up to this many non-fixed keyframes DENSE_SCHUR (a dense reduced camera system) is used,
  // beyond it SPARSE_SCHUR; >= 0. Dense is faster for a local window of ~10-30 keyframes.
  int dense_schur_max_keyframes = 40;
  // ORB-SLAM's local BA: after the first solve, the observations above outlier_chi2 (or
  // behind the camera) are switched off and the solve is run once more (up to max_iterations
  // again, within the same max_solver_time_s). The Huber loss bounds a gross outlier's pull
  // but does not remove it; this does. The outlier list is computed after the last pass.
  bool refine_without_outliers = true;
  // With refine_without_outliers: the first (outlier-finding) pass stops after this many
  // iterations; the second may use max_iterations. >= 1. ORB-SLAM uses 5; 10 measured better
  // here: after 5, good observations of points that still have a gross one are often above
  // the threshold and get switched off with it (2.8 % vs 0.3 % false outliers, at 5 % gross).
  int first_pass_iterations = 10;
  // ORB-SLAM's local-BA abort: when set, polled after every iteration; once it reads true
  // the solve stops (after at least min_iterations_before_abort iterations) with the solution
  // so far, and the second pass is skipped. Another thread sets it (the SLAM's tracker when it
  // waits for the mapper); null: never. Not owned.
  const std::atomic<bool>* abort = nullptr;
  // >= 0. phantom3-village's local BA takes ~4-6 in its first pass: the abort mostly skips
  // the second pass (3 was measured too, one of two reversed runs then lost track at frame 366).
  int min_iterations_before_abort = 6;
  // True when every field is in range; otherwise false with the first offending field named
  // in *reason (when given).
  bool Check(std::string* reason) const;
};

struct BundleAdjustmentSummary {
  int num_keyframes = 0;
  int num_fixed_keyframes = 0;
  int num_points = 0;
  int num_observations = 0;
  int num_outliers = 0;  // observations above outlier_chi2 after the solve
  // RMS over observations in front of the camera of the pixel error's norm,
  // sqrt(mean |projection - pixel|^2), working pixels; outliers included.
  double initial_rms_px = 0.0;       // RMS reprojection error before, working pixels
  double final_rms_px = 0.0;         // and after
  double final_inlier_rms_px = 0.0;  // after, over the observations not in the outlier list
  // Observations whose point was behind (or on) the camera before the solve: left out of the
  // Ceres problem (a residual cannot be evaluated there) and checked again afterwards.
  int num_skipped_observations = 0;
  int iterations = 0;         // Levenberg-Marquardt steps tried (successful + not), all passes
  bool aborted = false;       // stopped early through options.abort
  double solve_time_s = 0.0;  // wall clock of the whole call (building, solving, reading back)
  bool usable = false;        // Ceres reports a usable solution
  std::string message;        // why the call failed (invalid input, Ceres' message), or empty
  // One line, e.g. "BA: 10 kf (2 fixed), 1523 pts, rms 1.92 -> 0.71 px, 7 it, 12 outliers,
  // 35.1 ms" (followed by the message when not usable).
  std::string BriefReport() const;
};

// Solves `problem` in place: updates the poses of non-fixed keyframes and the non-fixed points.
// When no keyframe is fixed and the extension does not fix the gauge, the first keyframe is
// held fixed. Observations of unknown keyframe or point ids are an error (returns false,
// problem untouched). Fills `outlier_observations` (indices into problem->observations)
// when given. Returns whether Ceres produced a usable solution (when it did not, the
// problem is untouched too and summary->message has Ceres' reason).
//
// Also false, with the problem untouched and the reason in summary->message: invalid
// options, no keyframes or no observations, duplicate keyframe or point ids, non-finite
// values, a zero quaternion, intrinsics with fx or fy <= 0, sigma_px <= 0. Quaternions are
// normalised on the way in. Points without observations are left as they are. Outliers
// (indices ascending): observations whose |r / sigma_px|^2 exceeds options.outlier_chi2
// after the solve, or whose point is then behind the camera (cleared when false is returned).
// `extension`, `summary` and `outlier_observations` may be null. A point with a single
// observation keeps a free depth (held only by the damping): give the solver points seen
// at least twice. Cost: see core/README.md (~0.1 s for 15 keyframes / 3000 points / 20000
// observations on one core).
bool SolveBundleAdjustment(const BundleAdjustmentOptions& options, BundleAdjustmentProblem* problem,
                           BundleAdjustmentExtension* extension, BundleAdjustmentSummary* summary,
                           std::vector<int>* outlier_observations);

// One 3-D point (held fixed) seen by the camera being tracked.
struct PoseObservation {
  Eigen::Vector3d p_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  double sigma_px = 1.0;
};

// Pose-only optimisation for tracking: refines *cam_from_world from fixed points with a
// robust loss, in rounds (ORB-SLAM style): after each round, observations above outlier_chi2
// are dropped for the next round and marked false in *inliers. Returns the number of inliers
// (0 when the input has fewer than 3 observations; the pose is then untouched).
//
// Details: 4 rounds of up to options.max_iterations (capped at 10, ORB-SLAM's figure)
// Levenberg-Marquardt steps on SE(3) (hand-written: Ceres' per-call overhead is larger than
// the whole solve at this size), Huber of width huber_threshold on the normalised residual.
// Every observation is re-classified after every round with the current pose, so one dropped
// early can come back. A point behind the camera is an outlier. Rounds stop early when fewer
// than 3 inliers remain. *inliers is resized to observations.size() (all false when 0 is
// returned). Invalid options, non-finite values, sigma_px <= 0 or fx, fy <= 0 return 0 with
// the pose untouched. Reentrant; allocates only *inliers.
int OptimizePose(const PinholeIntrinsics& intrinsics,
                 const std::vector<PoseObservation>& observations,
                 const BundleAdjustmentOptions& options, Rigid3d* cam_from_world,
                 std::vector<bool>* inliers);

// Reprojection of a world point through cam_from_world and the intrinsics; false when the
// point is behind the camera (z <= 0).
bool ProjectPinhole(const PinholeIntrinsics& intrinsics, const Rigid3d& cam_from_world,
                    const Eigen::Vector3d& p_in_world, Eigen::Vector2d* pixel);

}  // namespace orthofuse
