#include "core/geometry/sim3.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace orthofuse {
namespace {

const Sim3d kTruth(
    3.7, Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized())),
    Eigen::Vector3d(120.0, -45.0, 30.0));

double MaxAbs(const Eigen::Matrix4d& m) { return m.cwiseAbs().maxCoeff(); }

TEST(Sim3, InverseAndComposeRoundTrip) {
  const Eigen::Matrix4d identity = (kTruth * kTruth.Inverse()).ToMatrix4();
  EXPECT_LT(MaxAbs(identity - Eigen::Matrix4d::Identity()), 1e-12);
  EXPECT_LT(MaxAbs((kTruth.Inverse() * kTruth).ToMatrix4() - Eigen::Matrix4d::Identity()), 1e-12);
  const Sim3d other(0.5, Eigen::Quaterniond(Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitY())),
                    Eigen::Vector3d(1, 2, 3));
  EXPECT_LT(MaxAbs((kTruth * other).ToMatrix4() - kTruth.ToMatrix4() * other.ToMatrix4()), 1e-10);
  const Eigen::Vector3d p(1.0, -2.0, 0.5);
  EXPECT_LT(((kTruth * other) * p - kTruth * (other * p)).norm(), 1e-10);
  EXPECT_LT((kTruth.Inverse() * (kTruth * p) - p).norm(), 1e-12);
}

TEST(Sim3, RigidConversionsAndPoses) {
  const Rigid3d rigid(kTruth.rotation, kTruth.translation);
  const Sim3d s = Sim3d::FromRigid3d(rigid);
  EXPECT_EQ(s.scale, 1.0);
  EXPECT_LT(MaxAbs(s.ToMatrix4() - rigid.ToMatrix4()), 1e-15);
  EXPECT_LT(MaxAbs(kTruth.ToRigid3d().ToMatrix4() - rigid.ToMatrix4()), 1e-15);
  // A camera 2 units along x in the local frame sits at scale * R * (2, 0, 0) + t.
  const Rigid3d local_from_cam(Eigen::Quaterniond::Identity(), Eigen::Vector3d(2, 0, 0));
  const Rigid3d enu_from_cam = kTruth.TransformPose(local_from_cam);
  EXPECT_LT((enu_from_cam.translation - kTruth * Eigen::Vector3d(2, 0, 0)).norm(), 1e-12);
  EXPECT_TRUE(enu_from_cam.rotation.isApprox(kTruth.rotation, 1e-12));
}

TEST(Sim3, InterpolateEndpointsAndMidpoint) {
  const Sim3d a(2.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 0));
  const Sim3d b(8.0, Eigen::Quaterniond(Eigen::AngleAxisd(0.8, Eigen::Vector3d::UnitZ())),
                Eigen::Vector3d(4, 0, 2));
  EXPECT_LT(MaxAbs(Interpolate(a, b, 0.0).ToMatrix4() - a.ToMatrix4()), 1e-12);
  EXPECT_LT(MaxAbs(Interpolate(a, b, 1.0).ToMatrix4() - b.ToMatrix4()), 1e-12);
  const Sim3d mid = Interpolate(a, b, 0.5);
  EXPECT_NEAR(mid.scale, 4.0, 1e-12);  // geometric mean
  EXPECT_NEAR(Eigen::AngleAxisd(mid.rotation).angle(), 0.4, 1e-12);
  EXPECT_LT((mid.translation - Eigen::Vector3d(2, 0, 1)).norm(), 1e-12);
}

std::vector<Eigen::Vector3d> RandomPoints(int n, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-50.0, 50.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < n; ++i) points.emplace_back(u(*rng), u(*rng), 0.2 * u(*rng));
  return points;
}

TEST(Umeyama, RecoversSim3FromNoisyPoints) {
  std::mt19937 rng(1234);
  std::normal_distribution<double> noise(0.0, 0.05);  // metres in dst
  const std::vector<Eigen::Vector3d> src = RandomPoints(200, &rng);
  std::vector<Eigen::Vector3d> dst;
  for (const auto& p : src)
    dst.push_back(kTruth * p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  Sim3d fit;
  double rms = -1.0;
  ASSERT_TRUE(UmeyamaFit(src, dst, /*with_scale=*/true, &fit, &rms));
  EXPECT_NEAR(fit.scale, kTruth.scale, 1e-3);
  EXPECT_LT(fit.rotation.angularDistance(kTruth.rotation), 1e-4);
  EXPECT_LT((fit.translation - kTruth.translation).norm(), 0.05);
  // Residual of isotropic noise with sigma 0.05 per axis: about 0.05 * sqrt(3).
  EXPECT_NEAR(rms, 0.05 * std::sqrt(3.0), 0.015);
  EXPECT_DOUBLE_EQ(rms, RmsResidual(fit, src, dst));
}

TEST(Umeyama, ExactRigidAndThreePoints) {
  const Sim3d rigid_truth(1.0, kTruth.rotation, kTruth.translation);
  const std::vector<Eigen::Vector3d> src = {{0, 0, 0}, {10, 0, 0}, {0, 5, 1}};
  std::vector<Eigen::Vector3d> dst;
  for (const auto& p : src) dst.push_back(rigid_truth * p);
  Sim3d fit;
  double rms = -1.0;
  ASSERT_TRUE(UmeyamaFit(src, dst, /*with_scale=*/false, &fit, &rms));
  EXPECT_EQ(fit.scale, 1.0);
  EXPECT_LT(MaxAbs(fit.ToMatrix4() - rigid_truth.ToMatrix4()), 1e-9);
  EXPECT_LT(rms, 1e-9);
}

TEST(Umeyama, MirroredDataGivesARotationNotAReflection) {
  std::mt19937 rng(5);
  const std::vector<Eigen::Vector3d> src = RandomPoints(20, &rng);
  std::vector<Eigen::Vector3d> dst;
  for (const auto& p : src) dst.emplace_back(p.x(), p.y(), -p.z());
  Sim3d fit;
  ASSERT_TRUE(UmeyamaFit(src, dst, true, &fit));
  EXPECT_NEAR(fit.rotation.toRotationMatrix().determinant(), 1.0, 1e-12);
}

TEST(Umeyama, RejectsDegenerateInput) {
  Sim3d fit(2.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 1, 1));
  const std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(UmeyamaFit(two, two, true, &fit));
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 10; ++i) line.emplace_back(i, 2.0 * i, -i);
  EXPECT_FALSE(UmeyamaFit(line, line, true, &fit));
  const std::vector<Eigen::Vector3d> same(5, Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(UmeyamaFit(same, same, false, &fit));
  std::vector<Eigen::Vector3d> fewer = line;
  fewer.pop_back();
  EXPECT_FALSE(UmeyamaFit(line, fewer, true, &fit));
  std::vector<Eigen::Vector3d> bad = {{0, 0, 0}, {1, 0, 0}, {0, NAN, 0}};
  EXPECT_FALSE(UmeyamaFit(bad, bad, true, &fit));
  EXPECT_EQ(fit.scale, 2.0);  // untouched on failure
}

}  // namespace
}  // namespace orthofuse
