#pragma once

// Internal to the SLAM (core/slam_system.cc, slam_tracking.cc, local_mapper.cc): the
// implementation class shared by the three files. Not part of the public API.

#include <glog/logging.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "core/base/median.h"
#include "core/base/bounded_queue.h"
#include "core/slam/slam_map.h"
#include "core/slam/slam_system.h"

namespace orthofuse {

namespace slam_internal {

constexpr int kNoPoint = -1;

// A frame as the tracker sees it.
struct WorkingFrame {
  int64_t index = -1;
  TimestampNs t_ns = 0;
  FrameFeatures features;
  cv::Mat image;  // original BGR, kept for a keyframe
  Rigid3d cam_from_world;
  std::vector<int64_t> point_ids;  // per keypoint
};

// A local-map point copied out of the map for matching without the lock.
struct PointCopy {
  int64_t id = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  cv::Mat descriptor;
  double min_distance = 0, max_distance = 0;
  Eigen::Vector3d view_direction = Eigen::Vector3d::UnitZ();
};

// The copy of `mp` (the descriptor shares its row: copies are taken under the map's lock).
inline PointCopy CopyOf(const MapPoint& mp) {
  return {mp.id, mp.p_in_world, mp.descriptor, mp.min_distance, mp.max_distance, mp.view_direction};
}

// A thread that runs one job at a time for the caller, who waits for it: local BA's Ceres
// solve. Ceres allocates ~30 000 small objects per solve (residual blocks, the block
// structure's rows); on the mapper thread they land between the map's long-lived points and
// observations, in a heap that fragments as the flight goes on, and the same solve became
// 2-4x slower by the end of phantom3-village. glibc gives this thread a malloc arena of its
// own, which holds nothing between solves.
class SolverThread {
 public:
  SolverThread();
  ~SolverThread();
  SolverThread(const SolverThread&) = delete;
  SolverThread& operator=(const SolverThread&) = delete;
  // Runs `job` on the thread and returns when it is done, with the job's thread CPU ms.
  double Run(const std::function<void()>& job);

 private:
  void Loop();
  std::mutex mutex_;
  std::condition_variable cv_;
  const std::function<void()>* job_ = nullptr;
  bool done_ = false;
  bool stop_ = false;
  double cpu_ms_ = 0.0;
  std::thread thread_;  // last: started once the fields above exist
};

inline int PredictLevel(double distance, double max_distance, const FrameFeatures& f) {
  const int levels = static_cast<int>(f.level_scale.size());
  if (levels <= 1 || distance <= 0 || max_distance <= 0) return 0;
  const double log_scale = std::log(f.level_scale[1]);
  int level = static_cast<int>(std::ceil(std::log(max_distance / distance) / log_scale));
  return std::clamp(level, 0, levels - 1);
}

}  // namespace slam_internal

using slam_internal::kNoPoint;
using slam_internal::CopyOf;
using slam_internal::PointCopy;
using slam_internal::SolverThread;
using slam_internal::PredictLevel;
using slam_internal::WorkingFrame;

class Slam::Impl {
 public:
  Impl(const Camera& camera, const SlamOptions& options);
  ~Impl();

  TrackingState Track(const Frame& frame);
  void Finish();
  std::vector<KeyframeMessage> TakeMessages();

  SlamOptions options_;
  Camera camera_;
  Camera working_camera_;
  PinholeIntrinsics K_;
  cv::Mat undistort_x_, undistort_y_;
  bool needs_undistort_ = false;
  OrbExtractor extractor_;
  OrbExtractor init_extractor_;

  SlamMap map_;
  TrackingState state_ = TrackingState::kNoImages;
  int map_id_ = 0;

  // Tracking state (frame thread only).
  std::optional<WorkingFrame> init_ref_;
  int64_t frames_since_init_ref_ = 0;
  // Frames seen while this map initialised (oldest first), tracked against the map once it
  // exists (BackfillInitFrames); at most kMaxInitBacklog, the newest kept, of which the
  // newest kMaxInitBacklogImages keep their image (to become keyframes), the others only
  // their features.
  std::vector<WorkingFrame> init_backlog_;
  static constexpr size_t kMaxInitBacklog = 120;
  static constexpr size_t kMaxInitBacklogImages = 40;
  WorkingFrame last_frame_;
  bool have_last_ = false;
  Rigid3d velocity_;  // cam_from_world_now * world_from_cam_last
  TimestampNs velocity_dt_ns_ = 0;  // the time between the two frames of velocity_
  bool have_velocity_ = false;
  int64_t ref_kf_ = -1;
  int64_t last_kf_ = -1;
  TimestampNs last_kf_t_ = 0;
  int64_t frames_lost_in_a_row_ = 0;

  // Frame poses relative to a reference keyframe (frame thread writes, readers lock).
  mutable std::mutex frame_poses_mutex_;
  struct FramePose {
    int map_id;
    TimestampNs t;
    int64_t ref_kf;
    Rigid3d cam_from_ref;
  };
  std::vector<FramePose> frame_poses_;

  // Mapper thread.
  BoundedQueue<int64_t> keyframe_queue_;
  std::thread mapper_;
  std::mutex idle_mutex_;
  std::condition_variable idle_cv_;
  int64_t keyframes_pending_ = 0;  // pushed and not yet processed
  int64_t keyframes_mapped_ = 0;   // processed by the mapper thread (0 in deterministic mode)
  // Set by the tracker while it waits for the mapper, cleared when it stops waiting; local BA
  // polls it (options_.abort_ba_when_tracker_waits). The one field two threads share outside
  // a lock: a flag, as ORB-SLAM's abort is.
  std::atomic<bool> ba_abort_{false};
  std::vector<int64_t> recent_points_;  // points created in recent keyframes (mapper only)
  std::unique_ptr<SolverThread> ba_thread_;  // local BA's solves (made by the first one)

  // Hooks.
  mutable std::mutex hooks_mutex_;
  BaExtensionFactory ba_factory_;
  PositionPredictor predictor_;

  // Outbox.
  std::mutex messages_mutex_;
  std::vector<KeyframeMessage> messages_;

  // Stats.
  mutable std::mutex stats_mutex_;
  SlamStats stats_;
  std::vector<double> track_ms_;
  std::vector<double> mapping_ms_;

  bool finished_ = false;

  WorkingFrame Prepare(const Frame& frame, bool for_init);
  void Initialize(WorkingFrame frame);
  bool CreateInitialMap(const WorkingFrame& ref, WorkingFrame* cur,
                        const std::vector<std::pair<int, int>>& matches, const TwoViewResult& result);
  bool TrackFrame(WorkingFrame* frame);
  // The constant-velocity prediction of `frame`'s pose, scaled to its time since the last
  // frame (frame lists such as NPU keyframes are irregularly spaced).
  Rigid3d PredictPose(const WorkingFrame& frame) const;
  // The map points the last frame matched, plus (when the last frame became a keyframe)
  // those the mapper has since triangulated or fused into that keyframe.
  std::vector<PointCopy> LastFramePoints();
  int MatchAndOptimise(WorkingFrame* frame, const std::vector<PointCopy>& points, double radius,
                       const Rigid3d& start, bool keep_existing);
  std::vector<PointCopy> LocalMapPoints(const WorkingFrame& frame, int64_t* best_kf);
  bool Relocalise(WorkingFrame* frame, const std::vector<int64_t>& candidates);
  std::vector<int64_t> RelocalisationCandidates(const WorkingFrame& frame);
  bool NeedKeyframe(const WorkingFrame& frame, int inliers);
  void MakeKeyframe(const WorkingFrame& frame);
  void RecordFramePose(const WorkingFrame& frame);
  // A tracked frame becomes the last frame: the constant velocity from the previous one,
  // its recorded pose.
  void AcceptTrackedFrame(WorkingFrame frame);
  // Initialisation: keeps a frame that did not make the map for BackfillInitFrames.
  void KeepForBackfill(WorkingFrame frame);
  // Once the map of the initial keyframes kf0 (frame `ref`) and kf1 (frame `cur`) exists:
  // records kf0's frame pose, tracks the backlog frames between the two
  // (TrackBetweenInitKeyframes) and those before kf0 (TrackBackwards), and returns how many
  // frames got a pose. The reference keyframes and velocity are as before; last_frame_ is
  // the backward run's last frame: the caller makes `cur` the last frame.
  int BackfillInitFrames(int64_t kf0, int64_t kf1, const WorkingFrame& ref, const WorkingFrame& cur);
  // Each frame against the two keyframes' points (nearest in time to kf0 first, predicted from
  // the two known poses nearest to it in time); the map is not changed.
  int TrackBetweenInitKeyframes(int64_t kf0, int64_t kf1, const std::vector<WorkingFrame*>& frames);
  // TrackFrame over the frames from `first` (kf0's frame) away from `cur`, nearest first,
  // with the motion model and keyframes as on live video: the map grows back over them.
  // Stops after lost_frames_before_new_map frames in a row fail; restores ref_kf_, last_kf_,
  // last_kf_t_ and clears the velocity.
  int TrackBackwards(int64_t kf0, WorkingFrame first, const WorkingFrame& cur,
                     const std::vector<WorkingFrame*>& frames);

  // Mapper.
  void MapperLoop();
  // Blocks until at most `max_pending` keyframes wait for (or are in) local mapping.
  void WaitForMapper(int64_t max_pending);
  // Keyframes the mapper thread has finished (changes only in threaded mode).
  int64_t KeyframesMapped();
  void ProcessKeyframe(int64_t kf_id);
  void CullRecentPoints(int64_t kf_id);
  int TriangulateNewPoints(int64_t kf_id);
  int FuseWithNeighbours(int64_t kf_id);
  // *solver_cpu_ms: the CPU time of the solve, which runs on ba_thread_.
  std::vector<int64_t> LocalBundleAdjustment(int64_t kf_id, double* solver_cpu_ms);
  std::vector<int64_t> CullKeyframes(int64_t kf_id);
  KeyframeMessage MessageFor(const SlamKeyframe& kf, KeyframeMessage::Kind kind);
  void Emit(std::vector<KeyframeMessage> messages);
};

}  // namespace orthofuse
