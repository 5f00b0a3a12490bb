#include "app/sim/sim_gps.h"

#include <cmath>

#include "core/base/random.h"

namespace orthofuse {

SimulatedGps SimulateGps(const SimulatedFlight& flight, const SimScenario& scenario,
                         const LocalEnu& enu) {
  const SimGpsOptions& o = scenario.gps;
  Rng rng(static_cast<uint64_t>(scenario.seed), 23);
  const DurationNs t_vg = SecondsToNs(o.t_vg_s);
  const TimestampNs first = flight.start_ns() + t_vg - SecondsToNs(o.lead_s);
  const TimestampNs last = flight.end_ns() + t_vg + SecondsToNs(o.trail_s);
  const double dt = 1.0 / o.rate_hz;
  SimulatedGps out;
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();
  for (int64_t k = 0;; ++k) {
    const TimestampNs t_g = first + SecondsToNs(k * dt);
    if (t_g > last) break;
    // The bias walks whether or not a fix is logged.
    for (int a = 0; a < 3; ++a) bias[a] += rng.Gaussian(o.bias_walk_m * std::sqrt(dt));
    // Drawn one by one: the order of a constructor's arguments is unspecified in C++, so
    // Vector3d(rng.Gaussian(), ...) gave other flights from other compilers. Up, north, east
    // is the order GCC used, so the flights simulated so far stay the same.
    const double up = rng.Gaussian(o.vacc_m);
    const double north = rng.Gaussian(o.hacc_m);
    const double east = rng.Gaussian(o.hacc_m);
    const Eigen::Vector3d noise(east, north, up);
    const double since_start = NsToSeconds(t_g - first);
    bool dropped = false;
    for (size_t i = 0; i + 1 < o.dropouts.size(); i += 2)
      dropped = dropped || (since_start >= o.dropouts[i] && since_start < o.dropouts[i + 1]);
    const double outlier_draw = rng.Uniform(), outlier_angle = rng.Uniform(0, 2 * M_PI);
    if (dropped) {
      ++out.dropped;
      continue;
    }
    Eigen::Vector3d p = flight.PoseAt(t_g - t_vg).translation + bias + noise;
    if (outlier_draw < o.outlier_rate) {
      p += o.outlier_m * Eigen::Vector3d(std::cos(outlier_angle), std::sin(outlier_angle), 0);
      ++out.outliers;
    }
    const Geodetic g = enu.Reverse(p);
    GpsFix fix;
    fix.t_g_ns = t_g;
    fix.lat_deg = g.lat_deg;
    fix.lon_deg = g.lon_deg;
    fix.alt_m = g.alt_m;
    fix.alt_ref = AltitudeReference::kEllipsoid;
    fix.hacc_m = o.hacc_m;
    fix.vacc_m = o.vacc_m;
    fix.rel_alt_m = p.z();
    fix.source_line = k + 1;
    out.fixes.push_back(fix);
  }
  return out;
}

}  // namespace orthofuse
