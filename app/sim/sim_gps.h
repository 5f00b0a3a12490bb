#pragma once

#include <vector>

#include "app/sim/sim_flight.h"
#include "app/sim/sim_scenario.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// What the simulated receiver logged, and how many fixes each effect took away or spoilt.
struct SimulatedGps {
  std::vector<GpsFix> fixes;  // on the GPS clock, t_g = t_v + t_vg (Unix ns)
  int dropped = 0;            // fixes inside a dropout span
  int outliers = 0;           // fixes replaced by a jump of outlier_m
};

// Samples the true camera centre at the GPS rate over the log span (the video ± lead/trail,
// shifted by t_vg), adds white noise (hacc_m per horizontal axis, vacc_m vertical) and a
// random-walk bias, removes dropout spans and replaces a fraction by outliers, then converts
// ENU to WGS84 around `enu`'s origin. Each fix reports hacc_m / vacc_m as its accuracy.
// Deterministic from scenario.seed.
SimulatedGps SimulateGps(const SimulatedFlight& flight, const SimScenario& scenario,
                         const LocalEnu& enu);

}  // namespace orthofuse
