#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

#include "core/geometry/rigid3.h"

namespace orthofuse {

// A similarity transform b_from_a: p_in_b = scale * (rotation * p_in_a) + translation. The
// georeference is one of these (`Sim3d enu_from_local`: SLAM's arbitrary-scale local frame
// to ENU metres).
//
//   Sim3d enu_from_local;
//   UmeyamaFit(p_in_local, p_in_enu, /*with_scale=*/true, &enu_from_local);
//   Eigen::Vector3d p_in_enu = enu_from_local * p_in_local;
//
// A plain value; thread-safe for reading. scale must be > 0 and rotation unit norm.
struct Sim3d {
  double scale = 1.0;                                            // > 0, unitless
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // unit quaternion
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();         // in frame b's units

  Sim3d() = default;
  Sim3d(double s, const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : scale(s), rotation(r), translation(t) {}

  // b_from_a with scale 1.
  static Sim3d FromRigid3d(const Rigid3d& b_from_a) {
    return Sim3d(1.0, b_from_a.rotation, b_from_a.translation);
  }
  // The rotation and translation only; the scale is dropped (not folded in). Use when the
  // scale is known to be 1, or to get the rigid part of a georeference.
  Rigid3d ToRigid3d() const { return Rigid3d(rotation, translation); }

  // c_from_a = c_from_b * b_from_a. (`*this` is c_from_b.)
  Sim3d operator*(const Sim3d& b_from_a) const {
    return Sim3d(scale * b_from_a.scale, rotation * b_from_a.rotation,
                 scale * (rotation * b_from_a.translation) + translation);
  }

  // p_in_b = b_from_a * p_in_a.
  Eigen::Vector3d operator*(const Eigen::Vector3d& p_in_a) const {
    return scale * (rotation * p_in_a) + translation;
  }

  // Maps a pose into frame b: for `a_from_cam` (a rigid pose in frame a) returns
  // b_from_cam, whose translation is scaled and whose rotation is rotated; the scale itself
  // is not part of the result (a camera pose stays rigid).
  Rigid3d TransformPose(const Rigid3d& a_from_cam) const {
    return Rigid3d(rotation * a_from_cam.rotation, *this * a_from_cam.translation);
  }

  // a_from_b.
  Sim3d Inverse() const {
    const Eigen::Quaterniond r_inv = rotation.conjugate();
    return Sim3d(1.0 / scale, r_inv, -(r_inv * translation) / scale);
  }

  // The 4x4 homogeneous matrix [sR t; 0 0 0 1].
  Eigen::Matrix4d ToMatrix4() const;
};

// A fraction t of the way from `b_from_a_0` (t = 0) to `b_from_a_1` (t = 1): scale
// interpolated geometrically (exp of lerped log), slerp on the rotation, linear on the
// translation.
Sim3d Interpolate(const Sim3d& b_from_a_0, const Sim3d& b_from_a_1, double t);

// Least-squares similarity (or rigid, with_scale = false) transform mapping `src[i]` onto
// `dst[i]` (Umeyama 1991): minimises sum |dst_from_src * src[i] - dst[i]|^2. Returns false,
// leaving the outputs untouched, when the sizes differ, there are fewer than 3 points, a
// value is not finite, or the source points are (nearly) collinear or coincident, where the
// rotation about the line is undetermined (second singular value of the centred source
// below 1e-9 of the first). On success fills *dst_from_src and, when given, *rms_residual
// (root mean square of |dst_from_src * src[i] - dst[i]|, in dst units). Thread-safe.
bool UmeyamaFit(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                bool with_scale, Sim3d* dst_from_src, double* rms_residual = nullptr);

// Root mean square of |dst_from_src * src[i] - dst[i]| (dst units); 0 for empty input.
// Requires src.size() == dst.size().
double RmsResidual(const Sim3d& dst_from_src, const std::vector<Eigen::Vector3d>& src,
                   const std::vector<Eigen::Vector3d>& dst);

}  // namespace orthofuse
