// The wide offset search (issue 19): clocks hours apart, a prior that is wrong by a time
// zone, a flight that repeats itself, a straight flight, and the message when nothing fits.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/base/config.h"
#include "core/base/input_error.h"
#include "core/base/random.h"
#include "gps_sync/offset_search.h"
#include "gps_sync/time_sync.h"
#include "gps_sync/time_sync_testing.h"

namespace orthofuse {
namespace {

using namespace sync_testing;  // NOLINT: the simulated flights

constexpr double kEpoch = 1780000000.0;  // the simulator's video start, Unix s

// Parked on the ground at the take-off point until `takeoff_v_s` (video clock), a climb at
// 4 m/s, then a lawnmower of `legs` legs, a descent at 4 m/s where it ends and parked there;
// the log holds minutes parked before and after.
Trajectory ParkedThenLawnmower(double takeoff_v_s, int legs) {
  const Trajectory mower = Lawnmower(legs);
  const double flight_s = LawnmowerDuration(legs);
  return [=](double t) {
    const double u = t - takeoff_v_s;
    if (u < 0.0) return Eigen::Vector3d(0.0, 0.0, 0.0);
    Eigen::Vector3d p = mower(std::min(u, flight_s));
    p.z() = std::max(0.0, std::min(100.0, 4.0 * u) - (u > flight_s ? 4.0 * (u - flight_s) : 0.0));
    return p;
  };
}

// A flight whose video (240 s) starts 5 s before take-off and ends after the 4-lane
// lawnmower, inside an hour-long log that starts `lead_s` before the video.
Scenario LongLogScenario(double t_vg_s, double lead_s, uint64_t seed) {
  Scenario sc;
  sc.truth = ParkedThenLawnmower(5.0, 4);
  sc.duration_s = 240.0;
  sc.t_vg_s = t_vg_s;
  sc.gps_start_v_s = -lead_s;
  sc.gps_end_v_s = 3600.0 - lead_s;
  sc.seed = seed;
  return sc;
}

// Nadir viewing directions (1 deg jitter) in the SLAM frame.
void AddNadirAxes(SimData* d, uint64_t seed) {
  Rng rng(seed, 7);
  const double j = M_PI / 180.0;
  for (SyncKeyframe& kf : d->keyframes) {
    const Eigen::Vector3d enu(rng.Gaussian(j), rng.Gaussian(j), -1.0);
    kf.optical_axis_in_local = TrueEnuFromLocal(kf.map_id).Inverse().rotation * enu.normalized();
  }
}

TEST(OffsetSearch, ScoresEveryLagAndFindsTheFlightInAnHourLongLog) {
  const Scenario sc = LongLogScenario(1234.5, 1800.0, 3);
  const SimData d = Simulate(sc);
  OffsetSearchInput in;
  std::vector<double> t;
  std::vector<Eigen::Vector3d> p;
  for (const SyncKeyframe& kf : d.keyframes) {
    t.push_back(NsToSeconds(kf.t_v_ns));
    p.push_back(kf.position_in_local);
  }
  const HermiteTrack track(t, p, 3.0);
  // The cameras look down: the mirrored fit one lane on (upside down) does not count.
  const Eigen::Vector3d view = TrueEnuFromLocal(0).Inverse().rotation * Eigen::Vector3d(0.0, 0.0, -1.0);
  in.maps.push_back({t.front(), t.back(), [&](double s, Eigen::Vector3d* x) { return track.Evaluate(s, x); }, view});
  const LocalEnu enu(kOrigin);
  for (const GpsFix& f : d.fixes) {
    in.gps_t_s.push_back(NsToSeconds(f.t_g_ns));
    in.gps_p.push_back(enu.Forward(Geodetic{f.lat_deg, f.lon_deg, f.alt_m}));
  }
  in.lo_s = in.gps_t_s.front() - t.back();
  in.hi_s = in.gps_t_s.back() - t.front();
  const OffsetSearchResult r = WideOffsetSearch(in, OffsetSearchOptions());
  std::printf("[measured] %s\n", r.BriefReport().c_str());
  ASSERT_GE(r.peaks.size(), 2u);
  EXPECT_NEAR(r.peaks[0].offset_s, 1234.5, 0.5);
  EXPECT_LT(r.peaks[0].misfit, 0.01);
  EXPECT_GT(r.peaks[1].misfit, 5.0 * r.peaks[0].misfit);
  EXPECT_NEAR(r.lags, (in.hi_s - in.lo_s) / 0.5, 1.0);

  // Where the video sits on the parked minutes, nothing is explained.
  const int parked = static_cast<int>((1234.5 - 900.0 - r.first_offset_s) / r.step_s);
  EXPECT_GT(r.misfit[parked], 0.9);
}

// GPS on Unix time, the video's clock from 0 (an MP4), the camera's creation time claiming
// t_vg = kEpoch while the truth is up to three hours off (an unset clock, a time zone); an
// hour-long log, the video somewhere in it, the drone parked before take-off and after landing.
TEST(TimeSync, FindsOffsetsHoursFromTheCreationTime) {
  const double offsets[] = {-3 * 3600.0, -2 * 3600.0 - 17.3, -3600.0 + 0.37, -2400.0, -61.0,
                            8.4,         1800.0,             3600.0,         7200.0 + 45.1, 3 * 3600.0 - 12.6};
  for (size_t k = 0; k < 10; ++k) {
    const Scenario sc = LongLogScenario(kEpoch + offsets[k] + 2.5, 300.0 + 300.0 * (k % 8), 20 + k);
    SimData d = Simulate(sc);
    AddNadirAxes(&d, 20 + k);
    TimeSyncOptions o;
    o.prior_t_vg_s = kEpoch;  // the creation time: wrong by a time zone or an unset clock
    TimeSync sync(d.fixes, LocalEnu(kOrigin), o);
    RunBatch(&sync, d);
    const Georeference& g = sync.published();
    char name[64];
    std::snprintf(name, sizeof(name), "prior off by %+.0f s", offsets[k]);
    Report(name, sync, sc);
    std::printf("[measured]   coarse search %.1f ms (%zu fixes, total %.1f ms)\n", 1e3 * g.search_s, d.fixes.size(),
                1e3 * sync.search_seconds());
    ASSERT_TRUE(g.valid) << g.status;
    EXPECT_TRUE(g.t_vg_observable);
    EXPECT_FALSE(g.ambiguous);
    EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 0.020);
    EXPECT_LE(GeorefRms(sync, sc), 0.6);
  }
}

TEST(TimeSync, FindsFortyMinutesWithoutAnyPrior) {
  const Scenario sc = LongLogScenario(kEpoch + 2400.0, 2400.0, 31);
  SimData d = Simulate(sc);
  AddNadirAxes(&d, 31);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  Report("40 min, no prior", sync, sc);
  ASSERT_TRUE(sync.published().valid) << sync.published().status;
  EXPECT_LE(std::abs(sync.published().t_vg_s - sc.t_vg_s), 0.020);
}

// Twelve identical lanes and a video of two: shifted by one period (two lanes and two turns)
// the video fits the log as well, one lane pair north. Without a prior that tie is held; a
// prior (even minutes off) settles it.
TEST(TimeSync, RepeatedPatternIsHeldUntilAPriorSettlesIt) {
  Scenario sc;
  sc.truth = [](double t) { return Lawnmower(12)(t + 200.0); };
  sc.duration_s = 110.0;
  sc.t_vg_s = 500.0;
  sc.gps_start_v_s = -200.0;
  sc.gps_end_v_s = LawnmowerDuration(12) - 200.0;
  sc.seed = 41;
  SimData d = Simulate(sc);
  AddNadirAxes(&d, 41);
  TimeSync none(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&none, d);
  EXPECT_FALSE(none.published().valid);
  EXPECT_TRUE(none.history().back().ambiguous);
  EXPECT_NE(none.history().back().status.find("ambiguous"), std::string::npos) << none.history().back().status;
  // The final estimate does not pick one of the tied offsets either: it asks for a hint.
  EXPECT_FALSE(none.UpdateFinal());
  EXPECT_FALSE(none.published().valid);
  EXPECT_NE(none.published().status.find("--t-vg-hint"), std::string::npos) << none.published().status;
  TimeSyncOptions o;
  o.prior_t_vg_s = 500.0 + 30.0;  // half a minute off, well under a period (98.8 s)
  o.prior_sigma_s = 20.0;
  TimeSync with(d.fixes, LocalEnu(kOrigin), o);
  RunBatch(&with, d);
  Report("repeated pattern + prior", with, sc);
  ASSERT_TRUE(with.published().valid) << with.published().status;
  EXPECT_LE(std::abs(with.published().t_vg_s - sc.t_vg_s), 0.020);
  EXPECT_NE(with.published().status.find("the prior picked"), std::string::npos) << with.published().status;
}

// A straight line at constant speed: t_vg is an along-track translation. The final estimate
// still georeferences it, the rotation about the line from the nadir prior, t_vg at the prior;
// the map is then off along track by speed x the prior's error.
TEST(TimeSync, StraightFlightIsGeoreferencedOnThePriorAtTheEnd) {
  Scenario sc;
  sc.truth = Straight();
  sc.duration_s = 120.0;
  sc.t_vg_s = kEpoch + 2.7;
  SimData d = Simulate(sc);
  AddNadirAxes(&d, 5);
  TimeSyncOptions o;
  o.prior_t_vg_s = kEpoch + 3.7;  // one second off
  TimeSync sync(d.fixes, LocalEnu(kOrigin), o);
  for (const SyncKeyframe& kf : d.keyframes) sync.AddKeyframe(kf);
  EXPECT_FALSE(sync.Update(true));  // during the flight: collinear, waits for a turn
  EXPECT_NE(sync.published().status.find("collinear"), std::string::npos) << sync.published().status;
  ASSERT_TRUE(sync.UpdateFinal()) << sync.history().back().status;
  const Georeference& g = sync.published();
  Report("straight, prior +1 s", sync, sc);
  EXPECT_FALSE(g.t_vg_observable);
  EXPECT_NEAR(g.t_vg_s, kEpoch + 3.7, 1e-6);
  EXPECT_NE(g.status.find("not observable"), std::string::npos) << g.status;
  const double speed = std::hypot(10.0, 3.0);
  EXPECT_NEAR(GeorefRms(sync, sc), speed * 1.0, 0.5);  // along track, the prior's second
  const Eigen::Quaterniond err = g.enu_from_local.at(0).rotation * TrueEnuFromLocal(0).rotation.inverse();
  EXPECT_LT(Eigen::AngleAxisd(err).angle() * 180.0 / M_PI, 0.5);
  EXPECT_NEAR(g.enu_from_local.at(0).scale, 50.0, 0.5);
  // Without a prior there is nothing to keep t_vg at: not georeferenced, and said why.
  TimeSync none(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  for (const SyncKeyframe& kf : d.keyframes) none.AddKeyframe(kf);
  EXPECT_FALSE(none.UpdateFinal());
  const std::string& s = none.published().status;
  std::printf("[measured] straight, no prior: %s\n", s.c_str());
  EXPECT_FALSE(none.published().valid);
  EXPECT_TRUE(s.find("not observable") != std::string::npos || s.find("ambiguous") != std::string::npos) << s;
  EXPECT_NE(s.find("--t-vg-hint"), std::string::npos) << s;
}

TEST(TimeSync, NoOverlapNamesBothClocksAndTheOptionToWiden) {
  const Scenario sc = LawnmowerScenario(kEpoch + 2.5, 51);
  SimData d = Simulate(sc);
  AddNadirAxes(&d, 51);
  TimeSyncOptions o;
  o.t_vg_hint_s = kEpoch + 3 * 3600.0;  // the user's hint, three hours off
  TimeSync sync(d.fixes, LocalEnu(kOrigin), o);
  RunBatch(&sync, d);
  const std::string& s = sync.published().status;
  std::printf("[measured] %s\n", sync.published().BriefReport().c_str());
  EXPECT_FALSE(sync.published().valid);
  EXPECT_EQ(s, sync.ExplainNoGeoreference());
  EXPECT_NE(s.find("Video clock: keyframes from 0.000 s to 237.500 s"), std::string::npos) << s;
  EXPECT_NE(s.find("GPS clock: fixes from 1779999992.500 s"), std::string::npos) << s;
  EXPECT_NE(s.find("2026-05-28"), std::string::npos) << s;  // 1.78e9 s, as a UTC date
  EXPECT_NE(s.find("reads 20601.9 days more"), std::string::npos) << s;
  EXPECT_NE(s.find("away from any overlap"), std::string::npos) << s;
  EXPECT_NE(s.find("--t-vg-window"), std::string::npos) << s;
  // The same clocks searched the old way: the window names its options.
  TimeSyncOptions w;
  w.coarse = "window";
  TimeSync window(d.fixes, LocalEnu(kOrigin), w);
  RunBatch(&window, d);
  EXPECT_FALSE(window.published().valid);
  EXPECT_NE(window.published().status.find("sync.coarse: auto"), std::string::npos) << window.published().status;
  // The default (auto) finds it.
  TimeSync found(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&found, d);
  ASSERT_TRUE(found.published().valid);
  EXPECT_LE(std::abs(found.published().t_vg_s - sc.t_vg_s), 0.020);
  EXPECT_EQ(found.ExplainNoGeoreference(), "");
}

// A hover: the drone holds its position (0.3 m of wander) for two minutes. No offset explains
// the GPS's 2 m noise, so nothing is published, and the message says why instead of a
// confident offset picked from the noise.
TEST(TimeSync, HoverIsReportedNotGuessed) {
  Scenario sc;
  sc.truth = [](double t) { return Eigen::Vector3d(0.3 * std::sin(0.05 * t), 0.3 * std::cos(0.07 * t), 60.0); };
  sc.duration_s = 120.0;
  sc.t_vg_s = kEpoch + 2.5;
  sc.gps_start_v_s = -600.0;
  sc.gps_end_v_s = 700.0;
  sc.seed = 61;
  SimData d = Simulate(sc);
  AddNadirAxes(&d, 8);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  EXPECT_FALSE(sync.published().valid) << sync.published().BriefReport();
  sync.UpdateFinal();
  const std::string& s = sync.published().status;
  std::printf("[measured] hover: %s\n", s.c_str());
  EXPECT_FALSE(sync.published().valid) << sync.published().BriefReport();
  EXPECT_TRUE(s.find("too little motion") != std::string::npos || s.find("collinear") != std::string::npos ||
              s.find("not observable") != std::string::npos)
      << s;
  EXPECT_NE(s.find("Video clock"), std::string::npos) << s;
}

// --t-vg-hint: the search covers only the hint +- t_vg_window_s; a hint 4 s off with the
// default 10 s window finds the offset, and the same hint with a 2 s window does not (the
// optimum sits outside it) and says which option to widen.
TEST(TimeSync, HintBoundsTheSearch) {
  const Scenario sc = LawnmowerScenario(kEpoch + 2.5, 71);
  const SimData d = Simulate(sc);
  TimeSyncOptions o;
  o.t_vg_hint_s = kEpoch + 6.5;
  TimeSync sync(d.fixes, LocalEnu(kOrigin), o);
  RunBatch(&sync, d);
  Report("hint 4 s off", sync, sc);
  ASSERT_TRUE(sync.published().valid) << sync.published().status;
  EXPECT_LE(std::abs(sync.published().t_vg_s - sc.t_vg_s), 0.020);
  o.t_vg_window_s = 2.0;
  TimeSync narrow(d.fixes, LocalEnu(kOrigin), o);
  RunBatch(&narrow, d);
  EXPECT_FALSE(narrow.published().valid) << narrow.published().BriefReport();
  EXPECT_NE(narrow.published().status.find("t-vg-window"), std::string::npos) << narrow.published().status;
}

TEST(TimeSyncOptions, LoadsTheSyncSection) {
  const ConfigNode root = ConfigNode::LoadString(
      "sync:\n  coarse: auto\n  t_vg_hint_s: 1780000002.5\n  t_vg_window_s: 30\n  prior_t_vg_s: 1780000000\n"
      "  prior_sigma_s: 120\n  ambiguity_ratio: 2\n  max_relative_misfit: 0.5\n",
      "test.yaml");
  TimeSyncOptions o;
  LoadTimeSyncOptions(root.Section("sync"), &o);
  root.CheckNoUnknownKeys();
  ASSERT_TRUE(o.t_vg_hint_s.has_value());
  EXPECT_DOUBLE_EQ(*o.t_vg_hint_s, 1780000002.5);
  EXPECT_DOUBLE_EQ(o.t_vg_window_s, 30.0);
  ASSERT_TRUE(o.prior_t_vg_s.has_value());
  EXPECT_DOUBLE_EQ(o.prior_sigma_s, 120.0);
  EXPECT_DOUBLE_EQ(o.ambiguity_ratio, 2.0);
  EXPECT_DOUBLE_EQ(o.max_relative_misfit, 0.5);
  TimeSyncOptions unset;
  LoadTimeSyncOptions(ConfigNode::LoadString("sync: {}\n", "empty.yaml").Section("sync"), &unset);
  EXPECT_FALSE(unset.t_vg_hint_s.has_value());
  EXPECT_FALSE(unset.prior_t_vg_s.has_value());
  const ConfigNode bad = ConfigNode::LoadString("sync:\n  coarse: grid\n", "bad.yaml");
  try {
    LoadTimeSyncOptions(bad.Section("sync"), &o);
    FAIL() << "coarse: grid accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad.yaml"), std::string::npos) << what;
    EXPECT_NE(what.find("sync.coarse"), std::string::npos) << what;
  }
}

TEST(TimeSyncOptions, CheckNamesTheNewFields) {
  TimeSyncOptions o;
  std::string reason;
  o.coarse = "grid";
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("coarse:", 0), 0u) << reason;
  o = TimeSyncOptions();
  o.ambiguity_ratio = 0.5;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("ambiguity_ratio:", 0), 0u) << reason;
  o = TimeSyncOptions();
  o.wide.max_peaks = 0;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("wide.max_peaks:", 0), 0u) << reason;
}

}  // namespace
}  // namespace orthofuse
