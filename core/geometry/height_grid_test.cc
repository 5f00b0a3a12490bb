#include "core/geometry/height_grid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace orthofuse {
namespace {

// n points spread uniformly over cell (i, j) of a 5 m grid at height z ± noise.
std::vector<Eigen::Vector3d> CellPoints(int i, int j, double z, int n, double noise, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.01, 4.99), e(-noise, noise);
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < n; ++k) points.emplace_back(i * 5.0 + u(rng), j * 5.0 + u(rng), z + e(rng));
  return points;
}

GroundPlane Tilted() {
  GroundPlane plane;
  plane.point_in_enu = Eigen::Vector3d(0, 0, 12);
  plane.normal_in_enu = Eigen::Vector3d(-0.1, 0.05, 1).normalized();
  return plane;
}

TEST(HeightGrid, WithoutPointsItIsThePlane) {
  const HeightGrid grid(Tilted());
  EXPECT_TRUE(grid.empty());
  for (double x : {-300.0, 0.0, 17.3}) {
    for (double y : {-40.0, 2.5, 999.0}) EXPECT_EQ(grid.HeightAt(x, y), Tilted().HeightAt(x, y));
  }
  EXPECT_TRUE(grid.NormalAt(3, 4).isApprox(Tilted().normal_in_enu));
  EXPECT_EQ(grid.version(), 0);
  EXPECT_TRUE(grid.ChangedRegionSince(0).isEmpty());
}

TEST(HeightGrid, MedianIgnoresAMinorityOfBadTriangulations) {
  HeightGrid grid;
  std::vector<Eigen::Vector3d> points = CellPoints(2, 3, 10.0, 20, 0.05, 1);
  for (const Eigen::Vector3d& p : CellPoints(2, 3, 45.0, 8, 5.0, 2)) points.push_back(p);    // far too high
  for (const Eigen::Vector3d& p : CellPoints(2, 3, 60.0, 4, 5.0, 3)) points.push_back(p);    // (trees, noise)
  EXPECT_EQ(grid.AddPoints(points), 32);
  EXPECT_NEAR(grid.HeightAt(12.5, 17.5), 10.0, 0.06) << "at the cell centre";
  double mean = 0;
  for (const Eigen::Vector3d& p : points) mean += p.z() / points.size();
  EXPECT_GT(std::fabs(mean - 10.0), 5.0) << "the test's outliers would pull a mean";
  EXPECT_EQ(grid.num_known_cells(), 1);
  // Non-finite points are ignored.
  const double nan = std::nan("");
  EXPECT_EQ(grid.AddPoints({Eigen::Vector3d(nan, 0, 0), Eigen::Vector3d(0, 0, INFINITY)}), 0);
}

TEST(HeightGrid, ReservoirIsBoundedAndStaysRobust) {
  HeightGrid::Options options;
  options.reservoir_size = 15;
  HeightGrid grid(GroundPlane(), options);
  std::vector<Eigen::Vector3d> points = CellPoints(0, 0, 3.0, 5000, 0.2, 4);
  for (const Eigen::Vector3d& p : CellPoints(0, 0, 60.0, 1000, 1.0, 5)) points.push_back(p);  // 17 % outliers
  grid.AddPoints(points);
  EXPECT_EQ(grid.CellCount(0, 0), 15);
  EXPECT_EQ(grid.num_points(), 6000);
  EXPECT_NEAR(grid.HeightAt(2.5, 2.5), 3.0, 0.25);
}

TEST(HeightGrid, BilinearBetweenCentresIsContinuousAndFillsHoles) {
  HeightGrid::Options options;
  options.fill_radius_cells = 1;
  HeightGrid grid(GroundPlane(), options);
  // A ring of known cells around (1, 1) at heights 4 and 8; (1, 1) itself is empty.
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (i != 1 || j != 1) grid.AddPoints(CellPoints(i, j, i == 0 ? 4.0 : 8.0, 5, 0.0, 10 * i + j));
    }
  }
  EXPECT_EQ(grid.num_known_cells(), 8);
  EXPECT_NEAR(grid.HeightAt(7.5, 7.5), (3 * 4.0 + 5 * 8.0) / 8, 1e-5) << "the hole: mean of its 8 neighbours";
  EXPECT_NEAR(grid.HeightAt(2.5, 2.5), 4.0, 1e-5);
  EXPECT_NEAR(grid.HeightAt(5.0, 2.5), 6.0, 1e-5) << "halfway between centres";
  // Continuous across cell borders and across the edge of the filled ring (towards the plane).
  for (double x : {5.0, 10.0, -5.0, 15.0, 20.0}) {
    EXPECT_NEAR(grid.HeightAt(x - 1e-7, 6.0), grid.HeightAt(x + 1e-7, 6.0), 1e-5) << x;
  }
  EXPECT_EQ(grid.HeightAt(40.0, 40.0), 0.0) << "beyond the fill radius: the plane";
  const Eigen::Vector3d n = grid.NormalAt(5.0, 2.5);  // rising eastwards 4 m over 5 m
  EXPECT_NEAR(n.x(), -0.8 / std::sqrt(1 + 0.64), 0.01);
  EXPECT_NEAR(n.z(), 1 / std::sqrt(1 + 0.64), 0.01);
}

TEST(HeightGrid, VersionAndChangedRegionSayWhereItMoved) {
  HeightGrid grid;
  grid.AddPoints(CellPoints(0, 0, 1.0, 5, 0.0, 1));
  const int64_t v1 = grid.version();
  EXPECT_GT(v1, 0);
  // Far away: only that area is reported.
  grid.AddPoints(CellPoints(40, -10, 7.0, 5, 0.0, 2));
  const int64_t v2 = grid.version();
  EXPECT_GT(v2, v1);
  const Eigen::AlignedBox2d region = grid.ChangedRegionSince(v1);
  EXPECT_TRUE(region.contains(Eigen::Vector2d(202.5, -47.5)));
  EXPECT_FALSE(region.contains(Eigen::Vector2d(2.5, 2.5)));
  EXPECT_TRUE(grid.ChangedRegionSince(0).contains(Eigen::Vector2d(2.5, 2.5)));
  // The same heights again change nothing: no new version.
  grid.AddPoints(CellPoints(40, -10, 7.0, 5, 0.0, 3));
  EXPECT_EQ(grid.version(), v2);
  EXPECT_TRUE(grid.ChangedRegionSince(v2).isEmpty());
  // A snapshot: same surface and history, no reservoirs.
  const HeightGrid snap = grid.Snapshot();
  EXPECT_EQ(snap.version(), v2);
  EXPECT_EQ(snap.HeightAt(201.0, -48.0), grid.HeightAt(201.0, -48.0));
  EXPECT_EQ(snap.CellCount(40, -10), 0);
  EXPECT_GT(grid.CellCount(40, -10), 0);
  EXPECT_NEAR(snap.MaxHeightDifference(HeightGrid(), Eigen::AlignedBox2d(Eigen::Vector2d(195, -55),
                                                                           Eigen::Vector2d(210, -40))), 7.0, 1e-5);
  EXPECT_EQ(snap.MaxHeightDifference(grid, Eigen::AlignedBox2d(Eigen::Vector2d(-50, -50), Eigen::Vector2d(250, 50))), 0.0);
  // Direct cell heights (a DEM) are known cells.
  grid.SetCellHeights({{5, 5, 2.0}, {6, 5, std::nan("")}});
  EXPECT_NEAR(grid.HeightAt(27.5, 27.5), 2.0, 1e-9);
  EXPECT_GT(grid.version(), v2);
}

TEST(HeightGrid, OptionsCheckNamesTheField) {
  std::string why;
  HeightGrid::Options o;
  EXPECT_TRUE(o.Check(&why));
  o.cell_m = 0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(why.rfind("cell_m", 0), 0u) << why;
  o = HeightGrid::Options();
  o.min_points = 40;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(why.rfind("min_points", 0), 0u) << why;
}

}  // namespace
}  // namespace orthofuse
