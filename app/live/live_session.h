#pragma once

// `orthofuse live`: a flight mapped while it flies, from a live video stream and a live
// telemetry stream, through the same MappingPipeline as `run` (app/pipeline).
//
//   LiveRequest request;                 // --video, --telemetry, --out, --camera
//   std::atomic<bool> stop{false};       // set from a signal handler (Ctrl-C)
//   LiveResult r = RunLiveSession(request, config, listener, &stop);
//
// Threads: the caller's thread takes frames from a LiveFrameSource (its reader thread keeps
// only the newest frame: frames the pipeline is too slow for are dropped and counted) and
// pushes them into MappingPipeline::PushFrame, which tracks them in this thread; the
// TelemetrySource's reader thread calls PushGpsFix for every fix (thread-safe); a watcher
// thread ends the input when `stop` is set, after `max_seconds`, or when the video has been
// silent for `idle_stop_s` once it had started. Then the sources are stopped and Finish()
// runs the final pass (tiles, mosaic.vrt, keyframes.csv, sync.json), so a stopped session is
// a finished one.
//
// Latency (per keyframe, from the pipeline's events): arrival → pose is the time from the
// frame's arrival stamp (the live reader's decode) to its FrameEvent (tracked, in PushFrame);
// arrival → tiles on disk is the time to the last TileEvent of the first tile flush after the
// keyframe's first FootprintEvent (the blend that put it in the mosaic). Written to
// SESSION/latency.json with the frame counters.

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "app/pipeline/app_config.h"
#include "app/pipeline/events.h"
#include "app/pipeline/mapping_pipeline.h"
#include "core/sources/live_video_source.h"
#include "gps_sync/telemetry_source.h"

namespace orthofuse {

struct LiveRequest {
  std::string video_url;       // LiveVideoSource URL (udp://0.0.0.0:5600, rtsp://..., /dev/video0, a file)
  std::string telemetry_url;   // TelemetrySource URL (udp://127.0.0.1:14551, tcp://, serial://, gpsd://)
  std::string format = "auto";  // telemetry: "auto", "nmea", "mavlink"
  std::string out_dir;
  std::string camera;          // camera profile name or YAML file ("" = config camera.profile)
  double gsd_m = 0;            // mosaic GSD; 0 = the tile level at the keyframes' median GSD
  bool force = false;          // write into a non-empty folder
  bool realtime = false;       // a video file: at its own frame rate
  bool pts_clock = false;      // t_v from the stream's PTS anchored to arrival (else arrival)
  double max_seconds = 0;      // stop after this long (0: until stopped)
  double idle_stop_s = 0;      // stop when the video has been silent this long after its first frame (0: never)
  int open_timeout_ms = 5000;  // LiveVideoOptions::open_timeout_ms
  int read_timeout_ms = 2000;  // LiveVideoOptions::read_timeout_ms

  // True when the fields are usable; otherwise false with "flag: why" in *reason.
  bool Check(std::string* reason) const;
};

// Percentiles of a set of latencies, seconds.
struct LatencyStats {
  int64_t count = 0;
  double p50_s = 0, p90_s = 0, p95_s = 0, p99_s = 0, max_s = 0;
  static LatencyStats Of(std::vector<double> seconds);
  // "p50 12 ms, p95 30 ms, max 41 ms (120 keyframes)".
  std::string BriefReport() const;
};

struct LiveResult {
  PipelineResult pipeline;
  LiveVideoStats video;
  TelemetryStats telemetry;
  int64_t frames_received = 0;   // decoded by the video reader
  int64_t frames_processed = 0;  // pushed into the pipeline
  int64_t frames_dropped = 0;    // replaced by a newer frame before the pipeline took them
  int64_t fixes_pushed = 0;
  LatencyStats frame_to_pose;        // every frame processed
  LatencyStats keyframe_to_pose;     // keyframes in the mosaic
  LatencyStats keyframe_to_tiles;    // keyframes in the mosaic
  std::string stop_reason;           // "signal", "max-seconds", "video idle", "video ended"
  std::string latency_json;          // the path written
};

// Runs the session until stopped (see the top of this file); `listener` hears every pipeline
// event. Throws InputError for a bad URL, camera or session folder before anything runs.
LiveResult RunLiveSession(const LiveRequest& request, const AppConfig& config, PipelineListener listener,
                          const std::atomic<bool>* stop);

}  // namespace orthofuse
