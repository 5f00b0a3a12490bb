#include "core/slam/photo_georef.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <random>

namespace orthofuse {
namespace {

// A lawnmower survey (5 lanes of 12 photos, 10 m/s, alternate lanes flown back) in an
// arbitrary reconstruction frame, and its fixes: truth + 1 m noise + a GPS lag, with some
// fixes tens of metres off.
struct Survey {
  GeorefInput in;
  Sim3d truth;  // target_from_source
  std::vector<bool> outlier;
};

Survey MakeSurvey(double lag_s, const std::vector<int>& bad, uint32_t seed) {
  Survey s;
  s.truth = Sim3d(4.0, Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, -0.3, 1).normalized())),
                  Eigen::Vector3d(300, -120, 95));
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, 1.0);
  int k = 0;
  for (int lane = 0; lane < 5; ++lane) {
    for (int i = 0; i < 12; ++i, ++k) {
      const double dir = lane % 2 == 0 ? 1 : -1;
      const Eigen::Vector3d enu(40.0 * lane, dir * (20.0 * i - 110), 120.0);
      const Eigen::Vector3d vel(0, dir * 10.0, 0);
      s.in.source.push_back(s.truth.Inverse() * enu);
      // A fix taken lag_s late: the drone was lag_s * v further along.
      Eigen::Vector3d fix = enu + lag_s * vel + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      const bool is_bad = std::find(bad.begin(), bad.end(), k) != bad.end();
      if (is_bad) fix += Eigen::Vector3d(35.0, -20.0, 8.0);
      s.outlier.push_back(is_bad);
      s.in.target.push_back(fix);
      s.in.sigma_m.push_back(1.0);
      s.in.velocity.push_back(vel);
    }
  }
  return s;
}

TEST(PhotoGeoref, RejectsOutlierFixesAndRecoversTheSimilarityAndTheLag) {
  const std::vector<int> bad = {3, 17, 18, 40, 41, 42, 55};
  const Survey s = MakeSurvey(0.8, bad, 5);
  const RobustGeoreference g = FitRobustGeoreference(s.in, RobustGeorefOptions());
  SCOPED_TRACE(g.BriefReport());
  ASSERT_TRUE(g.valid);
  EXPECT_NEAR(g.lag_s, 0.8, 0.1);
  EXPECT_NEAR(g.target_from_source.scale, 4.0, 0.02);
  EXPECT_LT(Eigen::AngleAxisd(g.target_from_source.rotation.inverse() * s.truth.rotation).angle(), 0.01);
  // Every bad fix is out; of the good ones at most one, a genuine >3.5-sigma draw (the gate
  // keeps 99.7 % of 3-D normal noise, so 60 fixes lose one now and then).
  int good_rejected = 0;
  for (size_t i = 0; i < s.outlier.size(); ++i) {
    if (s.outlier[i]) {
      EXPECT_FALSE(g.inlier[i]) << "photo " << i;
      EXPECT_EQ(g.weight[i], 0.0);
    } else if (!g.inlier[i]) {
      ++good_rejected;
      EXPECT_GT(g.residual_m[i].norm(), 3.5) << "photo " << i;
    } else {
      EXPECT_GT(g.weight[i], 0.5);
    }
  }
  EXPECT_LE(good_rejected, 1);
  EXPECT_GE(g.inliers, static_cast<int>(s.outlier.size() - bad.size()) - 1);
  EXPECT_LT(g.inlier_rms_m, 2.5);  // 1 m per axis: ~1.7 m in 3D
  // Without the robust step a plain fit would be pulled metres off by the bad fixes.
  double worst = 0;
  for (size_t i = 0; i < s.outlier.size(); ++i) {
    const Eigen::Vector3d truth_enu = s.truth * s.in.source[i];
    const Eigen::Vector3d est = g.target_from_source * s.in.source[i];
    worst = std::max(worst, (truth_enu - est).norm());
  }
  EXPECT_LT(worst, 1.0);
}

TEST(PhotoGeoref, NoLagAndNoOutliersKeepsEveryFix) {
  const Survey s = MakeSurvey(0.0, {}, 8);
  const RobustGeoreference g = FitRobustGeoreference(s.in, RobustGeorefOptions());
  ASSERT_TRUE(g.valid);
  EXPECT_EQ(g.inliers, static_cast<int>(s.in.source.size()));
  EXPECT_NEAR(g.lag_s, 0.0, 0.1);
}

TEST(PhotoGeoref, CollinearCentresHoldTheRotationAndBadInputIsNoFit) {
  GeorefInput in;
  for (int i = 0; i < 6; ++i) {
    in.source.push_back(Eigen::Vector3d(i, 0, 0));
    in.target.push_back(Eigen::Vector3d(10.0 * i + 5, 0, 50));
    in.sigma_m.push_back(1.0);
    in.velocity.push_back(Eigen::Vector3d::Zero());
  }
  const RobustGeoreference g = FitRobustGeoreference(in, RobustGeorefOptions());
  ASSERT_TRUE(g.valid);
  EXPECT_NE(g.message.find("collinear"), std::string::npos);
  EXPECT_NEAR(g.target_from_source.scale, 10.0, 1e-6);
  EXPECT_LT(g.inlier_rms_m, 1e-6);
  in.sigma_m.pop_back();  // mismatched
  EXPECT_FALSE(FitRobustGeoreference(in, RobustGeorefOptions()).valid);
  RobustGeorefOptions bad;
  bad.inlier_sigmas = 0;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("inlier_sigmas"), std::string::npos);
}

}  // namespace
}  // namespace orthofuse
