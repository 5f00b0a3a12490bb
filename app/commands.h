#pragma once

#include <string>
#include <vector>

#include "app/pipeline/app_config.h"

namespace orthofuse {

// `orthofuse info PATH`: what a flight folder, video, photo folder, NPU dataset or GPS log
// contains. Prints to stdout; returns the process exit code. Throws InputError on input
// that cannot be read at all.
struct InfoArgs {
  std::string path;
  std::string camera;    // --camera: profile name or file; overrides the input's camera
  bool system = false;   // --system: libraries, GDAL drivers, GL back ends
  int max_issues = 10;   // how many skipped-record messages to print per file
};
int RunInfo(const InfoArgs& args, const AppConfig& config);

// `orthofuse config [--check FILE]`: validates a configuration file (or the defaults) and
// prints the values in effect.
struct ConfigArgs {
  std::string file;  // "" = built-in defaults
};
int RunConfig(const ConfigArgs& args);

}  // namespace orthofuse
