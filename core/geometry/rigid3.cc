#include "core/geometry/rigid3.h"

#include <cmath>

namespace orthofuse {

Rigid3d Rigid3d::FromMatrix4(const Eigen::Matrix4d& b_from_a) {
  const Eigen::Matrix3d r = b_from_a.topLeftCorner<3, 3>();
  return Rigid3d(Eigen::Quaterniond(r).normalized(), b_from_a.topRightCorner<3, 1>());
}

Eigen::Matrix4d Rigid3d::ToMatrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Eigen::Matrix<double, 3, 4> Rigid3d::ToMatrix3x4() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Rigid3d Interpolate(const Rigid3d& b_from_a_0, const Rigid3d& b_from_a_1, double t) {
  // Eigen's slerp takes the shortest arc (it flips the sign of q1 when q0 . q1 < 0).
  const Eigen::Quaterniond r =
      b_from_a_0.rotation.normalized().slerp(t, b_from_a_1.rotation.normalized());
  const Eigen::Vector3d p = (1.0 - t) * b_from_a_0.translation + t * b_from_a_1.translation;
  return Rigid3d(r.normalized(), p);
}

double RotationAngle(const Rigid3d& b_from_a) {
  const Eigen::Quaterniond q = b_from_a.rotation.normalized();
  // 2 atan2(|v|, |w|) is accurate for small and large angles alike.
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
}

}  // namespace orthofuse
