#pragma once

// A recorded or simulated flight replayed as a live drone would send it: its frames as an
// H.264 MPEG-TS stream (core/video_streamer.h) and its GPS log as NMEA or MAVLink datagrams
// (gps_sync/telemetry_sender.h), each at the flight's own clock. `orthofuse stream` is a
// thin wrapper; tests call StreamFlight directly.
//
// The clock. Frames are sent at their t_v, fixes at the video instant they belong to,
// t_g - t_vg, both scaled by 1/speed from a common start (the earlier of the first frame
// and the first fix, but at most lead_s before the first frame). The fixes' own times are
// moved onto this computer's wall clock keeping the true t_vg: a fix of video instant x
// says t_g' = wall(x) + t_vg, where wall(x) is the wall-clock time at which frame x is
// sent. So a receiver sees t_g' - arrival(frame) = t_vg - (the video's latency from
// StreamFlight's write to its own decode). keep_gps_time sends the log's times unchanged.

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "app/pipeline/app_config.h"
#include "core/base/time.h"

namespace orthofuse {

// What to stream where. Plain data.
struct FlightStreamOptions {
  std::string flight;          // flight folder (simulate's output), frame folder, NPU dataset, video
  std::string video_url;       // ffmpeg output for the video ("" = no video)
  std::string telemetry_url;   // udp://IPv4:PORT for the telemetry ("" = none)
  std::string format = "nmea"; // "nmea" or "mavlink"
  int mavlink_version = 2;
  double speed = 1.0;          // playback speed (0.1 .. 10)
  std::string gps;             // GPS log (default: the flight's log with the most fixes)
  // The true offset t_g - t_v, seconds. Default: truth/scenario.yaml's t_vg_flight_clock_s
  // (simulated flights), else the median t_g - t_v of the fixes that carry a video time
  // (DJI SRT), else 0 (with a warning).
  std::optional<double> t_vg_s;
  bool keep_gps_time = false;  // send the log's own fix times instead of re-based ones
  double lead_s = 5.0;         // telemetry may start this long before the first frame
  // A frame that could only be sent later than this behind its time is skipped (a live
  // link does not catch up); counted in FlightStreamStats::frames_late.
  double max_late_s = 0.25;
  int64_t max_frames = 0;      // stop after this many frames (0: all)
  int bitrate_kbps = 0;        // 0: constant quality
  // Outages, to test a receiver: [start, start + duration) in seconds of flight time after
  // the first frame (before speed scaling). Nothing of that stream is sent meanwhile (the
  // video's ffmpeg keeps running, so the receiver sees silence, then the stream resuming).
  struct Outage {
    double start_s = 0.0;
    double duration_s = 0.0;
  };
  std::vector<Outage> video_outages;
  std::vector<Outage> telemetry_outages;

  // True when every field is in range; otherwise false with "field: why" in *reason.
  bool Check(std::string* reason) const;
};

// What was sent.
struct FlightStreamStats {
  int64_t frames = 0;          // frames in the flight (after max_frames)
  int64_t frames_sent = 0;
  int64_t frames_late = 0;     // skipped for being more than max_late_s late
  double max_lateness_s = 0.0; // the latest a sent frame was written, seconds
  int64_t frames_in_outage = 0;  // not sent: inside a video outage
  int64_t fixes_sent = 0;
  int64_t fixes_in_outage = 0;   // not sent: inside a telemetry outage
  double t_vg_s = 0.0;         // the offset used
  std::string t_vg_source;     // where it came from ("--t-vg", "truth/scenario.yaml", ...)
  std::string gps_path;        // the log sent ("" without telemetry)
  int width = 0, height = 0;
  double fps = 0.0;
  double duration_s = 0.0;     // wall time of the stream
  bool stopped = false;        // ended by *stop rather than at the end of the flight
  std::string video_error;     // ffmpeg's failure, "" when none

  std::string BriefReport() const;
};

// Streams the flight; returns when it has all been sent or *stop becomes true (checked
// every few ms). Throws InputError for a flight, log or URL that cannot be used, before
// anything is sent.
FlightStreamStats StreamFlight(const FlightStreamOptions& options, const AppConfig& config,
                               const std::atomic<bool>* stop = nullptr);

// "START:DURATION" texts (seconds) as outages; throws InputError naming `flag` and the text.
std::vector<FlightStreamOptions::Outage> ParseOutages(const std::string& flag,
                                                      const std::vector<std::string>& texts);

}  // namespace orthofuse
