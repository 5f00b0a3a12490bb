#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <vector>

#include "core/slam/orb_extractor.h"
#include "core/geometry/rigid3.h"
#include "core/base/time.h"

namespace orthofuse {

// The SLAM map: keyframes, map points and the covisibility between keyframes, in one local
// frame per map (arbitrary scale until the georeference fixes it). A restarted map after a
// tracking loss gets a new map_id; its keyframes and points live in the same SlamMap object
// but never observe each other's points.
//
// Thread-safety: the tracker (frame thread) and the local mapper (its own thread) share one
// SlamMap. Every access goes through `mutex()`: hold it for reads and writes, keep the
// critical sections short (copy what you need, optimise outside, write back under the lock).

struct SlamKeyframe {
  int64_t id = 0;
  int map_id = 0;
  int64_t frame_index = -1;   // index of the frame it was made from
  TimestampNs t_ns = 0;       // video clock
  Rigid3d cam_from_world;     // in its map's local frame
  FrameFeatures features;     // working-image keypoints and descriptors
  std::vector<int64_t> point_ids;  // per keypoint: the map point it observes, or -1
  cv::Mat image;              // the original frame (BGR), for the mapping back end
  bool bad = false;           // culled
  // Covisibility: other keyframe id -> number of shared map points (>= 1).
  std::map<int64_t, int> covisibility;

  Rigid3d world_from_cam() const { return cam_from_world.Inverse(); }
  Eigen::Vector3d Centre() const { return cam_from_world.Inverse().translation; }
};

struct MapPoint {
  int64_t id = 0;
  int map_id = 0;
  Eigen::Vector3d p_in_world = Eigen::Vector3d::Zero();
  cv::Mat descriptor;                  // 1 x 32 CV_8U: the most representative observation's
  std::map<int64_t, int> observations;  // keyframe id -> keypoint index
  Eigen::Vector3d view_direction = Eigen::Vector3d::UnitZ();  // mean unit ray towards the cameras
  double min_distance = 0, max_distance = 0;  // scale-invariance range (ORB-SLAM)
  int64_t first_keyframe = 0;
  int visible = 1;  // frames in which it was predicted to be seen
  int found = 1;    // and actually matched
  bool bad = false;
  // The observations changed since `descriptor` was chosen (UpdatePointGeometry recomputes
  // it only then: the choice depends on the observations alone).
  bool descriptor_stale = true;
};

class SlamMap {
 public:
  std::mutex& mutex() const { return mutex_; }

  // All of the following require the mutex to be held by the caller.
  int64_t NewKeyframeId() { return next_keyframe_id_++; }
  int64_t NewPointId() { return next_point_id_++; }
  SlamKeyframe* AddKeyframe(std::unique_ptr<SlamKeyframe> kf);
  MapPoint* AddPoint(std::unique_ptr<MapPoint> point);
  SlamKeyframe* keyframe(int64_t id);  // nullptr when unknown
  MapPoint* point(int64_t id);         // nullptr when unknown
  const std::map<int64_t, std::unique_ptr<SlamKeyframe>>& keyframes() const { return keyframes_; }
  const std::map<int64_t, std::unique_ptr<MapPoint>>& points() const { return points_; }
  // Points not bad (bad ones stay in points() until PurgeBadPoints()).
  int64_t num_good_points() const { return static_cast<int64_t>(points_.size() - bad_points_.size()); }

  // Records that keyframe `kf_id`'s keypoint `kp` observes point `point_id` (both sides) and
  // updates the covisibility of the keyframes seeing it.
  void AddObservation(int64_t kf_id, int kp, int64_t point_id);
  // Removes that observation (both sides); a point left with < 2 observations is made bad.
  void EraseObservation(int64_t kf_id, int64_t point_id);
  // Marks a point bad and removes it from every keyframe; it stays in points() (bad) so that
  // references held elsewhere stay valid until Purge().
  void ErasePoint(int64_t point_id);
  // Marks a keyframe bad (culled): its observations are removed from its points.
  void EraseKeyframe(int64_t kf_id);
  // Merges point `from` into `to`: every keyframe that saw `from` (and not `to`) now sees
  // `to` through the same keypoint; `from` is made bad.
  void ReplacePoint(int64_t from, int64_t to);
  // Drops bad points from storage.
  void PurgeBadPoints();

  // Recomputes a point's descriptor (the observation with the least median distance to the
  // others; only when its observations changed since the last time), its view direction and
  // distance range from its observations.
  void UpdatePointGeometry(int64_t point_id);

  // Up to n keyframes with the most shared points with `kf_id`, best first (not bad).
  std::vector<int64_t> BestCovisible(int64_t kf_id, int n) const;
  // Keyframes of map `map_id` sorted by id, not bad.
  std::vector<int64_t> KeyframesOfMap(int map_id) const;
  // Median depth of a keyframe's points in its camera (1 when it has none).
  double MedianDepth(int64_t kf_id) const;
  // Number of a keyframe's points that at least `min_observations` keyframes observe.
  int TrackedPoints(int64_t kf_id, int min_observations) const;

 private:
  void RecountCovisibility(int64_t kf_id);

  mutable std::mutex mutex_;
  int64_t next_keyframe_id_ = 0;
  int64_t next_point_id_ = 0;
  std::map<int64_t, std::unique_ptr<SlamKeyframe>> keyframes_;
  std::map<int64_t, std::unique_ptr<MapPoint>> points_;
  std::vector<int64_t> bad_points_;  // made bad since the last PurgeBadPoints()
  // Direct lookup by id for ids in [0, kMaxIndexedId) (ids are handed out in sequence):
  // keyframe() and point() are the map's hottest calls; other ids go through the maps.
  static constexpr int64_t kMaxIndexedId = int64_t{1} << 26;
  std::vector<SlamKeyframe*> keyframe_index_;
  std::vector<MapPoint*> point_index_;
  const SlamKeyframe* FindKeyframe(int64_t id) const;
  const MapPoint* FindPoint(int64_t id) const;
};

}  // namespace orthofuse
