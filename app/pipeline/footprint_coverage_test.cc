#include "app/pipeline/footprint_coverage.h"

#include <gtest/gtest.h>

namespace orthofuse {
namespace {

std::vector<cv::Point2f> Rect(float x0, float y0, float x1, float y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

TEST(FootprintCoverage, FractionOfAFootprintInsideTheUnion) {
  FootprintCoverage c(1.0);
  EXPECT_EQ(c.CoveredFraction(Rect(0, 0, 100, 50)), 0.0);
  c.Add(Rect(0, 0, 100, 50));
  EXPECT_NEAR(c.CoveredFraction(Rect(0, 0, 100, 50)), 1.0, 1e-12);
  // Moved 20 m along: 80 % inside.
  EXPECT_NEAR(c.CoveredFraction(Rect(20, 0, 120, 50)), 0.8, 1e-12);
  // The union counts, not the best single footprint: two halves cover it all.
  c.Add(Rect(100, 0, 200, 50));
  EXPECT_NEAR(c.CoveredFraction(Rect(50, 0, 150, 50)), 1.0, 1e-12);
  // Negative coordinates and block borders (64 cells) work the same.
  FootprintCoverage n(1.0);
  n.Add(Rect(-130, -70, -30, -20));
  EXPECT_NEAR(n.CoveredFraction(Rect(-130, -70, -30, -20)), 1.0, 1e-12);
  EXPECT_NEAR(n.CoveredFraction(Rect(-80, -70, 20, -20)), 0.5, 1e-12);
}

TEST(FootprintCoverage, RotatedQuadsAnyVertexOrder) {
  FootprintCoverage c(0.5);
  // A diamond (square rotated 45 degrees), half-diagonal 20 m: area 800 m2.
  const std::vector<cv::Point2f> diamond = {{0, -20}, {20, 0}, {0, 20}, {-20, 0}};
  std::vector<cv::Point2f> reversed(diamond.rbegin(), diamond.rend());
  c.Add(reversed);
  EXPECT_NEAR(c.CoveredFraction(diamond), 1.0, 1e-12);
  // The axis-aligned square inscribed in it: all covered; the one around it: half.
  EXPECT_NEAR(c.CoveredFraction(Rect(-10, -10, 10, 10)), 1.0, 1e-12);
  EXPECT_NEAR(c.CoveredFraction(Rect(-20, -20, 20, 20)), 0.5, 0.02);
  // Degenerate input is no footprint.
  EXPECT_EQ(c.CoveredFraction({{0, 0}, {1, 1}}), 0.0);
  c.Add({});
  EXPECT_THROW(FootprintCoverage(0.0), std::invalid_argument);
}

}  // namespace
}  // namespace orthofuse
