#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/slam/bundle_adjuster.h"
#include "core/geometry/camera.h"
#include "core/base/config.h"
#include "core/slam/feature_matcher.h"
#include "core/sources/frame_source.h"
#include "core/slam/keyframe_message.h"
#include "core/slam/orb_extractor.h"
#include "core/geometry/timed_pose.h"
#include "core/slam/two_view_initializer.h"

namespace orthofuse {

// The monocular feature SLAM (ORB-SLAM style, tuned for downward-looking aerial video):
// frames in, keyframes with local poses and map points out.
//
//   Slam slam(camera, SlamOptions());
//   while (source->Next(&frame)) {
//     slam.Track(frame);
//     for (KeyframeMessage& m : slam.TakeMessages()) backend.Handle(m);
//   }
//   slam.Finish();                       // drains the local mapper
//   for (KeyframeMessage& m : slam.TakeMessages()) backend.Handle(m);
//
// Threads: Track() runs in the caller's thread at frame rate (undistort + downscale, ORB,
// motion prediction, projection matching, pose-only optimisation, keyframe decision); the
// local mapper (triangulation, fusion, local BA, culling) runs in a thread of its own, fed by
// a bounded keyframe queue (back-pressure: replay never drops keyframes). With
// `deterministic` the mapper runs inline after each keyframe, so the same input gives the
// same keyframes (tests). Track/Finish are called from one thread; TakeMessages,
// SetBaExtensionFactory, SetPositionPredictor and Stats are thread-safe.

enum class TrackingState { kNoImages, kInitializing, kTracking, kLost };
const char* ToString(TrackingState state);

struct SlamOptions {
  int working_max_side = 960;          // frames are downscaled so the longest side is at most this, [160, 4096]
  OrbOptions orb;                      // features per frame
  OrbOptions orb_init = [] {           // features while initialising (more: ORB-SLAM doubles them)
    OrbOptions o;
    o.num_features = 3000;
    return o;
  }();
  MatchOptions match;
  TwoViewOptions init;
  double init_window_px = 150.0;       // initialisation search window around the same pixel, (0, 1000]
  int init_min_matches = 100;          // below this the reference frame is replaced, >= 8
  double track_radius_px = 15.0;       // projection search radius (times the level scale), first pass, > 0
  double track_wide_radius_px = 60.0;  // second chance with a wider window, > 0
  double refine_radius_px = 4.0;       // local-map pass after the first pose, > 0
  int min_tracked_inliers = 30;        // fewer inliers after the local-map pass: tracking failed, >= 6
  int local_map_keyframes = 15;        // keyframes whose points form the local map, >= 1
  // Keyframe decision (ORB-SLAM): a new keyframe when fewer than this fraction of the
  // reference keyframe's well-observed points is tracked, or the last keyframe is older
  // than keyframe_max_interval_s, or fewer than 3 x min_tracked_inliers inliers are left.
  double keyframe_tracked_ratio = 0.8;  // (0, 1]
  double keyframe_max_interval_s = 1.0;  // > 0
  int keyframe_queue = 3;              // keyframes waiting for the mapper before Track() blocks, >= 1
  // A new keyframe waits until fewer than this many are in local mapping, so tracking never
  // runs far ahead of triangulation (1: the previous keyframe's points are always there).
  int max_keyframes_in_mapping = 1;    // >= 1
  int ba_window = 10;                  // keyframes optimised in local BA (the rest that see its points are fixed), >= 2
  int neighbours_for_triangulation = 8;  // covisible keyframes searched for new points, >= 1
  double min_triangulation_parallax_deg = 0.5;  // new points need at least this, >= 0
  bool cull_keyframes = true;          // drop keyframes whose points 90 % of others see 3 times
  double keyframe_redundancy = 0.9;    // (0, 1]
  int relocalisation_candidates = 20;  // recent keyframes tried when lost, >= 1
  int relocalisation_min_inliers = 40; // >= 10
  int lost_frames_before_new_map = 20; // then a new map starts (the georeference joins them), >= 1
  BundleAdjustmentOptions ba;          // local BA
  BundleAdjustmentOptions pose_opt;    // pose-only optimisation in tracking
  // ORB-SLAM's abort: local BA stops early (after ba.min_iterations_before_abort iterations,
  // no second pass) when the tracker is waiting for the mapper, so that mapping time per
  // keyframe does not set the frame rate alone. Threaded mode only.
  bool abort_ba_when_tracker_waits = true;
  bool deterministic = false;          // local mapping inline, single thread
  bool Check(std::string* reason) const;
};

// Loads the `slam` section of the configuration (missing keys keep their defaults).
void LoadSlamOptions(const ConfigNode& slam, SlamOptions* options);

struct SlamStats {
  int64_t frames = 0;
  int64_t frames_tracked = 0;
  int64_t frames_lost = 0;          // frames that were not tracked (including initialising)
  int64_t frames_backfilled = 0;    // of frames_tracked: seen while initialising, tracked once the map existed
  int64_t frames_tracked_backwards = 0;  // of frames_backfilled: before the first keyframe, tracked back from it
  int64_t relocalisations = 0;
  int64_t maps = 0;                 // maps started (1 + resets after losses)
  int64_t keyframes = 0;            // made
  int64_t keyframes_culled = 0;
  int64_t points = 0;               // alive now
  int64_t local_ba_runs = 0;
  double median_track_ms = 0;       // Track() per frame, median
  double median_mapping_ms = 0;     // per keyframe, median
  std::string BriefReport() const;
};

// A source of extra BA residuals (the GPS alignment term): called by the mapper for each
// local BA with the map id and the video times of the BA's keyframes (id -> t_v). Returns
// nullptr when there is nothing to add.
using BaExtensionFactory = std::function<std::unique_ptr<BundleAdjustmentExtension>(
    int map_id, const std::map<int64_t, TimestampNs>& keyframe_times)>;
// Where the camera should be at video time t in map `map_id`'s frame (from GPS once the
// georeference exists); false when unknown. Used to pick relocalisation candidates.
using PositionPredictor =
    std::function<bool(int map_id, TimestampNs t_ns, Eigen::Vector3d* p_in_local)>;

class Slam {
 public:
  // `camera` is the frames' camera (any model); the SLAM undistorts into a pinhole working
  // camera. Options must pass Check (throws std::invalid_argument otherwise).
  Slam(const Camera& camera, const SlamOptions& options);
  ~Slam();
  Slam(const Slam&) = delete;
  Slam& operator=(const Slam&) = delete;

  // Processes one frame; returns the state after it.
  TrackingState Track(const Frame& frame);
  // Waits until the mapper has processed every queued keyframe and stops it. Track must not
  // be called afterwards.
  void Finish();
  // Messages (new, updated, culled keyframes) produced since the last call, in order.
  std::vector<KeyframeMessage> TakeMessages();

  void SetBaExtensionFactory(BaExtensionFactory factory);
  void SetPositionPredictor(PositionPredictor predictor);

  SlamStats Stats() const;
  TrackingState state() const;
  // The map frames are tracked in now (a new map starts after tracking is lost for good).
  // Call from the thread that calls Track.
  int current_map_id() const;
  // The working camera: pinhole, undistorted, at the working resolution.
  const PinholeIntrinsics& working_intrinsics() const;
  // Every keyframe's current pose (world_from_cam, local frame) with its map id, by time.
  std::vector<std::pair<int, TimedPose>> KeyframePoses() const;
  // Every tracked frame's pose (relative to its reference keyframe, as ORB-SLAM stores
  // them, so BA corrections carry over), by time.
  std::vector<std::pair<int, TimedPose>> FramePoses() const;

  class Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace orthofuse
