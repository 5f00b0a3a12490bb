// BundleAdjustmentOptions::abort: the local-BA abort the SLAM's tracker raises while it waits.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <atomic>

#include "core/slam/bundle_adjuster.h"
#include "core/base/random.h"

namespace orthofuse {
namespace {

// Five nadir keyframes along a line over noisy ground, 300 points seen by all; the first two
// keyframes fixed (gauge), the others and the points perturbed.
BundleAdjustmentProblem PerturbedProblem() {
  BundleAdjustmentProblem ba;
  ba.intrinsics = {600.0, 600.0, 480.0, 270.0};
  Rng rng(11, 2);
  for (int k = 0; k < 5; ++k) {
    const Eigen::Vector3d centre(0.1 * k, 0.0, 0.0);
    Rigid3d cam_from_world(Eigen::Quaterniond::Identity(), -centre);
    ba.keyframes.push_back({k, cam_from_world, k < 2});
  }
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d p(rng.Uniform(-0.6, 1.0), rng.Uniform(-0.4, 0.4),
                            1.0 + rng.Uniform(-0.1, 0.1));
    for (const BaKeyframe& kf : ba.keyframes) {
      Eigen::Vector2d px;
      if (ProjectPinhole(ba.intrinsics, kf.cam_from_world, p, &px)) {
        ba.observations.push_back({kf.id, i, px, 1.0});
      }
    }
    const Eigen::Vector3d noise(rng.Gaussian(0.01), rng.Gaussian(0.01), rng.Gaussian(0.01));
    ba.points.push_back({i, p + noise, false});
  }
  for (int k = 2; k < 5; ++k) {
    ba.keyframes[k].cam_from_world.translation += Eigen::Vector3d(0.01, -0.01, 0.02);
  }
  return ba;
}

TEST(BundleAdjusterAbort, StopsAfterTheMinimumIterationsAndKeepsTheSolution) {
  BundleAdjustmentOptions options;
  std::atomic<bool> abort{true};
  options.abort = &abort;
  options.min_iterations_before_abort = 1;
  BundleAdjustmentProblem aborted = PerturbedProblem();
  ASSERT_EQ(aborted.observations.size(), 1500u);  // every point in front of every camera
  BundleAdjustmentSummary s;
  ASSERT_TRUE(SolveBundleAdjustment(options, &aborted, nullptr, &s, nullptr));
  EXPECT_TRUE(s.aborted);
  EXPECT_TRUE(s.usable);
  EXPECT_LE(s.iterations, 2);  // one step (a rejected one may come first), no second pass
  EXPECT_LT(s.final_rms_px, s.initial_rms_px);
  EXPECT_NE(s.BriefReport().find("aborted"), std::string::npos);

  // Not raised: the same problem runs to convergence.
  abort = false;
  BundleAdjustmentProblem full = PerturbedProblem();
  BundleAdjustmentSummary s_full;
  ASSERT_TRUE(SolveBundleAdjustment(options, &full, nullptr, &s_full, nullptr));
  EXPECT_FALSE(s_full.aborted);
  EXPECT_GT(s_full.iterations, s.iterations);
  EXPECT_LT(s_full.final_rms_px, 1e-3);
  EXPECT_LT(s_full.final_rms_px, s.final_rms_px);
}

TEST(BundleAdjusterAbort, OptionsCheckRejectsNegativeMinimum) {
  BundleAdjustmentOptions options;
  options.min_iterations_before_abort = -1;
  std::string reason;
  EXPECT_FALSE(options.Check(&reason));
  EXPECT_NE(reason.find("min_iterations_before_abort"), std::string::npos);
}

}  // namespace
}  // namespace orthofuse
