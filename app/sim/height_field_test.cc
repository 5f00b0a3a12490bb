#include "app/sim/height_field.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/base/random.h"

namespace orthofuse {
namespace {

// The first crossing of the ray with the surface by brute force: 2 cm steps, then bisection.
bool BruteForceHit(const HeightField& hf, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                   double* t_hit) {
  const double step = 0.02 / d.norm();
  double prev = 0;
  for (double t = 0; t <= t_max; t += step) {
    const Eigen::Vector3d p = o + t * d;
    if (p.z() - hf.HeightAt(p.x(), p.y()) <= 0) {
      double a = prev, b = t;
      for (int i = 0; i < 40; ++i) {
        const double m = 0.5 * (a + b);
        const Eigen::Vector3d q = o + m * d;
        (q.z() - hf.HeightAt(q.x(), q.y()) > 0 ? a : b) = m;
      }
      *t_hit = b;
      return true;
    }
    prev = t;
  }
  return false;
}

TEST(HeightField, BilinearHeightsGradientAndSlopeBound) {
  cv::Mat h = (cv::Mat_<float>(2, 3) << 0, 1, 3, 2, 2, 2);
  const HeightField hf(h, Eigen::Vector2d(10, 20), 2.0);
  EXPECT_DOUBLE_EQ(hf.HeightAt(10, 20), 0);
  EXPECT_DOUBLE_EQ(hf.HeightAt(12, 20), 1);
  EXPECT_DOUBLE_EQ(hf.HeightAt(11, 21), 1.25);  // mean of 0, 1, 2, 2
  EXPECT_DOUBLE_EQ(hf.HeightAt(-100, 20), 0);   // clamped outside
  EXPECT_NEAR(hf.GradientAt(11, 20).x(), 0.5, 1e-12);
  EXPECT_NEAR(hf.GradientAt(11, 20).y(), 0.75, 1e-12);  // (0.5·2 + 0.5·1) / 2
  EXPECT_DOUBLE_EQ(hf.min_height_m(), 0);
  EXPECT_DOUBLE_EQ(hf.max_height_m(), 3);
  EXPECT_EQ(hf.max_m(), Eigen::Vector2d(14, 22));
  // Per cell the largest x- and y-differences, (1, 2) and (2, 1), over 2 m.
  EXPECT_NEAR(hf.max_slope(), std::sqrt(5.0) / 2, 1e-12);
}

TEST(HeightField, HillsAreDeterministicZeroAtTheOriginAndWithinTheAmplitude) {
  HillsOptions o;
  o.amplitude_m = 20;
  o.wavelength_m = 150;
  o.seed = 7;
  std::string why;
  ASSERT_TRUE(o.Check(&why)) << why;
  const HeightField a = MakeProceduralHills(o, {-300, -200}, {300, 200});
  const HeightField b = MakeProceduralHills(o, {-100, -100}, {400, 100});  // other extent
  EXPECT_NEAR(a.HeightAt(0, 0), 0, 1e-6);
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(50.5, 20.25), Eigen::Vector2d(-80, 90), Eigen::Vector2d(250, -10)}) {
    if (p.x() < -100 || p.y() > 100) continue;
    EXPECT_NEAR(a.HeightAt(p.x(), p.y()), b.HeightAt(p.x(), p.y()), 1e-4) << p.transpose();
  }
  EXPECT_GT(a.max_height_m() - a.min_height_m(), 10);  // real relief
  EXPECT_LT(a.max_height_m() - a.min_height_m(), 80);  // within ±20 m plus the shift
  o.seed = 8;
  const HeightField c = MakeProceduralHills(o, {-300, -200}, {300, 200});
  EXPECT_GT(std::abs(c.HeightAt(120, 60) - a.HeightAt(120, 60)), 1e-3);
  // The Lipschitz bound holds: numerical slopes never exceed it.
  Rng rng(3);
  for (int i = 0; i < 2000; ++i) {
    const double x = rng.Uniform(-290, 290), y = rng.Uniform(-190, 190);
    EXPECT_LE(a.GradientAt(x, y).norm(), a.max_slope() + 1e-9);
  }
  o.spacing_m = 100;
  EXPECT_FALSE(o.Check(&why));
}

// The sphere tracer finds the nearest crossing (not a farther one behind a hill) for random
// rays, steep and grazing, to within a millimetre of a brute-force march.
TEST(HeightField, IntersectFindsTheNearestSurfaceLikeBruteForce) {
  HillsOptions o;
  o.amplitude_m = 25;
  o.wavelength_m = 80;
  const HeightField hf = MakeProceduralHills(o, {-200, -200}, {200, 200});
  Rng rng(5);
  int hits = 0, occluded = 0;
  for (int i = 0; i < 1200; ++i) {
    const Eigen::Vector3d origin(rng.Uniform(-100, 100), rng.Uniform(-100, 100),
                                 hf.max_height_m() + (i % 2 ? rng.Uniform(20, 60) : rng.Uniform(1, 10)));
    const double azimuth = rng.Uniform(0, 2 * M_PI), elevation = i % 2 ? rng.Uniform(-1.5, -0.2) : rng.Uniform(-0.4, -0.08);
    const Eigen::Vector3d d(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                            std::sin(elevation));
    double t = 0, t_bf = 0;
    const bool found = hf.Intersect(origin, 3.0 * d, &t);  // a non-unit direction on purpose
    const bool found_bf = BruteForceHit(hf, origin, d, 600, &t_bf);
    const Eigen::Vector3d p = origin + 3.0 * t * d;
    if (found_bf && ((origin + t_bf * d).head<2>().cwiseAbs().maxCoeff() < 199)) {
      ASSERT_TRUE(found) << "ray " << i << " elevation " << elevation << " brute-force hit at "
                         << (origin + t_bf * d).transpose() << " t " << t_bf;
      EXPECT_NEAR(3.0 * t, t_bf, 2e-3) << "ray " << i;
      EXPECT_NEAR(p.z(), hf.HeightAt(p.x(), p.y()), 1e-3);
      ++hits;
      // Does the ray go on to come out and cross the surface again (behind a hill)?
      bool above = false;
      for (double s = t_bf + 0.05; s < 600; s += 0.1) {
        const Eigen::Vector3d q = origin + s * d;
        if (q.z() < hf.min_height_m() || q.head<2>().cwiseAbs().maxCoeff() > 199) break;
        const bool now_above = q.z() > hf.HeightAt(q.x(), q.y());
        if (above && !now_above) {
          ++occluded;
          break;
        }
        above = above || now_above;
      }
    }
  }
  EXPECT_GT(hits, 800);
  EXPECT_GT(occluded, 20) << "the rays must exercise occlusion";
  // A ray that starts below the surface or points up misses.
  double t = 0;
  EXPECT_FALSE(hf.Intersect(Eigen::Vector3d(0, 0, 100), Eigen::Vector3d(0.1, 0, 1), &t));
  EXPECT_FALSE(hf.Intersect(Eigen::Vector3d(0, 0, -100), Eigen::Vector3d(0, 0, -1), &t));
}

}  // namespace
}  // namespace orthofuse
