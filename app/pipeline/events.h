#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <variant>
#include <vector>

#include "blender/mosaic_session.h"
#include "core/base/time.h"
#include "core/geometry/rigid3.h"
#include "core/geometry/sim3.h"

namespace orthofuse {

// What the mapping pipeline tells its front ends (the CLI, a window, a report, a live
// server). Every front end subscribes to the same events; none of them prints from inside
// the pipeline.

// Frames read and tracked so far (every progress_every_frames frames, and at the end).
struct ProgressEvent {
  int64_t frames = 0;        // frames pushed
  int64_t total_frames = -1;  // frames the input holds, -1 when unknown (a stream)
  int64_t keyframes = 0;     // SLAM keyframes (photo mode: photos read)
  int64_t blended = 0;       // keyframes in the mosaic
  double frames_per_s = 0;   // since the first frame, wall clock
  bool final = false;        // the last one, after Finish()
};
// Every frame pushed: its tracking state ("tracking", "lost", ...; photo mode: "photo") and
// the SLAM map it was tracked in.
struct FrameEvent {
  int64_t frame_index = 0;
  TimestampNs t_v_ns = 0;
  std::string state;
  int map_id = 0;
};
// The SLAM's tracking state changed ("tracking", "lost", ...), at frame `frame_index`.
struct TrackingEvent {
  int64_t frame_index = 0;
  TimestampNs t_v_ns = 0;
  std::string state;
  int map_id = 0;
};
// A georeference was published (the sync's `BriefReport()` as text).
struct GeoreferenceEvent {
  int64_t version = 0;
  double t_vg_s = 0;
  double t_vg_sigma_s = 0;  // NaN: not observable
  bool observable = false;
  double residual_rms_m = 0;
  std::map<int, Sim3d> enu_from_local;
  std::string text;
};
// The mosaic started: its level, GSD and EPSG, and the session's ENU origin (WGS84).
struct MosaicStartedEvent {
  double origin_lat_deg = 0, origin_lon_deg = 0, origin_alt_m = 0;
  int level = 0;
  double gsd_m = 0;
  int epsg = 0;
  int64_t keyframes_waiting = 0;
};
// Every 25 keyframes blended: the mosaic's size and the georeference in use.
struct MosaicProgressEvent {
  int64_t blended = 0;
  int64_t tiles = 0;
  double t_vg_s = 0;
  double t_vg_sigma_s = 0;
  bool observable = false;
  double residual_rms_m = 0;
};
// A keyframe was blended (or re-blended): its ground footprint (ENU x-y of the image corners
// on the ground plane; empty when a corner ray misses it) and pose.
struct FootprintEvent {
  int64_t keyframe_id = 0;
  TimestampNs t_v_ns = 0;
  int map_id = 0;
  int64_t order = 0;  // 0-based blend order
  Rigid3d enu_from_cam;
  std::vector<Eigen::Vector2d> corners_in_enu;
};
// A step of the run worth a line on the console ("aligning 18 photos").
struct MilestoneEvent {
  std::string text;
};
// Expected trouble, counted and reported (never an exception across threads).
struct WarningEvent {
  std::string text;
};
// How long a stage took, seconds (wall), at the end.
struct TimingEvent {
  std::string stage;  // "slam", "back end (flight)", "final pass", "total"
  double seconds = 0;
};

using PipelineEvent = std::variant<ProgressEvent, FrameEvent, TrackingEvent, GeoreferenceEvent, MosaicStartedEvent,
                                   MosaicProgressEvent, FootprintEvent, TileEvent, MilestoneEvent, WarningEvent, TimingEvent>;

// A subscriber. Called from the pipeline's threads (progress and tracking from the thread
// that pushes frames; georeference, mosaic, footprint and tile events from the back-end
// thread), one event at a time (the pipeline serialises the calls): keep it short, never
// block on the pipeline.
using PipelineListener = std::function<void(const PipelineEvent&)>;

}  // namespace orthofuse
