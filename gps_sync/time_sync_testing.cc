#include "gps_sync/time_sync_testing.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "core/base/random.h"
#include "core/geometry/flight_path.h"

namespace orthofuse {
namespace sync_testing {

// ---- A simulated flight: truth trajectory in ENU as a function of the video clock. --------

namespace {

// The lawnmower of these tests as a ground track: lanes 460 m long from x = -30 m, so that
// with turns of radius 30 m each straight runs 400 m from x = 0 to 400 m (arc length s = 30 m
// is the flight's start).
GroundTrack TestLawnmower(int legs) {
  LawnmowerPattern p;
  p.start = Eigen::Vector2d(-30.0, 0.0);
  p.heading_deg = 90.0;
  p.lane_length_m = 460.0;
  p.lane_spacing_m = 60.0;
  p.lanes = legs;
  p.side = -1;  // later lanes to the north
  return GroundTrack(LawnmowerCorners(p), 30.0);
}

}  // namespace

Trajectory Lawnmower(int legs, double speed) {
  const GroundTrack track = TestLawnmower(legs);
  return [track, speed](double t) {
    const Eigen::Vector2d xy = track.ExtrapolatedAt(30.0 + t * speed);
    return Eigen::Vector3d(xy.x(), xy.y(), 100.0);
  };
}

double LawnmowerDuration(int legs, double speed) {
  return (TestLawnmower(legs).length_m() - 60.0) / speed;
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

Sim3d TrueEnuFromLocal(int map) {
  const Sim3d local_from_enu(
      0.02,
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7 + map, Eigen::Vector3d(0.2, -0.3, 1.0).normalized())),
      Eigen::Vector3d(1.5 - map, -2.0, 0.4 + map));
  return local_from_enu.Inverse();
}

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

}  // namespace sync_testing
}  // namespace orthofuse
