#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace orthofuse {

// A rigid transform b_from_a: p_in_b = rotation * p_in_a + translation. Named by both frames
// where it is used, e.g. `Rigid3d world_from_cam`. Frames chain left to right:
//
//   Rigid3d world_from_cam = world_from_body * body_from_cam;
//   Eigen::Vector3d p_in_world = world_from_cam * p_in_cam;
//   Rigid3d cam_from_world = world_from_cam.Inverse();
//
// A plain value; all members are const and thread-safe. `rotation` is expected to be unit
// norm; the operations below do not renormalise except Interpolate (slerp).
struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // unit quaternion
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& r, const Eigen::Vector3d& t) : rotation(r), translation(t) {}

  // The identity transform (a_from_a).
  static Rigid3d Identity() { return Rigid3d(); }

  // Builds b_from_a from a 4x4 (or the top 3x4 of a) homogeneous matrix [R t; 0 0 0 1]. The
  // rotation block is assumed orthonormal; it is converted to a normalised quaternion.
  static Rigid3d FromMatrix4(const Eigen::Matrix4d& b_from_a);

  // c_from_a = c_from_b * b_from_a. (`*this` is c_from_b.)
  Rigid3d operator*(const Rigid3d& b_from_a) const {
    return Rigid3d(rotation * b_from_a.rotation, rotation * b_from_a.translation + translation);
  }

  // p_in_b = b_from_a * p_in_a.
  Eigen::Vector3d operator*(const Eigen::Vector3d& p_in_a) const {
    return rotation * p_in_a + translation;
  }

  // a_from_b.
  Rigid3d Inverse() const {
    const Eigen::Quaterniond r_inv = rotation.conjugate();
    return Rigid3d(r_inv, -(r_inv * translation));
  }

  // The 4x4 homogeneous matrix [R t; 0 0 0 1].
  Eigen::Matrix4d ToMatrix4() const;
  // The 3x4 matrix [R t] (e.g. a camera's extrinsics when *this is cam_from_world).
  Eigen::Matrix<double, 3, 4> ToMatrix3x4() const;

  // Where frame a's origin sits in frame b (b_from_a's translation), for readability at call
  // sites: world_from_cam.Origin() is the camera centre in the world frame.
  const Eigen::Vector3d& Origin() const { return translation; }
};

// The transform a fraction t of the way from `b_from_a_0` (t = 0) to `b_from_a_1` (t = 1):
// slerp on the rotation (shortest arc), linear on the translation. t outside [0, 1]
// extrapolates. Both inputs must express the same pair of frames.
Rigid3d Interpolate(const Rigid3d& b_from_a_0, const Rigid3d& b_from_a_1, double t);

// Rotation angle of `b_from_a`, radians in [0, pi]. Handy for comparing two poses:
// RotationAngle(x.Inverse() * y).
double RotationAngle(const Rigid3d& b_from_a);

}  // namespace orthofuse
