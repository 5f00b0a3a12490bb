// TimeSync over a flight: the continuous schedule, the two-sided publication gate and its
// smoothing, the GPS it hands to bundle adjustment, outages, and sync.json. The estimation
// itself (offsets, observability, outliers, clocks) is in time_sync_test.cc.
#include "gps_sync/time_sync.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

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

TEST(SyncJson, WritesTheGeoreference) {
  const Scenario sc = LawnmowerScenario(2.7, 7);
  const SimData d = Simulate(sc);
  TimeSync sync(d.fixes, LocalEnu(kOrigin), TimeSyncOptions());
  RunBatch(&sync, d);
  const std::string json = SyncJson(sync);
  const nlohmann::json j = nlohmann::json::parse(json);  // throws on malformed JSON
  EXPECT_EQ(j.at("format"), "orthofuse-sync-1");
  EXPECT_NEAR(j.at("t_vg_s").get<double>(), sync.published().t_vg_s, 1e-12);
  EXPECT_NEAR(j.at("t_vg_s").get<double>(), 2.7, 0.05);
  EXPECT_GT(j.at("t_vg_sigma_s").get<double>(), 0.0);
  EXPECT_TRUE(j.at("t_vg_observable").get<bool>());
  const auto& sim = j.at("enu_from_local").at("0");
  EXPECT_NEAR(sim.at("scale").get<double>(), sync.published().enu_from_local.at(0).scale, 1e-9);
  EXPECT_EQ(sim.at("rotation_wxyz").size(), 4u);
  EXPECT_EQ(sim.at("yaw_pitch_roll_deg").size(), 3u);
  EXPECT_EQ(sim.at("translation_m").size(), 3u);
  for (const char* key : {"residual_rms_m", "fixes_used", "fixes_rejected", "enu_origin", "outages"}) {
    EXPECT_TRUE(j.contains(key)) << key << "\n" << json;
  }
  ASSERT_EQ(j.at("history").size(), sync.history().size());
  EXPECT_EQ(j.at("history").back().at("version"), sync.history().back().version);
  // Non-finite numbers are written as null, so every reader can parse the file.
  EXPECT_FALSE(json.find("nan") != std::string::npos || json.find("inf") != std::string::npos);
}

}  // namespace
}  // namespace orthofuse
