#include "core/slam/internal/bundle_adjuster_cost.h"

#include <ceres/autodiff_cost_function.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/base/random.h"

namespace orthofuse {
namespace {

using ba_internal::ReprojectionCostFunction;
using ba_internal::ReprojectionResidual;
using AutoDiffReprojection = ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 4, 3, 3>;

PinholeIntrinsics Intrinsics() { return {610.0, 615.0, 480.0, 270.0}; }

// Residuals and the three Jacobians (row-major, as Ceres lays them out).
struct Evaluation {
  bool ok = false;
  Eigen::Vector2d r;
  Eigen::Matrix<double, 2, 4, Eigen::RowMajor> jq;
  Eigen::Matrix<double, 2, 3, Eigen::RowMajor> jt, jp;
};

Evaluation Evaluate(const ceres::CostFunction& f, const double* q, const double* t,
                    const double* p) {
  Evaluation e;
  const double* parameters[3] = {q, t, p};
  double* jacobians[3] = {e.jq.data(), e.jt.data(), e.jp.data()};
  e.ok = f.Evaluate(parameters, e.r.data(), jacobians);
  return e;
}

void ExpectSame(const Evaluation& analytic, const Evaluation& autodiff) {
  ASSERT_TRUE(analytic.ok);
  ASSERT_TRUE(autodiff.ok);
  // Both evaluate the same formula; only the order of floating-point operations differs.
  const double scale = 1.0 + autodiff.jq.cwiseAbs().maxCoeff() + autodiff.jp.cwiseAbs().maxCoeff();
  EXPECT_LT((analytic.r - autodiff.r).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + autodiff.r.norm()));
  EXPECT_LT((analytic.jq - autodiff.jq).cwiseAbs().maxCoeff(), 1e-10 * scale);
  EXPECT_LT((analytic.jt - autodiff.jt).cwiseAbs().maxCoeff(), 1e-10 * scale);
  EXPECT_LT((analytic.jp - autodiff.jp).cwiseAbs().maxCoeff(), 1e-10 * scale);
}

TEST(ReprojectionCostFunction, MatchesAutodiffOnRandomPosesAndPoints) {
  Rng rng(7, 1);
  for (int i = 0; i < 500; ++i) {
    // A camera looking down from ~1 (the SLAM's scale: median depth 1) with any rotation
    // about the optical axis and a tilt of up to ~30 degrees.
    const Eigen::Vector3d axis(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5), rng.Uniform(-1, 1));
    const Eigen::Quaterniond q(Eigen::AngleAxisd(rng.Uniform(-3.0, 3.0), axis.normalized()));
    const Eigen::Vector3d t(rng.Uniform(-2, 2), rng.Uniform(-2, 2), rng.Uniform(-2, 2));
    const Eigen::Vector3d p_in_cam(rng.Uniform(-0.8, 0.8), rng.Uniform(-0.5, 0.5),
                                   rng.Uniform(0.3, 3.0));
    const Eigen::Vector3d p = q.inverse() * (p_in_cam - t);
    const Eigen::Vector2d pixel(rng.Uniform(0, 960), rng.Uniform(0, 540));
    ReprojectionResidual residual(Intrinsics(), pixel, rng.Uniform(1.0, 4.3), i);
    const ReprojectionCostFunction analytic(&residual);
    const AutoDiffReprojection autodiff(&residual, ceres::DO_NOT_TAKE_OWNERSHIP);
    ExpectSame(Evaluate(analytic, q.coeffs().data(), t.data(), p.data()),
               Evaluate(autodiff, q.coeffs().data(), t.data(), p.data()));
  }
}

TEST(ReprojectionCostFunction, MatchesAutodiffOffTheUnitQuaternion) {
  // Ceres evaluates at unit quaternions, but the ambient Jacobian is taken in all four
  // directions: the formula must be differentiated as written, not as a rotation.
  const Eigen::Vector4d q(0.1, -0.3, 0.2, 1.1);  // x y z w, norm ~1.2
  const Eigen::Vector3d t(0.2, -0.1, 1.5), p(0.3, 0.4, 0.2);
  ReprojectionResidual residual(Intrinsics(), Eigen::Vector2d(500, 300), 1.2, 0);
  const ReprojectionCostFunction analytic(&residual);
  const AutoDiffReprojection autodiff(&residual, ceres::DO_NOT_TAKE_OWNERSHIP);
  ExpectSame(Evaluate(analytic, q.data(), t.data(), p.data()),
             Evaluate(autodiff, q.data(), t.data(), p.data()));
}

TEST(ReprojectionCostFunction, ResidualIsThePixelErrorInSigmas) {
  const Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  const Eigen::Vector3d t(0, 0, 0), p(0.1, -0.2, 2.0);
  // Projects to (610 * 0.05 + 480, 615 * -0.1 + 270) = (510.5, 208.5).
  ReprojectionResidual residual(Intrinsics(), Eigen::Vector2d(508.5, 209.5), 2.0, 0);
  const Evaluation e = Evaluate(ReprojectionCostFunction(&residual), q.coeffs().data(), t.data(),
                                p.data());
  ASSERT_TRUE(e.ok);
  EXPECT_NEAR(e.r.x(), 1.0, 1e-12);
  EXPECT_NEAR(e.r.y(), -0.5, 1e-12);
}

TEST(ReprojectionCostFunction, InactiveIsZeroAndBehindTheCameraFails) {
  const Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  const Eigen::Vector3d t(0, 0, 0), front(0.1, 0.1, 1.0), behind(0.1, 0.1, -1.0);
  ReprojectionResidual residual(Intrinsics(), Eigen::Vector2d(100, 100), 1.0, 0);
  const ReprojectionCostFunction cost(&residual);
  EXPECT_FALSE(Evaluate(cost, q.coeffs().data(), t.data(), behind.data()).ok);
  residual.active = false;  // read at every evaluation
  const Evaluation e = Evaluate(cost, q.coeffs().data(), t.data(), front.data());
  ASSERT_TRUE(e.ok);
  EXPECT_EQ(e.r.norm(), 0.0);
  EXPECT_EQ(e.jq.norm() + e.jt.norm() + e.jp.norm(), 0.0);
}

}  // namespace
}  // namespace orthofuse
