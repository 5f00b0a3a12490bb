#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry/rigid3.h"

namespace orthofuse {

// A ground plane in a local ENU-like frame (x east, y north, z up, metres).
struct GroundPlane {
  Eigen::Vector3d point_in_enu = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_in_enu = Eigen::Vector3d::UnitZ();  // unit, pointing up (z >= 0)

  // Height of the plane above the x-y plane at (x, y), metres. The plane must not be
  // vertical (normal z > 0).
  double HeightAt(double x, double y) const;
  // Signed distance of a point above the plane, metres.
  double DistanceTo(const Eigen::Vector3d& p) const { return normal_in_enu.dot(p - point_in_enu); }
  // Where the ray `ray` (any length) from `centre` meets the plane: *p = centre + *t · ray (t
  // optional); false when it does not go down towards the plane or meets it behind the centre.
  bool Intersect(const Eigen::Vector3d& centre, const Eigen::Vector3d& ray, Eigen::Vector3d* p,
                 double* t = nullptr) const;
  // A plane from an NPU-style pose (x y z qx qy qz qw): its z axis is the normal.
  static GroundPlane FromPose(const Rigid3d& enu_from_plane);
};

struct PlaneFitOptions {
  double inlier_threshold_m = 0.5;  // a point within this distance of the plane is an inlier, > 0
  int max_iterations = 500;         // RANSAC samples at most, >= 1
  double confidence = 0.999;        // stop early once an outlier-free sample is this likely, (0, 1)
  uint64_t seed = 7;                // sampling seed: the same points give the same plane
  bool Check(std::string* reason) const;
};

struct PlaneFitSummary {
  int num_points = 0;
  int num_inliers = 0;
  int iterations = 0;
  double rms_m = 0;  // RMS distance of the inliers to the refined plane
  std::string BriefReport() const;  // "plane: 812/1000 inliers, rms 0.061 m, 23 iterations"
};

// Robust plane through 3-D points (e.g. SLAM map points of the ground): RANSAC on 3-point
// samples, then a least-squares refit (smallest principal axis) on the inliers. Returns false
// (plane untouched) with fewer than 3 points, for (near-)collinear points, or when no sample
// has 3 inliers. Deterministic for a given seed.
bool FitGroundPlane(const std::vector<Eigen::Vector3d>& points, const PlaneFitOptions& options,
                    GroundPlane* plane, PlaneFitSummary* summary = nullptr);

}  // namespace orthofuse
