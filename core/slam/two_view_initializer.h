#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "core/slam/bundle_adjuster.h"
#include "core/geometry/rigid3.h"

namespace orthofuse {

// Monocular two-view initialisation (ORB-SLAM's Initializer): a homography and a fundamental
// matrix are estimated by RANSAC on the same 8-point samples (in parallel, two threads), both
// are scored with the symmetric transfer chi-square score, and the homography is taken when
// S_H / (S_H + S_F) > homography_ratio. Motion is recovered from the chosen model
// (cv::decomposeHomographyMat, or E = K^T F K and its four-fold ambiguity), keeping the
// solution that triangulates the most points in front of both cameras with a clear winner;
// points are triangulated with parallax and reprojection checks. Aerial scenes are nearly
// planar, so the homography is the usual pick; a pure rotation or a tiny baseline is
// rejected with a reason rather than accepted with garbage.
//
//   TwoViewResult init;
//   std::string why_not;
//   if (!InitializeTwoView(intrinsics, px0, px1, TwoViewOptions(), &init, &why_not)) {
//     VLOG(1) << "not yet: " << why_not;  // try a later frame
//   }
//
// Frames: camera 0 is the reference; cam1_from_cam0 maps points in camera 0 to camera 1
// (OpenCV axes: x right, y down, z forward). Pure function: thread-safe.

struct TwoViewOptions {
  double ransac_threshold_px = 1.0;  // sigma for the H/F scores (ORB-SLAM uses 1 px), > 0
  int ransac_iterations = 200;       // 8-point samples for each model, [1, 100000]
  double homography_ratio = 0.40;    // choose H when S_H / (S_H + S_F) > this, [0, 1]
                                     // (aerial scenes: H is the usual pick)
  double min_parallax_deg = 1.0;     // median parallax of the triangulated points at least this, >= 0
  int min_triangulated = 60;         // and at least this many good points, >= 1
  double max_reprojection_px = 2.0;  // a point is good when reprojected within this in both views, > 0
  uint64_t seed = 1;                 // RANSAC sampling: deterministic
  bool Check(std::string* reason) const;
};

struct TwoViewResult {
  bool used_homography = false;
  double score_h = 0, score_f = 0;   // the model scores (larger = better)
  Rigid3d cam1_from_cam0;            // scale: median depth of the points in view 0 is 1
  std::vector<int> point_match;      // for each triangulated point: index into the input match list
  std::vector<Eigen::Vector3d> points_in_cam0;  // same order as point_match, same scale
  double median_parallax_deg = 0;
  int num_inliers = 0;               // matches consistent with the chosen model
  std::string BriefReport() const;   // "H (S_H 0.81): 612/700 inliers, 598 points, parallax 5.2 deg"
};

// px0[i] <-> px1[i] are matched pixels in two views (working image, pinhole `intrinsics`).
// Returns false with *why_not ("too little parallax: 0.4 deg", "only 23 points triangulated",
// ...) when the pair is not good enough; *result then still holds the scores and the model
// choice for diagnosis. Inputs of different sizes, fewer than 8 matches, non-finite pixels or
// bad options are reported the same way (false), never a crash.
bool InitializeTwoView(const PinholeIntrinsics& intrinsics, const std::vector<Eigen::Vector2d>& px0,
                       const std::vector<Eigen::Vector2d>& px1, const TwoViewOptions& options,
                       TwoViewResult* result, std::string* why_not);

// Linear (DLT) triangulation of one point from two 3 x 4 projection matrices (pixel K[R|t]
// or normalised [R|t]) and its image in each (same units). False when the point is at
// infinity or the result is not finite. Used by the initialiser and the local mapper.
bool TriangulateLinear(const Eigen::Matrix<double, 3, 4>& P0, const Eigen::Matrix<double, 3, 4>& P1,
                       const Eigen::Vector2d& x0, const Eigen::Vector2d& x1, Eigen::Vector3d* p);

}  // namespace orthofuse
