#pragma once

#include <string>

namespace orthofuse {

// `orthofuse gps-from-poses DATASET --out gps.csv`: a GPS log synthesised from a reference
// trajectory, for inputs that have poses but no GPS (the NPU phantom3-village sample): the
// camera centre interpolated at `rate_hz` over the trajectory's span, shifted onto a GPS
// clock t_g = t_v + t_vg, with white Gaussian noise (hacc_m per horizontal axis, vacc_m
// vertical), converted to WGS84 around the dataset's GPS.Origin, written as CSV
// (time,lat,lon,alt,hacc,vacc). Deterministic from the seed. The known t_vg and noise make
// the time sync measurable on real imagery.
struct GpsSynthArgs {
  std::string input;    // NPU dataset folder (config.cfg + trajectory.txt)
  std::string out_csv;
  double t_vg_s = 1.5;
  double rate_hz = 5.0;
  double hacc_m = 2.0;
  double vacc_m = 4.0;
  uint64_t seed = 1;
};
int RunGpsSynth(const GpsSynthArgs& args);

}  // namespace orthofuse
