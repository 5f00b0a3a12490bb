#pragma once

#include <string>
#include <vector>

#include "app/live/flight_streamer.h"
#include "app/pipeline/app_config.h"

namespace orthofuse {

// `orthofuse stream FLIGHT --video udp://127.0.0.1:5600 --telemetry udp://127.0.0.1:14551
// [--format nmea|mavlink] [--speed X]`: plays a flight folder as a live drone would send it
// (app/flight_streamer.h), until its end or Ctrl-C (SIGINT/SIGTERM stop it within a frame).
// Prints what was sent. Returns the exit code (0; 1 when ffmpeg failed).
struct StreamArgs {
  FlightStreamOptions options;
};
int RunStream(const StreamArgs& args, const AppConfig& config);

}  // namespace orthofuse
