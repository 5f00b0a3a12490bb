#include "core/geometry/flight_path.h"

#include <gtest/gtest.h>

#include <cmath>

namespace orthofuse {
namespace {

TEST(LawnmowerCorners, LanesAlternateToTheChosenSide) {
  LawnmowerPattern p;
  p.start = Eigen::Vector2d(10, 20);
  p.heading_deg = 90;  // east
  p.lane_length_m = 400;
  p.lane_spacing_m = 60;
  p.lanes = 3;
  p.side = -1;  // lanes to the left of east: northwards
  const auto c = LawnmowerCorners(p);
  ASSERT_EQ(c.size(), 6u);
  EXPECT_NEAR((c[0] - Eigen::Vector2d(10, 20)).norm(), 0, 1e-9);
  EXPECT_NEAR((c[1] - Eigen::Vector2d(410, 20)).norm(), 0, 1e-9);
  EXPECT_NEAR((c[2] - Eigen::Vector2d(410, 80)).norm(), 0, 1e-9);  // back westwards
  EXPECT_NEAR((c[3] - Eigen::Vector2d(10, 80)).norm(), 0, 1e-9);
  EXPECT_NEAR((c[4] - Eigen::Vector2d(10, 140)).norm(), 0, 1e-9);
  p.side = +1;
  EXPECT_NEAR(LawnmowerCorners(p)[2].y(), 20 - 60, 1e-9);  // right of east: southwards
}

TEST(GroundTrack, LawnmowerTurnsOnSemicircles) {
  LawnmowerPattern p;
  p.heading_deg = 0;  // north
  p.lane_length_m = 200;
  p.lane_spacing_m = 40;
  p.lanes = 2;
  const GroundTrack track(LawnmowerCorners(p), p.lane_spacing_m / 2);
  // Two straights shortened by the radius at the turn, one semicircle of radius 20.
  EXPECT_NEAR(track.length_m(), 2 * (200 - 20) + M_PI * 20, 1e-6);
  double heading = 0;
  EXPECT_NEAR((track.PositionAt(50, &heading) - Eigen::Vector2d(0, 50)).norm(), 0, 1e-9);
  EXPECT_NEAR(heading, 0, 1e-9);
  const Eigen::Vector2d top = track.PositionAt(180 + M_PI * 10, &heading);  // half way round
  EXPECT_NEAR((top - Eigen::Vector2d(20, 200)).norm(), 0, 1e-6);
  EXPECT_NEAR(heading, 90, 1e-6);
  track.PositionAt(track.length_m() - 1, &heading);
  EXPECT_NEAR(std::abs(heading), 180, 1e-6);  // flying back south
  // Beyond the ends the track goes on straight.
  EXPECT_NEAR((track.ExtrapolatedAt(-30) - Eigen::Vector2d(0, -30)).norm(), 0, 1e-9);
  EXPECT_NEAR((track.ExtrapolatedAt(track.length_m() + 10) - Eigen::Vector2d(40, -10)).norm(), 0, 1e-6);
  EXPECT_NEAR((track.PositionAt(-30) - Eigen::Vector2d(0, 0)).norm(), 0, 1e-9);  // clamped
}

}  // namespace
}  // namespace orthofuse
