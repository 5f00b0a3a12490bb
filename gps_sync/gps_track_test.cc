#include "gps_sync/gps_track.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace orthofuse {
namespace {

const Geodetic kOrigin{27.082665, 112.780393, 60.0};

Eigen::Vector3d Quadratic(double t) {
  return Eigen::Vector3d(1.0 + 2.0 * t - 0.3 * t * t, -4.0 + 0.5 * t * t, 100.0 - t);
}
Eigen::Vector3d QuadraticVelocity(double t) {
  return Eigen::Vector3d(2.0 - 0.6 * t, t, -1.0);
}

// Irregular times: 0, 0.2, 0.5, 0.6, 1.0, ...
std::vector<double> IrregularTimes(int n) {
  std::vector<double> t;
  double x = 0.0;
  for (int i = 0; i < n; ++i) {
    t.push_back(x);
    x += 0.1 + 0.15 * ((i * 7) % 4);
  }
  return t;
}

TEST(HermiteTrack, ExactOnAQuadraticWithIrregularSamples) {
  const std::vector<double> times = IrregularTimes(30);
  std::vector<Eigen::Vector3d> points;
  for (double t : times) points.push_back(Quadratic(t));
  const HermiteTrack track(times, points, 3.0);
  // Interior segments (three-point tangents are exact for a quadratic); the end segments
  // use one-sided tangents, so stay one sample away from them.
  for (double t = times[1]; t <= times[times.size() - 2]; t += 0.037) {
    Eigen::Vector3d p, v;
    ASSERT_TRUE(track.Evaluate(t, &p, &v)) << t;
    EXPECT_LT((p - Quadratic(t)).norm(), 1e-9) << t;
    EXPECT_LT((v - QuadraticVelocity(t)).norm(), 1e-9) << t;
  }
  EXPECT_FALSE(track.Evaluate(-0.01, nullptr));
  EXPECT_FALSE(track.Evaluate(times.back() + 0.01, nullptr));
  EXPECT_TRUE(track.Evaluate(times.back(), nullptr));
}

TEST(HermiteTrack, JetDerivativeIsTheVelocity) {
  const std::vector<double> times = IrregularTimes(20);
  std::vector<Eigen::Vector3d> points;
  for (double t : times) points.push_back(Quadratic(t) + Eigen::Vector3d(std::sin(5 * t), 0, 0));
  const HermiteTrack track(times, points, 3.0);
  using Jet = ceres::Jet<double, 1>;
  for (double t = 0.05; t < times.back(); t += 0.13) {
    Jet p[3];
    ASSERT_TRUE(track.Evaluate(Jet(t, 0), p));
    Eigen::Vector3d pd, v;
    ASSERT_TRUE(track.Evaluate(t, &pd, &v));
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(p[k].a, pd[k], 1e-12);
      EXPECT_NEAR(p[k].v[0], v[k], 1e-9);
    }
    // And the velocity matches a central difference of the positions.
    Eigen::Vector3d a, b;
    if (track.Evaluate(t - 1e-6, &a) && track.Evaluate(t + 1e-6, &b)) {
      EXPECT_LT(((b - a) / 2e-6 - v).norm(), 1e-4);
    }
  }
}

TEST(HermiteTrack, GapsHaveNoValueButSamplesDo) {
  const std::vector<double> times = {0.0, 1.0, 2.0, 10.0, 11.0, 20.0};
  std::vector<Eigen::Vector3d> points;
  for (double t : times) points.push_back(Eigen::Vector3d(t, 0, 0));
  const HermiteTrack track(times, points, 3.0);
  Eigen::Vector3d p;
  EXPECT_TRUE(track.Evaluate(1.5, &p));
  EXPECT_NEAR(p.x(), 1.5, 1e-12);
  EXPECT_FALSE(track.Evaluate(5.0, &p));   // 8 s gap
  EXPECT_TRUE(track.Evaluate(10.5, &p));
  EXPECT_FALSE(track.Evaluate(15.0, &p));  // 9 s gap
  ASSERT_TRUE(track.Evaluate(20.0, &p));   // isolated sample: its own value
  EXPECT_EQ(p.x(), 20.0);
  EXPECT_THROW(HermiteTrack({0.0, 0.0}, {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()}, 1.0),
               std::invalid_argument);
  EXPECT_FALSE(HermiteTrack().Evaluate(0.0, &p));
}

std::vector<GpsFix> FixesAlongEast(const LocalEnu& enu, int n, double rate_hz) {
  std::vector<GpsFix> fixes;
  for (int i = 0; i < n; ++i) {
    const double t = i / rate_hz;
    const Geodetic g = enu.Reverse(Eigen::Vector3d(10.0 * t, 0.0, 50.0));
    GpsFix f;
    f.t_g_ns = SecondsToNs(1000.0 + t);
    f.lat_deg = g.lat_deg;
    f.lon_deg = g.lon_deg;
    f.alt_m = g.alt_m;
    f.source_line = i + 2;
    fixes.push_back(f);
  }
  return fixes;
}

TEST(GpsTrack, InterpolatesInEnuWithVelocityAndCovariance) {
  const LocalEnu enu(kOrigin);
  std::vector<GpsFix> fixes = FixesAlongEast(enu, 50, 5.0);
  fixes[10].hacc_m = 0.5;
  fixes[10].vacc_m = 1.0;
  const GpsTrack track(fixes, enu, GpsTrackOptions());
  EXPECT_EQ(track.vertical(), VerticalSource::kAbsolute);
  ASSERT_EQ(track.samples().size(), 50u);
  Eigen::Vector3d p, v;
  ASSERT_TRUE(track.PositionAt(SecondsToNs(1001.3), &p, &v));
  EXPECT_LT((p - Eigen::Vector3d(13.0, 0.0, 50.0)).norm(), 1e-6);
  EXPECT_LT((v - Eigen::Vector3d(10.0, 0.0, 0.0)).norm(), 1e-6);
  Eigen::Matrix3d c;
  ASSERT_TRUE(track.CovarianceAt(SecondsToNs(1001.3), &c));
  EXPECT_NEAR(c(0, 0), 4.0, 1e-9);   // default 2 m
  EXPECT_NEAR(c(2, 2), 16.0, 1e-9);  // default 4 m
  ASSERT_TRUE(track.CovarianceAt(SecondsToNs(1002.0), &c));  // fix 10: its own accuracy
  EXPECT_NEAR(c(0, 0), 0.25, 1e-9);
  EXPECT_NEAR(c(2, 2), 1.0, 1e-9);
  ASSERT_TRUE(track.CovarianceAt(SecondsToNs(1002.1), &c));  // halfway to the next
  EXPECT_NEAR(c(0, 0), 0.5 * (0.25 + 4.0), 1e-9);
  EXPECT_FALSE(track.PositionAt(SecondsToNs(999.0), &p));  // before the log
  EXPECT_FALSE(track.InOutage(SecondsToNs(999.0)));
}

TEST(GpsTrack, OutagesAndUnusableFixes) {
  const LocalEnu enu(kOrigin);
  std::vector<GpsFix> fixes = FixesAlongEast(enu, 100, 1.0);
  fixes.erase(fixes.begin() + 30, fixes.begin() + 90);  // 61 s without fixes
  GpsTrack track(fixes, enu, GpsTrackOptions());
  ASSERT_EQ(track.Outages().size(), 1u);
  EXPECT_EQ(track.Outages()[0].first, SecondsToNs(1029.0));
  EXPECT_EQ(track.Outages()[0].second, SecondsToNs(1090.0));
  EXPECT_TRUE(track.InOutage(SecondsToNs(1050.0)));
  EXPECT_FALSE(track.PositionAt(SecondsToNs(1050.0), nullptr));
  EXPECT_TRUE(track.PositionAt(SecondsToNs(1010.5), nullptr));
  // Two consecutive fixes unusable: 3 s between usable ones is still within max_gap_s, 4 s not.
  std::vector<bool> usable(track.samples().size(), true);
  usable[5] = usable[6] = false;
  track.SetUsable(usable);
  EXPECT_TRUE(track.PositionAt(SecondsToNs(1005.5), nullptr));
  usable[7] = false;
  track.SetUsable(usable);
  EXPECT_FALSE(track.PositionAt(SecondsToNs(1005.5), nullptr));
  EXPECT_FALSE(track.usable(7));
  EXPECT_EQ(track.Outages().size(), 2u);
}

TEST(GpsTrack, HeightSources) {
  const LocalEnu enu(kOrigin);
  std::vector<GpsFix> fixes = FixesAlongEast(enu, 10, 1.0);
  fixes[3].alt_m = std::nan("");  // one fix without height: no vertical information
  {
    const GpsTrack track(fixes, enu, GpsTrackOptions());
    EXPECT_EQ(track.vertical(), VerticalSource::kAbsolute);
    EXPECT_FALSE(track.samples()[3].has_vertical);
    EXPECT_EQ(track.samples()[3].sigma_m.z(), GpsTrack::kNoVerticalSigmaM);
    EXPECT_TRUE(track.samples()[4].has_vertical);
  }
  for (GpsFix& f : fixes) {
    f.alt_m = std::nan("");
    f.rel_alt_m = 25.0;
  }
  {
    const GpsTrack track(fixes, enu, GpsTrackOptions());
    EXPECT_EQ(track.vertical(), VerticalSource::kRelative);
    EXPECT_NEAR(track.samples()[0].p_in_enu.z(), 25.0, 1e-3);
  }
  for (GpsFix& f : fixes) f.rel_alt_m.reset();
  fixes[2].lat_deg = std::nan("");
  const GpsTrack track(fixes, enu, GpsTrackOptions());
  EXPECT_EQ(track.vertical(), VerticalSource::kNone);
  EXPECT_EQ(track.num_dropped(), 1);
  EXPECT_EQ(track.samples().size(), 9u);
  EXPECT_STREQ(ToString(track.vertical()), "none");
}

TEST(GpsTrackOptions, Check) {
  GpsTrackOptions o;
  std::string reason;
  EXPECT_TRUE(o.Check(&reason));
  o.max_gap_s = 0.0;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("max_gap_s:", 0), 0u);
  EXPECT_THROW(GpsTrack({}, LocalEnu(kOrigin), o), std::invalid_argument);
}

}  // namespace
}  // namespace orthofuse
