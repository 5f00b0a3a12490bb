#pragma once

// Simulated flights for the TimeSync tests (time_sync_test.cc, time_sync_publish_test.cc):
// a truth trajectory in ENU, GPS fixes on their own clock with noise, outages and outliers,
// and keyframes in a SLAM map's frame (a known Sim3 of the truth plus centimetre noise).

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/sim3.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_fix.h"
#include "gps_sync/time_sync.h"

namespace orthofuse {
namespace sync_testing {

// ---- A simulated flight: truth trajectory in ENU as a function of the video clock. --------

using Trajectory = std::function<Eigen::Vector3d(double t_v_s)>;

// Lawnmower at 10 m/s, 100 m up: `legs` legs of 400 m along east, 60 m apart, joined by
// semicircles of radius 30 m; straight extrapolation before and after.
Trajectory Lawnmower(int legs, double speed = 10.0);

// How long Lawnmower(legs, speed) takes, seconds.
double LawnmowerDuration(int legs, double speed = 10.0);

// 10 m/s east, 3 m/s north, 100 m up: a time shift is an along-track translation.
Trajectory Straight();

// 10 m/s on a circle of 100 m: a time shift is a rotation about its centre.
Trajectory Circle();

// The SLAM map's frame: local = local_from_enu * truth, scale 0.02.
Sim3d TrueEnuFromLocal(int map = 0);

// The ENU origin of every simulated flight.
inline const Geodetic kOrigin{47.3769, 8.5417, 400.0};

// One flight: its trajectory, clocks, GPS (rate, noise, outliers, outage) and keyframes.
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

// What Simulate makes of a Scenario: fixes on the GPS clock and keyframes in the map frame.
struct SimData {
  std::vector<GpsFix> fixes;
  std::vector<SyncKeyframe> keyframes;
  int num_outliers = 0;
};

// Deterministic from sc.seed.
SimData Simulate(const Scenario& sc);

// RMS over keyframes of |enu_from_local * local - truth| (the georeferencing error).
double GeorefRms(const TimeSync& sync, const Scenario& sc);

// Adds every keyframe, then one forced estimate.
void RunBatch(TimeSync* sync, const SimData& d);

// Prints a "[measured]" line of the published georeference (docs/gps_sync.md quotes them).
void Report(const char* name, const TimeSync& sync, const Scenario& sc);

// The 5-leg lawnmower (238 s) with the default GPS and keyframes.
Scenario LawnmowerScenario(double t_vg_s, uint64_t seed);

}  // namespace sync_testing
}  // namespace orthofuse
