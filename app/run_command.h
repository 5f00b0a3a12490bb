#pragma once

#include "app/pipeline/app_config.h"
#include "app/pipeline/flight_replay.h"

namespace orthofuse {

// `orthofuse run FLIGHT --out SESSION [--gps LOG] [--camera PROFILE] ...`: replays a recorded
// flight through the mapping pipeline (app/pipeline/flight_replay.h), printing its events.
// Returns the exit code (core/base/exit_codes.h).
int RunRun(const ReplayRequest& request, const AppConfig& config);

}  // namespace orthofuse
