#include "gps_sync/time_sync.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "core/random.h"
#include "gps_sync/sync_json.h"

namespace orthofuse {
namespace {

// ---- A simulated flight: truth trajectory in ENU as a function of the video clock. --------

using Trajectory = std::function<Eigen::Vector3d(double t_v_s)>;

// Lawnmower at 10 m/s, 100 m up: `legs` legs of 400 m along east, 60 m apart, joined by
// semicircles of radius 30 m; straight extrapolation before and after.
Trajectory Lawnmower(int legs, double speed = 10.0) {
  return [legs, speed](double t) {
    const double length = 400.0, radius = 30.0, arc = M_PI * radius;
    double s = t * speed;
    const double z = 100.0;
    if (s < 0.0) return Eigen::Vector3d(s, 0.0, z);
    for (int k = 0; k < legs; ++k) {
      const bool east = k % 2 == 0;
      const double y = 2.0 * radius * k;
      if (s <= length) return Eigen::Vector3d(east ? s : length - s, y, z);
      s -= length;
      if (k == legs - 1) return Eigen::Vector3d(east ? length + s : -s, y, z);
      if (s <= arc) {
        const double phi = s / radius;
        const double theta = east ? -M_PI / 2 + phi : -M_PI / 2 - phi;
        return Eigen::Vector3d((east ? length : 0.0) + radius * std::cos(theta),
                               y + radius + radius * std::sin(theta), z);
      }
      s -= arc;
    }
    return Eigen::Vector3d(0, 0, z);
  };
}

double LawnmowerDuration(int legs, double speed = 10.0) {
  return (legs * 400.0 + (legs - 1) * M_PI * 30.0) / speed;
}

Trajectory Straight() {
  return [](double t) { return Eigen::Vector3d(10.0 * t, 3.0 * t, 100.0); };
}

Trajectory Circle() {
  return [](double t) {
    const double w = 10.0 / 100.0;  // 10 m/s on r = 100 m
    return Eigen::Vector3d(100.0 * std::cos(w * t), 100.0 * std::sin(w * t), 100.0);
  };
}

// The SLAM map's frame: local = local_from_enu * truth, scale 0.02.
Sim3d TrueEnuFromLocal(int map = 0) {
  const Sim3d local_from_enu(
      0.02,
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7 + map, Eigen::Vector3d(0.2, -0.3, 1.0).normalized())),
      Eigen::Vector3d(1.5 - map, -2.0, 0.4 + map));
  return local_from_enu.Inverse();
}

const Geodetic kOrigin{47.3769, 8.5417, 400.0};

struct Scenario {
  Trajectory truth;
  double duration_s = 0.0;       // video: keyframes over [0, duration]
  double t_vg_s = 0.0;           // t_g = t_v + t_vg
  double gps_rate_hz = 5.0;
  double gps_start_v_s = -10.0;  // GPS span on the video clock
  double gps_end_v_s = 1e9;
  double hacc_m = 2.0, vacc_m = 4.0;
  double outlier_fraction = 0.0;  // fixes jumped by 100 m
  double outage_start_v_s = 0.0, outage_end_v_s = 0.0;  // no fixes in between
  double kf_period_s = 0.5;
  double kf_noise_m = 0.03;        // local-metric noise
  double map_switch_v_s = 1e9;     // keyframes after this belong to map 1 (other Sim3)
  double map_gap_s = 0.0;          // no keyframes for this long before the switch
  bool photo_fixes = false;        // one fix per keyframe at the same time (t_vg 0)
  uint64_t seed = 1;
};

struct SimData {
  std::vector<GpsFix> fixes;
  std::vector<SyncKeyframe> keyframes;
  int num_outliers = 0;
};

SimData Simulate(const Scenario& sc) {
  SimData d;
  Rng rng(sc.seed);
  const LocalEnu enu(kOrigin);
  const double end = std::min(sc.gps_end_v_s, sc.duration_s + 10.0);
  auto add_fix = [&](double t_v) {
    if (t_v >= sc.outage_start_v_s && t_v < sc.outage_end_v_s) return;
    Eigen::Vector3d p = sc.truth(t_v) +
                        Eigen::Vector3d(rng.Gaussian(sc.hacc_m), rng.Gaussian(sc.hacc_m),
                                        rng.Gaussian(sc.vacc_m));
    if (rng.Uniform() < sc.outlier_fraction) {
      const double a = rng.Uniform(0.0, 2.0 * M_PI);
      p += 100.0 * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
      ++d.num_outliers;
    }
    const Geodetic g = enu.Reverse(p);
    GpsFix fix;
    fix.t_g_ns = SecondsToNs(t_v + sc.t_vg_s);
    fix.lat_deg = g.lat_deg;
    fix.lon_deg = g.lon_deg;
    fix.alt_m = g.alt_m;
    fix.alt_ref = AltitudeReference::kEllipsoid;
    d.fixes.push_back(fix);
  };
  if (!sc.photo_fixes) {
    for (double t = sc.gps_start_v_s; t <= end; t += 1.0 / sc.gps_rate_hz) add_fix(t);
  }
  int64_t id = 0;
  for (double t = 0.0; t <= sc.duration_s + 1e-9; t += sc.kf_period_s) {
    if (t < sc.map_switch_v_s && t >= sc.map_switch_v_s - sc.map_gap_s) continue;
    const int map = t >= sc.map_switch_v_s ? 1 : 0;
    SyncKeyframe kf;
    kf.id = id++;
    kf.t_v_ns = SecondsToNs(t);
    kf.map_id = map;
    const Eigen::Vector3d noisy =
        sc.truth(t) + Eigen::Vector3d(rng.Gaussian(sc.kf_noise_m), rng.Gaussian(sc.kf_noise_m),
                                      rng.Gaussian(sc.kf_noise_m));
    kf.position_in_local = TrueEnuFromLocal(map).Inverse() * noisy;
    d.keyframes.push_back(kf);
    if (sc.photo_fixes) add_fix(t);
  }
  return d;
}

// RMS over keyframes of |enu_from_local * local - truth| (the georeferencing error).
double GeorefRms(const TimeSync& sync, const Scenario& sc) {
  double sum = 0.0;
  int n = 0;
  for (const auto& [id, kf] : sync.keyframes()) {
    const auto it = sync.published().enu_from_local.find(kf.map_id);
    if (it == sync.published().enu_from_local.end()) continue;
    sum += (it->second * kf.position_in_local - sc.truth(NsToSeconds(kf.t_v_ns))).squaredNorm();
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) : std::numeric_limits<double>::infinity();
}

void RunBatch(TimeSync* sync, const SimData& d) {
  for (const SyncKeyframe& kf : d.keyframes) sync->AddKeyframe(kf);
  sync->Update(/*force=*/true);
}

void Report(const char* name, const TimeSync& sync, const Scenario& sc) {
  const Georeference& g = sync.published();
  std::printf("[measured] %-24s t_vg err %+8.2f ms  sigma %7.2f ms  vif %5.2f  georef rms "
              "%.3f m  resid %.2f m  fixes %d rej %d  (%s)\n",
              name, (g.t_vg_s - sc.t_vg_s) * 1e3, g.t_vg_sigma_s * 1e3, g.t_vg_vif,
              GeorefRms(sync, sc), g.residual_rms_m, g.fixes_used, g.fixes_rejected,
              g.BriefReport().c_str());
}

Scenario LawnmowerScenario(double t_vg_s, uint64_t seed) {
  Scenario sc;
  sc.truth = Lawnmower(5);
  sc.duration_s = LawnmowerDuration(5);
  sc.t_vg_s = t_vg_s;
  sc.seed = seed;
  return sc;
}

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

TEST(TimeSync, ContinuousScheduleAndHistory) {
  const Scenario sc = LawnmowerScenario(2.7, 3);
  const SimData d = Simulate(sc);
  TimeSyncOptions o;
  o.min_keyframes = 8;
  o.every_n_keyframes = 5;
  TimeSync sync(d.fixes, LocalEnu(kOrigin), o);
  for (int i = 0; i < 7; ++i) {
    sync.AddKeyframe(d.keyframes[i]);
    EXPECT_FALSE(sync.Update());
  }
  EXPECT_TRUE(sync.history().empty());
  sync.AddKeyframe(d.keyframes[7]);
  sync.Update();
  EXPECT_EQ(sync.history().size(), 1u);  // ran at min_keyframes
  for (int i = 8; i < 12; ++i) {
    sync.AddKeyframe(d.keyframes[i]);
    sync.Update();
  }
  EXPECT_EQ(sync.history().size(), 1u);  // 4 since: not due
  sync.AddKeyframe(d.keyframes[12]);
  sync.Update();
  EXPECT_EQ(sync.history().size(), 2u);  // 5 since: due
  for (size_t i = 13; i < d.keyframes.size(); ++i) {
    sync.AddKeyframe(d.keyframes[i]);
    sync.Update();
  }
  int published = 0;
  for (const Georeference& g : sync.history()) published += g.published ? 1 : 0;
  EXPECT_EQ(published, sync.published().version);
  EXPECT_GE(published, 1);
  // The gate held most re-estimates back: far fewer publications than estimates.
  EXPECT_LT(published, static_cast<int>(sync.history().size()) / 2);
  Report("continuous t_vg +2.7 s", sync, sc);
  EXPECT_LE(std::abs(sync.published().t_vg_s - 2.7), 0.020);
  EXPECT_LE(GeorefRms(sync, sc), 0.5);
  // The latest estimate (on every keyframe) was held back by the gate, and is as good.
  const Georeference& last = sync.history().back();
  EXPECT_LE(std::abs(last.t_vg_s - 2.7), 0.020);
  EXPECT_GT(last.keyframes_total, static_cast<int>(d.keyframes.size()) - 5);
  std::printf("[measured] continuous: %zu estimates, %d published; latest t_vg err %+.2f ms\n",
              sync.history().size(), published, (last.t_vg_s - 2.7) * 1e3);
}

// The GPS for the BA term follows the latest good estimate of t_vg even while gate 2 holds
// its Sim3 back, and its covariance carries that estimate's sigma along the track.
TEST(TimeSync, GpsForBundleAdjustmentUsesTheLatestOffset) {
  const Scenario sc = LawnmowerScenario(2.7, 3);
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  for (const SyncKeyframe& kf : d.keyframes) {
    sync.AddKeyframe(kf);
    sync.Update();
  }
  const Georeference& last = sync.history().back();
  ASSERT_TRUE(last.valid && last.t_vg_observable);
  ASSERT_FALSE(last.published) << "the latest estimate should have been held by gate 2";
  ASSERT_GT(std::abs(last.t_vg_s - sync.published().t_vg_s), 1e-4) << "no difference to test";
  int checked = 0;
  for (double t_v = 20.0; t_v < sc.duration_s - 20.0; t_v += 10.0) {
    const TimestampNs t_g = SecondsToNs(t_v + last.t_vg_s);
    Eigen::Vector3d p, expected, before, after;
    Eigen::Matrix3d cov, base;
    ASSERT_TRUE(sync.GpsAtVideoTime(SecondsToNs(t_v), &p, &cov));
    ASSERT_TRUE(sync.track().PositionAt(t_g, &expected) && sync.track().CovarianceAt(t_g, &base));
    EXPECT_LT((p - expected).norm(), 1e-3) << "t_v " << t_v;
    // The added part is sigma^2 v v^T with v the GPS secant over +-2 s: rank one, along the
    // track, |v| about the flight's 10 m/s.
    const Eigen::Matrix3d added = cov - base;
    ASSERT_TRUE(sync.track().PositionAt(t_g - SecondsToNs(2.0), &before) &&
                sync.track().PositionAt(t_g + SecondsToNs(2.0), &after));
    const Eigen::Vector3d v = 0.25 * (after - before);
    const double sigma2 = last.t_vg_sigma_s * last.t_vg_sigma_s;
    EXPECT_LT((added - sigma2 * v * v.transpose()).norm(), 1e-9);
    EXPECT_NEAR(std::sqrt(added.trace() / sigma2), 10.0, 3.0) << "t_v " << t_v;
    ++checked;
  }
  EXPECT_GT(checked, 15);
}

// Once t_vg is observable the coarse search looks 1 s around it (the whole window every 10th
// estimate): every estimate of a continuous run is the one the whole window gives (the fine
// fit starts from another grid point, and converges to within a fraction of a millisecond;
// sigma is a few ms).
TEST(TimeSync, LocalSearchGivesTheWholeWindowsEstimates) {
  const Scenario sc = LawnmowerScenario(-4.3, 7);
  const SimData d = Simulate(sc);
  TimeSyncOptions local;
  local.every_n_keyframes = 10;
  TimeSyncOptions whole = local;
  whole.local_search_s = 0.0;
  TimeSync local_sync(d.fixes, LocalEnu(kOrigin), local);
  TimeSync whole_sync(d.fixes, LocalEnu(kOrigin), whole);
  for (const SyncKeyframe& kf : d.keyframes) {
    local_sync.AddKeyframe(kf);
    local_sync.Update();
    whole_sync.AddKeyframe(kf);
    whole_sync.Update();
  }
  local_sync.UpdateFinal();
  whole_sync.UpdateFinal();
  ASSERT_EQ(local_sync.history().size(), whole_sync.history().size());
  ASSERT_GT(local_sync.history().size(), 12u);
  int observable = 0;
  for (size_t i = 0; i < local_sync.history().size(); ++i) {
    const Georeference& a = local_sync.history()[i];
    const Georeference& b = whole_sync.history()[i];
    ASSERT_EQ(a.valid, b.valid) << "estimate " << i;
    EXPECT_EQ(a.published, b.published) << "estimate " << i;
    EXPECT_EQ(a.t_vg_observable, b.t_vg_observable) << "estimate " << i;
    EXPECT_NEAR(a.t_vg_s, b.t_vg_s, 1e-3) << "estimate " << i;
    observable += a.t_vg_observable ? 1 : 0;
  }
  EXPECT_GT(observable, 8);
  EXPECT_LE(std::abs(local_sync.published().t_vg_s - sc.t_vg_s), 0.020);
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

TEST(TimeSync, SurvivesAMinuteOutage) {
  Scenario sc = LawnmowerScenario(2.7, 31);
  sc.outage_start_v_s = 60.0;
  sc.outage_end_v_s = 120.0;
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  // Up to the middle of the outage first: the estimate is made on what came before.
  size_t i = 0;
  for (; NsToSeconds(d.keyframes[i].t_v_ns) < 90.0; ++i) {
    sync.AddKeyframe(d.keyframes[i]);
    sync.Update();
  }
  ASSERT_TRUE(sync.published().valid);
  const int version_in_outage = static_cast<int>(sync.published().version);
  for (; i < d.keyframes.size(); ++i) {
    sync.AddKeyframe(d.keyframes[i]);
    sync.Update();
  }
  sync.Update(true);
  const Georeference& g = sync.published();
  Report("outage 60 s", sync, sc);
  ASSERT_TRUE(g.valid);
  EXPECT_GE(g.version, version_in_outage);
  EXPECT_LE(std::abs(g.t_vg_s - sc.t_vg_s), 0.020);
  EXPECT_LE(GeorefRms(sync, sc), 0.5);
  int in_outage = 0, with_gps_in_outage = 0, outside_without = 0, with_gps = 0;
  for (const SyncKeyframe& kf : d.keyframes) {
    const double t = NsToSeconds(kf.t_v_ns);
    const bool has = sync.GpsAtVideoTime(kf.t_v_ns, nullptr, nullptr);
    with_gps += has ? 1 : 0;
    // Within one fix period (0.2 s) of the outage's ends, whether a keyframe has GPS depends
    // on the estimated t_vg by a few ms: not counted either way.
    if (t > 60.0 && t < 120.0 - 0.2) {
      ++in_outage;
      with_gps_in_outage += has ? 1 : 0;
    } else if ((t < 60.0 - 0.2 || t > 120.0 + 0.2) && !has) {
      ++outside_without;
    }
  }
  EXPECT_GT(in_outage, 100);
  EXPECT_EQ(with_gps_in_outage, 0);
  EXPECT_EQ(outside_without, 0);
  ASSERT_EQ(sync.track().Outages().size(), 1u);
  EXPECT_NEAR(NsToSeconds(sync.track().Outages()[0].second - sync.track().Outages()[0].first),
              60.0, 0.25);
  // keyframes_used is counted at the latest estimate's t_vg, as GpsAtVideoTime uses it.
  EXPECT_NEAR(sync.history().back().keyframes_used, with_gps, 2);
}

TEST(TimeSync, MapRestartedInAnOutageRejoinsWhenFixesReturn) {
  // Tracking is lost during the outage; the new SLAM map (id 1, its own frame) has no fixes
  // until the outage ends, then it is georeferenced with the shared offset.
  Scenario sc = LawnmowerScenario(-1.3, 32);
  sc.outage_start_v_s = 60.0;
  sc.outage_end_v_s = 120.0;
  sc.map_switch_v_s = 100.0;
  sc.map_gap_s = 5.0;
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  size_t i = 0;
  for (; NsToSeconds(d.keyframes[i].t_v_ns) < 115.0; ++i) sync.AddKeyframe(d.keyframes[i]);
  sync.Update(true);
  ASSERT_TRUE(sync.published().valid);
  EXPECT_TRUE(sync.HasGeoreference(0));
  EXPECT_FALSE(sync.HasGeoreference(1));
  EXPECT_NE(sync.history().back().status.find("map 1 not fitted"), std::string::npos)
      << sync.history().back().status;
  for (; i < d.keyframes.size(); ++i) sync.AddKeyframe(d.keyframes[i]);
  EXPECT_TRUE(sync.Update(true));  // a new map always passes gate 2
  Report("outage + map restart", sync, sc);
  ASSERT_TRUE(sync.HasGeoreference(1));
  EXPECT_LE(std::abs(sync.published().t_vg_s - sc.t_vg_s), 0.020);
  // Map 1 has only the ~70 s after the outage to fit its own Sim3.
  EXPECT_LE(GeorefRms(sync, sc), 0.7);
}

TEST(TimeSync, GateHoldsNoiseAndPublishesARealChangeSmoothly) {
  const Scenario sc = LawnmowerScenario(0.0, 41);
  SimData d = Simulate(sc);
  // Keep the last 20 keyframes for later.
  std::vector<SyncKeyframe> later(d.keyframes.end() - 20, d.keyframes.end());
  d.keyframes.resize(d.keyframes.size() - 20);
  TimeSyncOptions o;
  o.smoothing_keyframes = 5;
  TimeSync sync(d.fixes, LocalEnu(kOrigin), o);
  RunBatch(&sync, d);
  ASSERT_TRUE(sync.published().valid);
  const Sim3d first = sync.published().enu_from_local.at(0);
  const int64_t v1 = sync.published().version;
  // New noise on every keyframe (BA jitter) and five new keyframes: no republication.
  Rng rng(99);
  for (SyncKeyframe kf : d.keyframes) {
    kf.position_in_local += Eigen::Vector3d(rng.Gaussian(), rng.Gaussian(), rng.Gaussian()) *
                            (0.03 * 0.02);
    sync.UpdateKeyframe(kf);
  }
  for (int i = 0; i < 5; ++i) sync.AddKeyframe(later[i]);
  EXPECT_FALSE(sync.Update(true));
  EXPECT_EQ(sync.published().version, v1);
  EXPECT_FALSE(sync.history().back().published);
  EXPECT_NE(sync.history().back().status.find("held: map change"), std::string::npos)
      << sync.history().back().status;
  std::printf("[measured] gate: noise-only re-estimate moved the map by %.3f m (gate %.1f m)\n",
              sync.history().back().map_change_m, o.min_map_change_m);
  {
    // The end of a flight publishes the same small correction (gate 2 skipped, gate 1 kept).
    TimeSync at_end = sync;
    ASSERT_TRUE(at_end.UpdateFinal());
    EXPECT_EQ(at_end.published().version, v1 + 1);
    EXPECT_LT(at_end.published().map_change_m, o.min_map_change_m);
  }
  // The SLAM map shifts by 20 m (0.4 local units) east in ENU terms: a real change.
  const Eigen::Vector3d shift_local = first.Inverse().rotation * Eigen::Vector3d(20.0, 0, 0) *
                                      (1.0 / first.scale);
  for (auto [id, kf] : sync.keyframes()) {
    kf.position_in_local += shift_local;
    sync.UpdateKeyframe(kf);
  }
  for (int i = 5; i < 10; ++i) {
    later[i].position_in_local += shift_local;
    sync.AddKeyframe(later[i]);
  }
  ASSERT_TRUE(sync.Update(true));
  EXPECT_EQ(sync.published().version, v1 + 1);
  EXPECT_NEAR(sync.history().back().map_change_m, 20.0, 0.5);
  const Sim3d target = sync.published().enu_from_local.at(0);
  const Eigen::Vector3d probe = d.keyframes[100].position_in_local + shift_local;
  // Blended in over 5 keyframes: starts at the old georeference, 1/5 further per keyframe.
  const Eigen::Vector3d p_old = first * probe, p_new = target * probe;
  EXPECT_NEAR((sync.CurrentEnuFromLocal(0) * probe - p_old).norm(), 0.0, 1e-6);
  for (int k = 1; k <= 5; ++k) {
    later[9 + k].position_in_local += shift_local;
    sync.AddKeyframe(later[9 + k]);
    const Eigen::Vector3d p = sync.CurrentEnuFromLocal(0) * probe;
    EXPECT_NEAR((p - p_old).norm(), 20.0 * k / 5.0, 0.6) << k;
  }
  EXPECT_NEAR((sync.CurrentEnuFromLocal(0) * probe - p_new).norm(), 0.0, 1e-9);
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

TEST(SyncJson, WritesTheGeoreference) {
  const Scenario sc = LawnmowerScenario(2.7, 7);
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  const std::string json = SyncJson(sync);
  for (const char* key : {"\"t_vg_s\": 2.", "\"t_vg_sigma_s\": 0.0", "\"t_vg_observable\": true",
                          "\"scale\": 5", "\"rotation_wxyz\"", "\"yaw_pitch_roll_deg\"",
                          "\"translation_m\"", "\"residual_rms_m\"", "\"fixes_used\"",
                          "\"fixes_rejected\"", "\"history\"", "\"enu_origin\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << key << "\n" << json;
  }
  // Balanced braces and brackets.
  int braces = 0, brackets = 0;
  for (char c : json) {
    braces += c == '{' ? 1 : c == '}' ? -1 : 0;
    brackets += c == '[' ? 1 : c == ']' ? -1 : 0;
  }
  EXPECT_EQ(braces, 0);
  EXPECT_EQ(brackets, 0);
  EXPECT_EQ(JsonString("a\"b\\c\n\x01"), "\"a\\\"b\\\\c\\n\\u0001\"");
  EXPECT_EQ(JsonNumber(std::nan("")), "null");
  EXPECT_EQ(JsonNumber(0.1), "0.10000000000000001");
}

}  // namespace
}  // namespace orthofuse
