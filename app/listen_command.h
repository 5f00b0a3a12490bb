#pragma once

#include <string>

namespace orthofuse {

// `orthofuse listen [--video URL] [--telemetry URL] [--seconds N] [--snapshot FILE]`: opens
// the live inputs as `live` would (core/live_video_source.h, gps_sync/telemetry_source.h)
// and prints once a second what arrives — frame rate, size, drops, reopens; fix rate, the
// last position and its age, rejected packets, and the median of t_g − arrival (the
// telemetry's latency plus the offset of this computer's clock to GPS time) — so that a
// link can be checked before a flight (docs/live.md). Ends after --seconds (0: until
// Ctrl-C). --snapshot writes the last frame received (PNG/JPEG by extension). Returns 0
// when every requested input delivered something, 1 otherwise.
struct ListenArgs {
  std::string video_url;
  std::string telemetry_url;
  std::string format = "auto";  // telemetry: auto, nmea, mavlink
  double seconds = 0.0;
  std::string snapshot;
  bool realtime = false;        // a video file: at its own rate
};
int RunListen(const ListenArgs& args);

}  // namespace orthofuse
