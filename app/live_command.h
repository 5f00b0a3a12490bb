#pragma once

#include "app/live/live_session.h"
#include "app/pipeline/app_config.h"

namespace orthofuse {

// `orthofuse live --video URL --telemetry URL --out SESSION [--camera P] [--seconds N]
// [--idle-stop S]`: maps a flight while it flies (app/live/live_session.h). SIGINT/SIGTERM
// stop the sources and finish the session (final pass, tiles, mosaic.vrt, keyframes.csv,
// sync.json, latency.json); a second signal is left to the default handler (kills).
// Prints the pipeline's events (ConsoleEvents), then frames received/processed/dropped and
// the latency percentiles. Returns 0, or run's codes (4: no georeference, 5: no mosaic).
int RunLive(const LiveRequest& request, const AppConfig& config);

}  // namespace orthofuse
