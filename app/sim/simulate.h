#pragma once

#include <string>
#include <vector>

namespace orthofuse {

// `orthofuse simulate --out DIR [--scenario FILE] [--set key=value ...]`: a flight folder
// over a known world plus its ground truth (truth/poses.csv, truth/ortho.tif,
// truth/scenario.yaml).
struct SimulateArgs {
  std::string out_dir;
  std::string scenario_file;      // YAML scenario; "" = defaults
  std::vector<std::string> sets;  // overrides, "flight.altitude_m=120"
  bool force = false;             // write into a non-empty folder
};
int RunSimulate(const SimulateArgs& args);

}  // namespace orthofuse
