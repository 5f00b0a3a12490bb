#pragma once
// Priors on camera centres for bundle adjustment: the residual of a GPS position (or any
// position measurement) against a keyframe's camera centre, and a BundleAdjustmentExtension
// that adds one per keyframe. The GPS alignment term of the time sync (gps_sync/) and the
// photo aligner (core/photo_aligner.h) both use CameraCentreCost.
//
//   std::map<int64_t, PositionPrior> priors = {{id, PositionPrior::Diagonal(p_enu, 2.0, 4.0)}};
//   PositionPriorExtension gps(priors);
//   SolveBundleAdjustment(options, &problem, &gps, &summary, &outliers);
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <vector>

#include "core/slam/bundle_adjuster.h"
#include "core/geometry/sim3.h"

namespace orthofuse {

// r = L (s R c + t - p): the camera centre c = -(q^-1 t) of a cam_from_world pose block
// (quaternion in Eigen's x y z w order, as BaPoseBlock), taken through a fixed Sim3 into the
// frame of the measurement p, weighted by L = the inverse Cholesky factor of p's covariance.
struct CameraCentreCost {
  CameraCentreCost(const Sim3d& frame_from_world, const Eigen::Vector3d& p_in_frame, const Eigen::Matrix3d& sqrt_info)
      : sim(frame_from_world), p(p_in_frame), sqrt_information(sqrt_info) {}

  template <typename T>
  bool operator()(const T* q, const T* t, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> cam_from_world(q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(t);
    const Eigen::Matrix<T, 3, 1> c = -(cam_from_world.conjugate() * translation);
    const Eigen::Matrix<T, 3, 1> c_frame = T(sim.scale) * (sim.rotation.cast<T>() * c) + sim.translation.cast<T>();
    Eigen::Map<Eigen::Matrix<T, 3, 1>> residual(r);
    residual = sqrt_information.cast<T>() * (c_frame - p.cast<T>());
    return true;
  }

  Sim3d sim;
  Eigen::Vector3d p;
  Eigen::Matrix3d sqrt_information;
};

// The camera centre of a pose block (cam_from_world, x y z w quaternion).
Eigen::Vector3d CameraCentreOf(const BaPoseBlock& block);

// Singular values (descending) of the points minus their mean: s[1] / s[0] small means they
// lie near a line, s[1] / sqrt(n) is their spread across it. Zero for fewer than 2 points.
Eigen::Vector3d CentredSingularValues(const std::vector<Eigen::Vector3d>& points);

// One camera-centre measurement in the BA's world frame.
struct PositionPrior {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sqrt_information = Eigen::Matrix3d::Identity();  // inverse Cholesky factor of the covariance
  // Independent horizontal (x, y) and vertical (z) 1-sigma, metres (> 0).
  static PositionPrior Diagonal(const Eigen::Vector3d& p, double sigma_h_m, double sigma_v_m);
};

// Adds CameraCentreCost (identity Sim3, Huber loss on the normalised residual) for every
// keyframe of the problem that has a prior. The priors fix the gauge when at least three of
// the keyframes they touch are not collinear (planarity above min_planarity).
class PositionPriorExtension : public BundleAdjustmentExtension {
 public:
  explicit PositionPriorExtension(std::map<int64_t, PositionPrior> priors, double huber_threshold = 2.4477,
                                  double min_planarity = 1e-3);
  void AddResiduals(const std::map<int64_t, BaPoseBlock*>& poses, ceres::Problem* problem) override;
  void OnSolved(const std::map<int64_t, BaPoseBlock*>& poses) override;
  bool FixesGauge() const override { return fixes_gauge_; }
  // RMS distance (metres) of the solved camera centres from their priors, after OnSolved.
  double rms_m() const { return rms_m_; }
  int num_added() const { return num_added_; }

 private:
  std::map<int64_t, PositionPrior> priors_;
  double huber_threshold_;
  double min_planarity_;
  bool fixes_gauge_ = false;
  int num_added_ = 0;
  double rms_m_ = 0.0;
};

}  // namespace orthofuse
