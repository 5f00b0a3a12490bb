#include "core/geometry/ground_plane.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/base/random.h"

namespace orthofuse {
namespace {

// Points on a plane tilted 3 degrees, 2 cm noise, plus 30 % outliers up to 40 m above
// (trees, roofs, bad triangulations): the fit finds the ground, not the clutter.
TEST(GroundPlaneFit, RecoversATiltedPlaneThroughOutliers) {
  Rng rng(11);
  const Eigen::Vector3d normal = Eigen::Vector3d(std::sin(3 * M_PI / 180), 0, std::cos(3 * M_PI / 180));
  const Eigen::Vector3d origin(10, -5, 42);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 1000; ++i) {
    const double x = rng.Uniform(-200, 200), y = rng.Uniform(-200, 200);
    const double z = origin.z() - (normal.x() * (x - origin.x()) + normal.y() * (y - origin.y())) / normal.z();
    points.emplace_back(x, y, z + rng.Gaussian(0.02) + (i % 10 < 3 ? rng.Uniform(1, 40) : 0.0));
  }
  GroundPlane plane;
  PlaneFitSummary summary;
  ASSERT_TRUE(FitGroundPlane(points, PlaneFitOptions(), &plane, &summary)) << summary.BriefReport();
  EXPECT_LT(std::acos(std::min(1.0, plane.normal_in_enu.dot(normal))) * 180 / M_PI, 0.05);
  EXPECT_NEAR(plane.HeightAt(10, -5), 42.0, 0.01);
  EXPECT_NEAR(summary.num_inliers, 700, 10);
  EXPECT_NEAR(summary.rms_m, 0.02, 0.005);
  // Deterministic.
  GroundPlane again;
  FitGroundPlane(points, PlaneFitOptions(), &again);
  EXPECT_EQ(again.normal_in_enu, plane.normal_in_enu);
}

TEST(GroundPlaneFit, RefusesDegenerateInput) {
  GroundPlane plane;
  EXPECT_FALSE(FitGroundPlane({}, PlaneFitOptions(), &plane));
  EXPECT_FALSE(FitGroundPlane({{0, 0, 0}, {1, 0, 0}}, PlaneFitOptions(), &plane));
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 50; ++i) line.emplace_back(i, 2 * i, 0.5 * i);
  EXPECT_FALSE(FitGroundPlane(line, PlaneFitOptions(), &plane));
  std::string why;
  PlaneFitOptions bad;
  bad.confidence = 1.0;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_EQ(why, "confidence: must be in (0, 1)");
}

TEST(GroundPlane, FromNpuPoseAndHeight) {
  const Rigid3d pose(Eigen::Quaterniond(0.999914, -0.003595, 0.012647, -0.000045).normalized(),
                     Eigen::Vector3d(-17.449168, -13.788961, -25.491535));
  const GroundPlane plane = GroundPlane::FromPose(pose);
  EXPECT_NEAR(plane.normal_in_enu.norm(), 1.0, 1e-12);
  EXPECT_GT(plane.normal_in_enu.z(), 0.999);
  EXPECT_NEAR(plane.HeightAt(-17.449168, -13.788961), -25.491535, 1e-9);
  // Tilt of ~1.5 degrees: 100 m east the plane is ~2.5 m off level.
  EXPECT_NEAR(std::fabs(plane.HeightAt(82.55, -13.79) - plane.HeightAt(-17.45, -13.79)), 2.53, 0.1);
}

TEST(GroundPlane, IntersectsRaysGoingDownOnly) {
  GroundPlane plane;
  plane.point_in_enu = Eigen::Vector3d(0, 0, 10);
  Eigen::Vector3d p;
  ASSERT_TRUE(plane.Intersect(Eigen::Vector3d(5, 5, 110), Eigen::Vector3d(1, 0, -1), &p));
  EXPECT_TRUE(p.isApprox(Eigen::Vector3d(105, 5, 10)));
  EXPECT_FALSE(plane.Intersect(Eigen::Vector3d(5, 5, 110), Eigen::Vector3d(1, 0, 0), &p));   // level
  EXPECT_FALSE(plane.Intersect(Eigen::Vector3d(5, 5, 110), Eigen::Vector3d(0, 0, 1), &p));   // up
  EXPECT_FALSE(plane.Intersect(Eigen::Vector3d(5, 5, -10), Eigen::Vector3d(0, 0, -1), &p));  // below it
}

}  // namespace
}  // namespace orthofuse
