#include "gps_sync/time_sync.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "core/base/random.h"
#include "gps_sync/sync_json.h"
#include "gps_sync/time_sync_testing.h"

namespace orthofuse {
namespace {

using namespace sync_testing;  // NOLINT: the simulated flights

TEST(TimeSyncOptions, CheckNamesTheField) {
  TimeSyncOptions o;
  std::string reason;
  EXPECT_TRUE(o.Check(&reason)) << reason;
  o.coarse_step_s = 0.0;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("coarse_step_s:", 0), 0u) << reason;
  o = TimeSyncOptions();
  o.min_keyframes = 2;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("min_keyframes:", 0), 0u) << reason;
  o = TimeSyncOptions();
  o.known_t_vg_s = std::nan("");
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("known_t_vg_s:", 0), 0u) << reason;
  o = TimeSyncOptions();
  o.full_search_every = 0;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("full_search_every:", 0), 0u) << reason;
  o = TimeSyncOptions();
  o.default_vacc_m = -1;
  EXPECT_THROW(TimeSync({}, LocalEnu(kOrigin), o), std::invalid_argument);
}

TEST(TimeSync, RecoversOffsetsOnLawnmower) {
  const double offsets[] = {-5.0, -1.3, 0.0, 2.7, 5.0};
  for (size_t k = 0; k < 5; ++k) {
    const Scenario sc = LawnmowerScenario(offsets[k], 10 + k);
    const SimData d = Simulate(sc);
    TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
    RunBatch(&sync, d);
    const Georeference& g = sync.published();
    char name[64];
    std::snprintf(name, sizeof(name), "lawnmower t_vg %+.1f s", offsets[k]);
    Report(name, sync, sc);
    ASSERT_TRUE(g.valid) << g.status;
    EXPECT_TRUE(g.t_vg_observable);
    EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 0.020);
    // The reported sigma is plausible: a few ms, and the error within 4 sigma.
    EXPECT_GT(g.t_vg_sigma_s, 0.0005);
    EXPECT_LT(g.t_vg_sigma_s, 0.020);
    EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 4.0 * g.t_vg_sigma_s + 0.002);
    EXPECT_LE(GeorefRms(sync, sc), 0.5);
    EXPECT_NEAR(g.enu_from_local.at(0).scale, 50.0, 0.1);
    EXPECT_EQ(g.vertical, "absolute");
    EXPECT_LE(g.fixes_rejected, 5);
    EXPECT_GT(g.keyframes_used, static_cast<int>(d.keyframes.size()) - 5);
  }
}

// Tilt of a fitted map's Sim3 against the truth, deg (the angle its error rotation moves
// the vertical by).
double TiltErrorDeg(const TimeSync& sync) {
  const Eigen::Quaterniond err =
      sync.published().enu_from_local.at(0).rotation * TrueEnuFromLocal(0).rotation.inverse();
  return std::acos(std::clamp((err * Eigen::Vector3d::UnitZ()).z(), -1.0, 1.0)) * 180.0 / M_PI;
}

// Keyframe viewing directions in the SLAM frame: straight down turned by `tilt_north_deg`
// toward north, with 1 deg of independent jitter per axis.
void AddAxes(SimData* d, double tilt_north_deg, uint64_t seed) {
  Rng rng(seed, 7);
  const double j = M_PI / 180.0, t = tilt_north_deg * M_PI / 180.0;
  for (SyncKeyframe& kf : d->keyframes) {
    const Eigen::Vector3d enu(rng.Gaussian(j), std::sin(t) + rng.Gaussian(j), -std::cos(t));
    kf.optical_axis_in_local = TrueEnuFromLocal(kf.map_id).Inverse().rotation * enu.normalized();
  }
}

// Two lanes 60 m apart leave the tilt about them to the GPS's 4 m vertical noise; a nadir
// camera's viewing directions hold it. A camera that looks 5 deg north keeps the GPS's tilt.
TEST(TimeSync, NadirPriorHoldsTheTiltAndLeavesAnObliqueCameraAlone) {
  Scenario sc;
  sc.truth = Lawnmower(2);
  sc.duration_s = LawnmowerDuration(2);
  sc.t_vg_s = 1.3;
  TimeSyncOptions none;
  none.nadir_sigma_deg = 0.0;
  double sq_with = 0, sq_without = 0, sq_oblique = 0;
  const int runs = 6;
  for (int k = 0; k < runs; ++k) {
    sc.seed = 40 + k;
    SimData d = Simulate(sc);
    AddAxes(&d, 0.0, sc.seed);
    TimeSync with(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
    TimeSync without(d.fixes, LocalEnu(kOrigin), none);
    RunBatch(&with, d);
    RunBatch(&without, d);
    ASSERT_TRUE(with.published().valid && without.published().valid);
    EXPECT_NE(with.published().status.find("nadir prior on map 0"), std::string::npos) << with.published().status;
    EXPECT_LE(std::abs(with.published().t_vg_s - sc.t_vg_s), 0.020);
    sq_with += std::pow(TiltErrorDeg(with), 2);
    sq_without += std::pow(TiltErrorDeg(without), 2);
    AddAxes(&d, 5.0, sc.seed);
    TimeSync oblique(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
    RunBatch(&oblique, d);
    ASSERT_TRUE(oblique.published().valid);
    EXPECT_NE(oblique.published().status.find("no nadir prior on map 0"), std::string::npos)
        << oblique.published().status;
    sq_oblique += std::pow(TiltErrorDeg(oblique) - TiltErrorDeg(without), 2);
  }
  const double with_deg = std::sqrt(sq_with / runs), without_deg = std::sqrt(sq_without / runs);
  std::printf("[measured] Sim3 tilt error RMS over %d flights: %.3f deg with the nadir prior, %.3f deg "
              "without\n", runs, with_deg, without_deg);
  EXPECT_LT(with_deg, 0.5 * without_deg);
  EXPECT_LT(with_deg, 0.1);
  EXPECT_LT(std::sqrt(sq_oblique / runs), 1e-6);  // the oblique camera's fit is the GPS's alone
}

TEST(TimeSync, StraightFlightIsNotObservable) {
  Scenario sc;
  sc.truth = Straight();
  sc.duration_s = 120.0;
  sc.t_vg_s = 2.7;
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  ASSERT_FALSE(sync.history().empty());
  const Georeference& g = sync.history().back();
  EXPECT_FALSE(g.t_vg_observable);
  // Straight: the keyframes are collinear, the rotation about the line is free too.
  EXPECT_FALSE(g.valid);
  EXPECT_NE(g.status.find("collinear"), std::string::npos) << g.status;
}

TEST(TimeSync, ConstantSpeedCircleIsNotObservable) {
  // On a circle at constant speed a time shift is a rotation about the centre: the Sim3
  // absorbs it exactly. The offset must be reported unobservable and kept at the prior.
  Scenario sc;
  sc.truth = Circle();
  sc.duration_s = 120.0;
  sc.t_vg_s = 2.7;
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  const Georeference& g = sync.published();
  std::printf("[measured] circle: %s\n", g.BriefReport().c_str());
  ASSERT_TRUE(g.valid) << g.status;
  EXPECT_FALSE(g.t_vg_observable);
  EXPECT_GT(g.t_vg_vif, TimeSyncOptions().max_t_vg_vif);
  EXPECT_EQ(g.t_vg_s, 0.0);  // the prior (search centre), not an invented value
  EXPECT_TRUE(std::isnan(g.t_vg_sigma_s));
  EXPECT_NE(g.status.find("not observable"), std::string::npos) << g.status;
  EXPECT_LT(g.residual_rms_m, 6.0);  // the Sim3 still fits the fixes
  const std::string json = SyncJson(sync);
  EXPECT_NE(json.find("\"t_vg_sigma_s\": null"), std::string::npos);
  EXPECT_NE(json.find("\"t_vg_observable\": false"), std::string::npos);
}

TEST(TimeSync, RejectsOutliers) {
  Scenario sc = LawnmowerScenario(-1.3, 21);
  sc.outlier_fraction = 0.05;
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  const Georeference& g = sync.published();
  Report("outliers 5 %", sync, sc);
  std::printf("[measured] outliers simulated %d (all fixes), rejected %d (in the keyframe span)\n",
              d.num_outliers, g.fixes_rejected);
  ASSERT_TRUE(g.valid) << g.status;
  EXPECT_TRUE(g.t_vg_observable);
  EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 0.020);
  EXPECT_LE(GeorefRms(sync, sc), 0.5);
  // The fixes of the 10 s before and after the video are not in the fit: ~5 % of them are
  // outliers too, so the count within the span is a little lower than the total.
  EXPECT_GE(g.fixes_rejected, d.num_outliers - 12);
  EXPECT_LE(g.fixes_rejected, d.num_outliers + 3);
  EXPECT_GT(d.num_outliers, 30);
}

TEST(TimeSync, OneHertzGps) {
  Scenario sc = LawnmowerScenario(-5.0, 51);
  sc.gps_rate_hz = 1.0;
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  Report("1 Hz GPS", sync, sc);
  const Georeference& g = sync.published();
  ASSERT_TRUE(g.valid);
  EXPECT_TRUE(g.t_vg_observable);
  EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 0.050);
  EXPECT_LE(GeorefRms(sync, sc), 0.7);
}

TEST(TimeSync, GpsStartingAfterAndEndingBeforeTheVideo) {
  Scenario sc = LawnmowerScenario(2.7, 61);
  sc.gps_start_v_s = 60.0;
  sc.gps_end_v_s = sc.duration_s - 40.0;
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  Report("GPS within the video", sync, sc);
  const Georeference& g = sync.published();
  ASSERT_TRUE(g.valid);
  EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 0.020);
  EXPECT_LE(GeorefRms(sync, sc), 0.5);
  EXPECT_FALSE(sync.GpsAtVideoTime(SecondsToNs(30.0), nullptr, nullptr));
  EXPECT_TRUE(sync.GpsAtVideoTime(SecondsToNs(100.0), nullptr, nullptr));
}

TEST(TimeSync, EpochGpsClockWithSearchCentre) {
  // GPS on Unix time, video from 0: the centre of the search is given.
  Scenario sc = LawnmowerScenario(1.7e9 + 1.3, 62);
  const SimData d = Simulate(sc);
  TimeSyncOptions o;
  o.search_center_s = 1.7e9;
  TimeSync sync(d.fixes, LocalEnu(kOrigin), o);
  RunBatch(&sync, d);
  Report("epoch clock", sync, sc);
  ASSERT_TRUE(sync.published().valid);
  EXPECT_LE(std::abs(sync.published().t_vg_s - sc.t_vg_s), 0.020);
}

TEST(TimeSync, KnownOffsetForPhotos) {
  Scenario sc = LawnmowerScenario(0.0, 71);
  sc.photo_fixes = true;
  sc.kf_period_s = 2.0;
  const SimData d = Simulate(sc);
  TimeSyncOptions o;
  o.known_t_vg_s = 0.0;
  TimeSync sync(d.fixes, LocalEnu(kOrigin), o);
  RunBatch(&sync, d);
  Report("photos, t_vg known", sync, sc);
  const Georeference& g = sync.published();
  ASSERT_TRUE(g.valid) << g.status;
  EXPECT_TRUE(g.t_vg_known);
  EXPECT_EQ(g.t_vg_s, 0.0);
  EXPECT_EQ(g.t_vg_sigma_s, 0.0);
  EXPECT_EQ(g.fixes_used, static_cast<int>(d.keyframes.size()));
  EXPECT_LE(GeorefRms(sync, sc), 0.8);  // ~190 photos: fewer fixes to average
  Eigen::Vector3d p;
  EXPECT_TRUE(sync.GpsAtVideoTime(d.keyframes[10].t_v_ns, &p, nullptr));
}

TEST(TimeSync, TwoMapsShareTheOffset) {
  Scenario sc = LawnmowerScenario(-1.3, 81);
  sc.map_switch_v_s = 110.0;
  sc.map_gap_s = 5.0;
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  Report("two maps", sync, sc);
  const Georeference& g = sync.published();
  ASSERT_TRUE(g.valid) << g.status;
  ASSERT_EQ(g.enu_from_local.size(), 2u);
  EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 0.020);
  EXPECT_LE(GeorefRms(sync, sc), 0.5);
  EXPECT_NEAR(g.enu_from_local.at(1).scale, 50.0, 0.2);
  EXPECT_TRUE(sync.HasGeoreference(1));
}

TEST(TimeSync, LogsWithoutAltitude) {
  Scenario sc = LawnmowerScenario(2.7, 91);
  SimData d = Simulate(sc);
  for (GpsFix& f : d.fixes) {
    f.rel_alt_m = f.alt_m - kOrigin.alt_m;  // DJI style: height above take-off...
    f.alt_m = std::nan("");                 // ... and no absolute height
    f.alt_ref = AltitudeReference::kUnknown;
  }
  {
    TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
    RunBatch(&sync, d);
    Report("relative altitude", sync, sc);
    EXPECT_EQ(sync.published().vertical, "relative");
    EXPECT_LE(std::abs(sync.published().t_vg_s - sc.t_vg_s), 0.020);
    EXPECT_LE(GeorefRms(sync, sc), 0.5);
  }
  for (GpsFix& f : d.fixes) f.rel_alt_m.reset();
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  const Georeference& g = sync.published();
  ASSERT_TRUE(g.valid) << g.status;
  EXPECT_EQ(g.vertical, "none");
  EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 0.020);
  // Horizontal georeferencing is still good; the height is the ENU origin's (unknown).
  double sum = 0.0;
  for (const SyncKeyframe& kf : d.keyframes) {
    const Eigen::Vector3d e = g.enu_from_local.at(0) * kf.position_in_local -
                              sc.truth(NsToSeconds(kf.t_v_ns));
    sum += e.head<2>().squaredNorm();
  }
  const double rms_h = std::sqrt(sum / d.keyframes.size());
  std::printf("[measured] no altitude: horizontal georef rms %.3f m, t_vg err %+.2f ms\n", rms_h,
              (g.t_vg_s - sc.t_vg_s) * 1e3);
  EXPECT_LE(rms_h, 0.5);
}

TEST(TimeSync, BadInputDoesNotCrash) {
  TimeSync empty({}, LocalEnu(kOrigin), TimeSyncOptions());
  for (int i = 0; i < 10; ++i) {
    empty.AddKeyframe({i, SecondsToNs(i), Eigen::Vector3d(i, i * i, 0), 0});
  }
  EXPECT_FALSE(empty.Update(true));
  EXPECT_EQ(empty.history().back().status, "no GPS fixes");
  EXPECT_FALSE(empty.GpsAtVideoTime(0, nullptr, nullptr));
  // Keyframes and fixes that never overlap in time within the window.
  const Scenario sc = LawnmowerScenario(500.0, 5);
  const SimData d = Simulate(sc);
  TimeSync apart(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  SyncKeyframe bad = d.keyframes[0];
  bad.position_in_local = Eigen::Vector3d(std::nan(""), 0, 0);
  apart.AddKeyframe(bad);  // ignored
  EXPECT_TRUE(apart.keyframes().empty());
  RunBatch(&apart, d);
  EXPECT_FALSE(apart.published().valid);
  EXPECT_NE(apart.history().back().status.find("do not overlap"), std::string::npos)
      << apart.history().back().status;
  EXPECT_EQ(SyncJson(apart).find("nan"), std::string::npos);
}

TEST(TimeSync, OffsetOutsideTheWindowIsNotPublished) {
  const Scenario sc = LawnmowerScenario(13.0, 6);
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());  // +-10 s
  RunBatch(&sync, d);
  EXPECT_FALSE(sync.published().valid);
  // Either the coarse optimum sits at the window's edge, or the best fit inside the window
  // rejects the fixes of every turn: both are refused, never published.
  const std::string& status = sync.history().back().status;
  EXPECT_TRUE(status.find("edge of the window") != std::string::npos ||
              status.find("fixes rejected") != std::string::npos) << status;
  TimeSyncOptions wide;
  wide.search_window_s = 20.0;
  TimeSync ok(d.fixes, LocalEnu(kOrigin), wide);
  RunBatch(&ok, d);
  ASSERT_TRUE(ok.published().valid);
  EXPECT_LE(std::abs(ok.published().t_vg_s - 13.0), 0.020);
}

// The error distribution over many seeds (docs/gps_sync.md): an evaluation, not a unit test.
// Run with --gtest_also_run_disabled_tests --gtest_filter=*SeedSweep*.
TEST(TimeSync, DISABLED_SeedSweep) {
  const double offsets[] = {-5.0, -1.3, 0.0, 2.7, 5.0};
  for (const double rate : {5.0, 1.0}) {
    double sum_sq = 0.0, max_err = 0.0, sum_z = 0.0, sum_geo = 0.0, max_geo = 0.0;
    int n = 0, over_20ms = 0;
    for (int seed = 0; seed < 20; ++seed) {
      for (const double offset : offsets) {
        Scenario sc = LawnmowerScenario(offset, 1000 + seed);
        sc.gps_rate_hz = rate;
        const SimData d = Simulate(sc);
        TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
        RunBatch(&sync, d);
        const Georeference& g = sync.published();
        ASSERT_TRUE(g.valid);
        const double err = std::abs(g.t_vg_s - offset);
        const double geo = GeorefRms(sync, sc);
        sum_sq += err * err;
        max_err = std::max(max_err, err);
        sum_z += (err / g.t_vg_sigma_s) * (err / g.t_vg_sigma_s);
        sum_geo += geo * geo;
        max_geo = std::max(max_geo, geo);
        over_20ms += err > 0.020 ? 1 : 0;
        ++n;
      }
    }
    std::printf("[measured] seed sweep %.0f Hz, %d runs: t_vg error RMS %.2f ms, max %.2f ms, "
                "%d over 20 ms; RMS(err/sigma) %.2f; georef RMS %.3f m, max %.3f m\n",
                rate, n, 1e3 * std::sqrt(sum_sq / n), 1e3 * max_err, over_20ms,
                std::sqrt(sum_z / n), std::sqrt(sum_geo / n), max_geo);
  }
}

}  // namespace
}  // namespace orthofuse
