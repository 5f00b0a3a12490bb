#include "core/geometry/rigid3.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace orthofuse {
namespace {

Rigid3d RandomRigid(std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  const Eigen::Quaterniond q =
      Eigen::Quaterniond(Eigen::Vector4d(u(*rng), u(*rng), u(*rng), u(*rng))).normalized();
  return Rigid3d(q, Eigen::Vector3d(u(*rng), u(*rng), u(*rng)));
}

TEST(Rigid3, KeepsFieldsAndConstructor) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  const Rigid3d t(q, Eigen::Vector3d(1, 2, 3));
  EXPECT_TRUE(t.rotation.isApprox(q));
  EXPECT_EQ(t.translation, Eigen::Vector3d(1, 2, 3));
  EXPECT_TRUE(Rigid3d().ToMatrix4().isIdentity(0.0));
}

TEST(Rigid3, InverseRoundTrip) {
  std::mt19937 rng(42);
  for (int i = 0; i < 100; ++i) {
    const Rigid3d b_from_a = RandomRigid(&rng);
    const Eigen::Matrix4d identity = (b_from_a * b_from_a.Inverse()).ToMatrix4();
    EXPECT_LT((identity - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::Matrix4d identity2 = (b_from_a.Inverse() * b_from_a).ToMatrix4();
    EXPECT_LT((identity2 - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Rigid3, ComposeAndApplyMatchMatrices) {
  std::mt19937 rng(7);
  const Rigid3d c_from_b = RandomRigid(&rng);
  const Rigid3d b_from_a = RandomRigid(&rng);
  const Eigen::Vector3d p_in_a(0.5, -2.0, 3.0);
  const Eigen::Vector3d p_in_c = (c_from_b * b_from_a) * p_in_a;
  const Eigen::Vector4d expected =
      c_from_b.ToMatrix4() * b_from_a.ToMatrix4() * p_in_a.homogeneous();
  EXPECT_LT((p_in_c - expected.head<3>()).norm(), 1e-12);
  EXPECT_LT((c_from_b * (b_from_a * p_in_a) - p_in_c).norm(), 1e-12);
  EXPECT_LT((b_from_a.ToMatrix3x4() * p_in_a.homogeneous() - b_from_a * p_in_a).norm(), 1e-12);
  const Rigid3d back = Rigid3d::FromMatrix4(b_from_a.ToMatrix4());
  EXPECT_LT((back.ToMatrix4() - b_from_a.ToMatrix4()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Rigid3, InterpolateEndpointsAndMidpoint) {
  const Rigid3d a(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX())),
                  Eigen::Vector3d(0, 0, 0));
  const Rigid3d b(Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitX())),
                  Eigen::Vector3d(2, 4, -6));
  EXPECT_LT((Interpolate(a, b, 0.0).ToMatrix4() - a.ToMatrix4()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((Interpolate(a, b, 1.0).ToMatrix4() - b.ToMatrix4()).cwiseAbs().maxCoeff(), 1e-12);
  const Rigid3d mid = Interpolate(a, b, 0.5);
  const Eigen::AngleAxisd mid_aa(mid.rotation);
  EXPECT_NEAR(mid_aa.angle(), 0.6, 1e-12);
  EXPECT_LT((mid_aa.axis() - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_LT((mid.translation - Eigen::Vector3d(1, 2, -3)).norm(), 1e-12);
}

TEST(Rigid3, InterpolateTakesShortestArc) {
  // The same rotation with the quaternion's sign flipped must not send slerp the long way.
  const Eigen::Quaterniond q0(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()));
  Eigen::Quaterniond q1(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  q1.coeffs() *= -1.0;
  const Rigid3d mid =
      Interpolate(Rigid3d(q0, Eigen::Vector3d::Zero()), Rigid3d(q1, Eigen::Vector3d::Zero()), 0.5);
  EXPECT_NEAR(RotationAngle(mid), 0.2, 1e-12);
}

TEST(Rigid3, RotationAngle) {
  EXPECT_NEAR(RotationAngle(Rigid3d()), 0.0, 1e-15);
  const Rigid3d r(Eigen::Quaterniond(Eigen::AngleAxisd(3.0, Eigen::Vector3d(1, 1, 0).normalized())),
                  Eigen::Vector3d::Zero());
  EXPECT_NEAR(RotationAngle(r), 3.0, 1e-12);
  EXPECT_NEAR(RotationAngle(r.Inverse()), 3.0, 1e-12);
}

}  // namespace
}  // namespace orthofuse
