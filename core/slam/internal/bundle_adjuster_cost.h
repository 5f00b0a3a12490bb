#pragma once

// The reprojection residual of the local bundle adjustment (core/bundle_adjuster.cc), in a
// header of its own so that its test can hold the analytic Jacobian against Ceres' automatic
// differentiation of the same formula. Not part of the public interface.

#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>

#include "core/slam/bundle_adjuster.h"

namespace orthofuse {
namespace ba_internal {

// Below this depth (in the camera's units) a projection is treated as behind the camera:
// the residual's derivatives blow up there and the point is certainly wrong.
constexpr double kMinDepth = 1e-9;

// The reprojection residual in units of sigma: ((fx x/z + cx, fy y/z + cy) - pixel) / sigma
// with (x, y, z) = q * p_in_world + t (Eigen's quaternion-vector product, q in Eigen's
// storage order x y z w). The intrinsics are folded in with 1/sigma. An inactive residual is
// zero with zero derivatives: that switches an outlier off between two solves without
// rebuilding the Ceres problem. The templated operator() is the reference for autodiff
// (tests); the solver uses ReprojectionCostFunction below, which evaluates the same formula.
struct ReprojectionResidual {
  ReprojectionResidual(const PinholeIntrinsics& k, const Eigen::Vector2d& pixel, double sigma,
                       int observation_index)
      : observation(observation_index),
        ax(k.fx / sigma),
        ay(k.fy / sigma),
        bx((k.cx - pixel.x()) / sigma),
        by((k.cy - pixel.y()) / sigma) {}

  template <typename T>
  bool operator()(const T* q, const T* t, const T* p, T* r) const {
    if (!active) {
      r[0] = T(0.0);
      r[1] = T(0.0);
      return true;
    }
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(t);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_in_world(p);
    const Eigen::Matrix<T, 3, 1> p_in_cam = rotation * p_in_world + translation;
    // A step that takes a point through the camera plane is rejected (Ceres treats false as
    // "cannot evaluate here" and shrinks the trust region).
    if (!(p_in_cam.z() > T(kMinDepth))) return false;
    const T inv_z = T(1.0) / p_in_cam.z();
    r[0] = T(ax) * p_in_cam.x() * inv_z + T(bx);
    r[1] = T(ay) * p_in_cam.y() * inv_z + T(by);
    return true;
  }

  int observation;  // index into problem.observations
  bool active = true;
  double ax, ay, bx, by;
};

inline Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// ReprojectionResidual with hand-written derivatives (blocks: q 4, t 3, p_in_world 3; the
// quaternion's Jacobian is with respect to its 4 ambient coordinates, Ceres applies the
// manifold). About 4x cheaper than autodiff's 10-dimensional jets; local BA evaluates it
// ~12 000 times per iteration on phantom3. Does not own `residual`, which must outlive it
// (its `active` flag is read at every evaluation).
class ReprojectionCostFunction : public ceres::SizedCostFunction<2, 4, 3, 3> {
 public:
  explicit ReprojectionCostFunction(const ReprojectionResidual* residual) : f_(*residual) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    if (!f_.active) {
      residuals[0] = residuals[1] = 0.0;
      if (jacobians != nullptr) {
        const int sizes[3] = {8, 6, 6};  // 2 x (4, 3, 3)
        for (int b = 0; b < 3; ++b) {
          if (jacobians[b] != nullptr) std::fill(jacobians[b], jacobians[b] + sizes[b], 0.0);
        }
      }
      return true;
    }
    // Eigen's q * v: v + 2 w (u x v) + 2 u x (u x v), with u = (x, y, z), w the scalar part.
    const Eigen::Map<const Eigen::Vector3d> u(parameters[0]);
    const double w = parameters[0][3];
    const Eigen::Map<const Eigen::Vector3d> t(parameters[1]);
    const Eigen::Map<const Eigen::Vector3d> v(parameters[2]);
    const Eigen::Vector3d uv = u.cross(v);
    const Eigen::Vector3d p_in_cam = v + 2.0 * (w * uv + u.cross(uv)) + t;
    if (!(p_in_cam.z() > kMinDepth)) return false;
    const double inv_z = 1.0 / p_in_cam.z();
    const double xn = p_in_cam.x() * inv_z;
    const double yn = p_in_cam.y() * inv_z;
    residuals[0] = f_.ax * xn + f_.bx;
    residuals[1] = f_.ay * yn + f_.by;
    if (jacobians == nullptr) return true;
    // d r / d p_in_cam.
    Eigen::Matrix<double, 2, 3> dr_dc;
    dr_dc << f_.ax * inv_z, 0.0, -f_.ax * xn * inv_z, 0.0, f_.ay * inv_z, -f_.ay * yn * inv_z;
    if (jacobians[0] != nullptr) {
      // d p_in_cam / d u = 2 (-w [v]x + (u.v) I + u v^T - 2 v u^T), d p_in_cam / d w = 2 u x v.
      Eigen::Matrix<double, 3, 4> dc_dq;
      dc_dq.leftCols<3>() = 2.0 * (-w * Skew(v) + u.dot(v) * Eigen::Matrix3d::Identity() +
                                   u * v.transpose() - 2.0 * v * u.transpose());
      dc_dq.col(3) = 2.0 * uv;
      Eigen::Map<Eigen::Matrix<double, 2, 4, Eigen::RowMajor>> d_dq(jacobians[0]);
      d_dq = dr_dc * dc_dq;
    }
    if (jacobians[1] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> d_dt(jacobians[1]);
      d_dt = dr_dc;
    }
    if (jacobians[2] != nullptr) {
      // d p_in_cam / d v = I + 2 w [u]x + 2 [u]x^2 (the rotation matrix for a unit q).
      const Eigen::Matrix3d su = Skew(u);
      const Eigen::Matrix3d dc_dv = Eigen::Matrix3d::Identity() + 2.0 * w * su + 2.0 * su * su;
      Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> d_dp(jacobians[2]);
      d_dp = dr_dc * dc_dv;
    }
    return true;
  }

 private:
  const ReprojectionResidual& f_;
};

}  // namespace ba_internal
}  // namespace orthofuse
