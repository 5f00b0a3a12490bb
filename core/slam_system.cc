#include "core/slam_system.h"

#include <glog/logging.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <unordered_map>
#include <unordered_set>

#include "core/bounded_queue.h"
#include "core/slam_map.h"

namespace orthofuse {

const char* ToString(TrackingState state) {
  switch (state) {
    case TrackingState::kNoImages: return "no images";
    case TrackingState::kInitializing: return "initialising";
    case TrackingState::kTracking: return "tracking";
    case TrackingState::kLost: return "lost";
  }
  return "?";
}

bool SlamOptions::Check(std::string* reason) const {
  auto fail = [&](const std::string& why) {
    if (reason) *reason = why;
    return false;
  };
  if (working_max_side < 160 || working_max_side > 4096) return fail("working_max_side: must be in [160, 4096]");
  std::string sub;
  // The YAML keys of the slam section name the ORB fields differently (LoadSlamOptions):
  // the reason names the key, so that the configuration error points at the right line.
  auto orb_key = [](const std::string& why, const std::string& features_key) {
    if (why.rfind("num_features", 0) == 0) return features_key + why.substr(12);
    if (why.rfind("num_levels", 0) == 0) return "pyramid_levels" + why.substr(10);
    return "orb." + why;
  };
  if (!orb.Check(&sub)) return fail(orb_key(sub, "features"));
  if (!orb_init.Check(&sub)) return fail(orb_key(sub, "init_features"));
  if (!match.Check(&sub)) return fail("match." + sub);
  if (!init.Check(&sub)) return fail("init." + sub);
  if (!ba.Check(&sub)) return fail("ba." + sub);
  if (!pose_opt.Check(&sub)) return fail("pose_opt." + sub);
  if (!(init_window_px > 0 && init_window_px <= 1000)) return fail("init_window_px: must be in (0, 1000]");
  if (init_min_matches < 8) return fail("init_min_matches: must be >= 8");
  if (!(track_radius_px > 0)) return fail("track_radius_px: must be > 0");
  if (!(track_wide_radius_px > 0)) return fail("track_wide_radius_px: must be > 0");
  if (!(refine_radius_px > 0)) return fail("refine_radius_px: must be > 0");
  if (min_tracked_inliers < 6) return fail("min_tracked_inliers: must be >= 6");
  if (local_map_keyframes < 1) return fail("local_map_keyframes: must be >= 1");
  if (!(keyframe_tracked_ratio > 0 && keyframe_tracked_ratio <= 1)) return fail("keyframe_tracked_ratio: must be in (0, 1]");
  if (!(keyframe_max_interval_s > 0)) return fail("keyframe_max_interval_s: must be > 0");
  if (keyframe_queue < 1) return fail("keyframe_queue: must be >= 1");
  if (max_keyframes_in_mapping < 1) return fail("max_keyframes_in_mapping: must be >= 1");
  if (ba_window < 2) return fail("ba_window: must be >= 2");
  if (neighbours_for_triangulation < 1) return fail("neighbours_for_triangulation: must be >= 1");
  if (!(min_triangulation_parallax_deg >= 0)) return fail("min_triangulation_parallax_deg: must be >= 0");
  if (!(keyframe_redundancy > 0 && keyframe_redundancy <= 1)) return fail("keyframe_redundancy: must be in (0, 1]");
  if (relocalisation_candidates < 1) return fail("relocalisation_candidates: must be >= 1");
  if (relocalisation_min_inliers < 10) return fail("relocalisation_min_inliers: must be >= 10");
  if (lost_frames_before_new_map < 1) return fail("lost_frames_before_new_map: must be >= 1");
  return true;
}

void LoadSlamOptions(const ConfigNode& slam, SlamOptions* o) {
  slam.Get("working_max_side", &o->working_max_side);
  slam.Get("features", &o->orb.num_features);
  slam.Get("init_features", &o->orb_init.num_features);
  slam.Get("pyramid_levels", &o->orb.num_levels);
  o->orb_init.num_levels = o->orb.num_levels;
  slam.Get("init_window_px", &o->init_window_px);
  slam.Get("init_min_parallax_deg", &o->init.min_parallax_deg);
  slam.Get("track_radius_px", &o->track_radius_px);
  slam.Get("min_tracked_inliers", &o->min_tracked_inliers);
  slam.Get("keyframe_tracked_ratio", &o->keyframe_tracked_ratio);
  slam.Get("keyframe_max_interval_s", &o->keyframe_max_interval_s);
  slam.Get("ba_window", &o->ba_window);
  slam.Get("cull_keyframes", &o->cull_keyframes);
  slam.Get("lost_frames_before_new_map", &o->lost_frames_before_new_map);
  slam.Get("deterministic", &o->deterministic);
  slam.Validate(*o);
}

std::string SlamStats::BriefReport() const {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(1);
  s << "SLAM: " << frames_tracked << "/" << frames << " frames tracked, " << keyframes << " keyframes ("
    << keyframes_culled << " culled), " << points << " points, " << maps << " map(s), "
    << relocalisations << " relocalisation(s); track " << median_track_ms << " ms/frame, mapping "
    << median_mapping_ms << " ms/keyframe (medians)";
  return s.str();
}

namespace {

constexpr int kNoPoint = -1;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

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


int PredictLevel(double distance, double max_distance, const FrameFeatures& f) {
  const int levels = static_cast<int>(f.level_scale.size());
  if (levels <= 1 || distance <= 0 || max_distance <= 0) return 0;
  const double log_scale = std::log(f.level_scale[1]);
  int level = static_cast<int>(std::ceil(std::log(max_distance / distance) / log_scale));
  return std::clamp(level, 0, levels - 1);
}

}  // namespace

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
  WorkingFrame last_frame_;
  bool have_last_ = false;
  Rigid3d velocity_;  // cam_from_world_now * world_from_cam_last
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
  std::vector<int64_t> recent_points_;  // points created in recent keyframes (mapper only)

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
  int MatchAndOptimise(WorkingFrame* frame, const std::vector<PointCopy>& points, double radius,
                       const Rigid3d& start, bool keep_existing);
  std::vector<PointCopy> LocalMapPoints(const WorkingFrame& frame, int64_t* best_kf);
  bool Relocalise(WorkingFrame* frame, const std::vector<int64_t>& candidates);
  std::vector<int64_t> RelocalisationCandidates(const WorkingFrame& frame);
  bool NeedKeyframe(const WorkingFrame& frame, int inliers);
  void MakeKeyframe(const WorkingFrame& frame);
  void RecordFramePose(const WorkingFrame& frame);

  // Mapper.
  void MapperLoop();
  // Blocks until at most `max_pending` keyframes wait for (or are in) local mapping.
  void WaitForMapper(int64_t max_pending);
  void ProcessKeyframe(int64_t kf_id);
  void CullRecentPoints(int64_t kf_id);
  int TriangulateNewPoints(int64_t kf_id);
  int FuseWithNeighbours(int64_t kf_id);
  std::vector<int64_t> LocalBundleAdjustment(int64_t kf_id);
  std::vector<int64_t> CullKeyframes(int64_t kf_id);
  KeyframeMessage MessageFor(const SlamKeyframe& kf, KeyframeMessage::Kind kind);
  void Emit(std::vector<KeyframeMessage> messages);
};

Slam::Impl::Impl(const Camera& camera, const SlamOptions& options)
    : options_(options),
      camera_(camera),
      extractor_(options.orb),
      init_extractor_(options.orb_init),
      keyframe_queue_(static_cast<size_t>(options.keyframe_queue)) {
  const double scale =
      std::min(1.0, static_cast<double>(options.working_max_side) / std::max(camera.width(), camera.height()));
  const int w = std::max(1, static_cast<int>(std::lround(camera.width() * scale)));
  const int h = std::max(1, static_cast<int>(std::lround(camera.height() * scale)));
  working_camera_ = camera.PinholeEquivalent().Scaled(w, h);
  K_ = PinholeIntrinsics{working_camera_.fx(), working_camera_.fy(), working_camera_.cx(), working_camera_.cy()};
  needs_undistort_ = camera.model() != CameraModel::kPinhole;
  if (needs_undistort_) {
    // For each working pixel, the pixel of the original image that sees the same ray.
    undistort_x_.create(h, w, CV_32F);
    undistort_y_.create(h, w, CV_32F);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const Eigen::Vector3d ray = working_camera_.Unproject(Eigen::Vector2d(x, y));
        const Eigen::Vector2d src = camera.Project(ray);
        undistort_x_.at<float>(y, x) = static_cast<float>(src.x());
        undistort_y_.at<float>(y, x) = static_cast<float>(src.y());
      }
    }
  }
  LOG(INFO) << "SLAM working camera " << w << "x" << h << " fx " << K_.fx << " ("
            << (needs_undistort_ ? "undistorted" : "pinhole") << ", " << (options.deterministic ? "deterministic" : "threaded")
            << ")";
  if (!options_.deterministic) mapper_ = std::thread([this] { MapperLoop(); });
}

Slam::Impl::~Impl() { Finish(); }

void Slam::Impl::Finish() {
  if (finished_) return;
  finished_ = true;
  keyframe_queue_.Close();
  if (mapper_.joinable()) mapper_.join();
}

WorkingFrame Slam::Impl::Prepare(const Frame& frame, bool for_init) {
  WorkingFrame out;
  out.index = frame.index;
  out.t_ns = frame.t_v_ns;
  out.image = frame.image;
  cv::Mat gray;
  if (frame.image.channels() == 3) {
    cv::cvtColor(frame.image, gray, cv::COLOR_BGR2GRAY);
  } else {
    gray = frame.image;
  }
  cv::Mat working;
  if (gray.cols != camera_.width() || gray.rows != camera_.height()) {
    // A frame of another size than the camera: scale it to the camera first.
    cv::resize(gray, gray, cv::Size(camera_.width(), camera_.height()), 0, 0, cv::INTER_AREA);
  }
  if (needs_undistort_) {
    cv::Mat src = gray;
    cv::remap(src, working, undistort_x_, undistort_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  } else if (gray.cols != working_camera_.width()) {
    cv::resize(gray, working, cv::Size(working_camera_.width(), working_camera_.height()), 0, 0, cv::INTER_AREA);
  } else {
    working = gray;
  }
  out.features = (for_init ? init_extractor_ : extractor_).Extract(working);
  out.point_ids.assign(out.features.keypoints.size(), kNoPoint);
  return out;
}

TrackingState Slam::Impl::Track(const Frame& frame) {
  const auto start = std::chrono::steady_clock::now();
  const bool initialising = state_ == TrackingState::kNoImages || state_ == TrackingState::kInitializing;
  WorkingFrame wf = Prepare(frame, initialising);
  bool tracked = false;
  if (initialising) {
    Initialize(std::move(wf));
    tracked = state_ == TrackingState::kTracking;
  } else {
    tracked = TrackFrame(&wf);
    if (tracked) {
      frames_lost_in_a_row_ = 0;
      state_ = TrackingState::kTracking;
      if (have_last_) {
        velocity_ = wf.cam_from_world * last_frame_.cam_from_world.Inverse();
        have_velocity_ = true;
      }
      RecordFramePose(wf);
      last_frame_ = std::move(wf);
      have_last_ = true;
    } else {
      state_ = TrackingState::kLost;
      have_velocity_ = false;
      if (++frames_lost_in_a_row_ >= options_.lost_frames_before_new_map) {
        LOG(WARNING) << "SLAM: lost for " << frames_lost_in_a_row_ << " frames; starting map " << map_id_ + 1
                     << " (the georeference joins it to the others)";
        ++map_id_;
        state_ = TrackingState::kInitializing;
        init_ref_.reset();
        have_last_ = false;
        frames_lost_in_a_row_ = 0;
      }
    }
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::lock_guard<std::mutex> lock(stats_mutex_);
  ++stats_.frames;
  if (tracked) {
    ++stats_.frames_tracked;
  } else {
    ++stats_.frames_lost;
  }
  track_ms_.push_back(ms);
  return state_;
}

void Slam::Impl::Initialize(WorkingFrame frame) {
  if (state_ == TrackingState::kNoImages) state_ = TrackingState::kInitializing;
  if (!init_ref_ || static_cast<int>(init_ref_->features.keypoints.size()) < options_.init_min_matches) {
    init_ref_ = std::move(frame);
    frames_since_init_ref_ = 0;
    return;
  }
  ++frames_since_init_ref_;
  const std::vector<std::pair<int, int>> matches =
      MatchInWindow(init_ref_->features, frame.features, options_.init_window_px, options_.match);
  if (static_cast<int>(matches.size()) < options_.init_min_matches) {
    VLOG(1) << "init: " << matches.size() << " matches, new reference frame";
    init_ref_ = std::move(frame);
    frames_since_init_ref_ = 0;
    return;
  }
  std::vector<Eigen::Vector2d> px0, px1;
  px0.reserve(matches.size());
  px1.reserve(matches.size());
  for (const auto& [a, b] : matches) {
    px0.emplace_back(init_ref_->features.keypoints[a].pt.x, init_ref_->features.keypoints[a].pt.y);
    px1.emplace_back(frame.features.keypoints[b].pt.x, frame.features.keypoints[b].pt.y);
  }
  TwoViewResult result;
  std::string why_not;
  if (!InitializeTwoView(K_, px0, px1, options_.init, &result, &why_not)) {
    VLOG(1) << "init: " << why_not;
    if (frames_since_init_ref_ > 90) {
      init_ref_ = std::move(frame);
      frames_since_init_ref_ = 0;
    }
    return;
  }
  if (CreateInitialMap(*init_ref_, &frame, matches, result)) {
    state_ = TrackingState::kTracking;
    have_velocity_ = false;
    RecordFramePose(frame);
    last_frame_ = std::move(frame);
    have_last_ = true;
    init_ref_.reset();
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.maps;
  }
}

bool Slam::Impl::CreateInitialMap(const WorkingFrame& ref, WorkingFrame* cur,
                                  const std::vector<std::pair<int, int>>& matches,
                                  const TwoViewResult& result) {
  // Both initial keyframes keep the (denser) initialisation features.
  std::vector<int64_t> kf_ids;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    auto kf0 = std::make_unique<SlamKeyframe>();
    kf0->id = map_.NewKeyframeId();
    kf0->map_id = map_id_;
    kf0->frame_index = ref.index;
    kf0->t_ns = ref.t_ns;
    kf0->cam_from_world = Rigid3d::Identity();
    kf0->features = ref.features;
    kf0->point_ids.assign(ref.features.keypoints.size(), kNoPoint);
    kf0->image = ref.image;
    auto kf1 = std::make_unique<SlamKeyframe>();
    kf1->id = map_.NewKeyframeId();
    kf1->map_id = map_id_;
    kf1->frame_index = cur->index;
    kf1->t_ns = cur->t_ns;
    kf1->cam_from_world = result.cam1_from_cam0;
    kf1->features = cur->features;
    kf1->point_ids.assign(cur->features.keypoints.size(), kNoPoint);
    kf1->image = cur->image;
    const int64_t id0 = kf0->id, id1 = kf1->id;
    map_.AddKeyframe(std::move(kf0));
    map_.AddKeyframe(std::move(kf1));
    for (size_t i = 0; i < result.points_in_cam0.size(); ++i) {
      const auto& [a, b] = matches[result.point_match[i]];
      auto mp = std::make_unique<MapPoint>();
      mp->id = map_.NewPointId();
      mp->map_id = map_id_;
      mp->p_in_world = result.points_in_cam0[i];
      mp->first_keyframe = id1;
      const int64_t pid = mp->id;
      map_.AddPoint(std::move(mp));
      map_.AddObservation(id0, a, pid);
      map_.AddObservation(id1, b, pid);
      map_.UpdatePointGeometry(pid);
    }
    kf_ids = {id0, id1};
  }
  // Global BA of the two views (the first held fixed; the median-depth scale is kept).
  BundleAdjustmentProblem ba;
  ba.intrinsics = K_;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    for (int64_t id : kf_ids) {
      const SlamKeyframe* kf = map_.keyframe(id);
      ba.keyframes.push_back({id, kf->cam_from_world, id == kf_ids[0]});
      for (size_t k = 0; k < kf->point_ids.size(); ++k) {
        if (kf->point_ids[k] < 0) continue;
        const cv::KeyPoint& kp = kf->features.keypoints[k];
        ba.observations.push_back({id, kf->point_ids[k], Eigen::Vector2d(kp.pt.x, kp.pt.y),
                                   kf->features.level_scale[kp.octave]});
      }
    }
    for (const auto& [pid, mp] : map_.points()) {
      if (!mp->bad && mp->map_id == map_id_) ba.points.push_back({pid, mp->p_in_world, false});
    }
  }
  BundleAdjustmentSummary summary;
  std::vector<int> outliers;
  BundleAdjustmentOptions ba_options = options_.ba;
  ba_options.max_iterations = std::max(ba_options.max_iterations, 20);
  SolveBundleAdjustment(ba_options, &ba, nullptr, &summary, &outliers);
  int good = 0;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    for (const BaKeyframe& k : ba.keyframes) map_.keyframe(k.id)->cam_from_world = k.cam_from_world;
    for (const BaPoint& p : ba.points) map_.point(p.id)->p_in_world = p.p_in_world;
    for (int o : outliers) map_.EraseObservation(ba.observations[o].keyframe_id, ba.observations[o].point_id);
    // Rescale so the first keyframe's median depth is 1 after BA as well.
    const double depth = map_.MedianDepth(kf_ids[0]);
    const double s = depth > 0 ? 1.0 / depth : 1.0;
    SlamKeyframe* kf1 = map_.keyframe(kf_ids[1]);
    kf1->cam_from_world.translation *= s;
    for (const auto& [pid, mp] : map_.points()) {
      if (mp->map_id == map_id_) mp->p_in_world *= s;
    }
    good = map_.TrackedPoints(kf_ids[1], 2);
    for (int64_t pid : kf1->point_ids) {
      if (pid >= 0) map_.UpdatePointGeometry(pid);
    }
    if (good < options_.init.min_triangulated / 2) {
      map_.EraseKeyframe(kf_ids[0]);
      map_.EraseKeyframe(kf_ids[1]);
      map_.PurgeBadPoints();
    } else {
      cur->cam_from_world = kf1->cam_from_world;
      cur->point_ids = kf1->point_ids;
    }
  }
  if (good < options_.init.min_triangulated / 2) {
    LOG(INFO) << "SLAM init rejected after BA: " << good << " points left";
    return false;
  }
  LOG(INFO) << "SLAM map " << map_id_ << " initialised from frames " << ref.index << " and " << cur->index << " ("
            << (result.used_homography ? "homography" : "fundamental") << ", " << good << " points, parallax "
            << result.median_parallax_deg << " deg; " << summary.BriefReport() << ")";
  ref_kf_ = kf_ids[1];
  last_kf_ = kf_ids[1];
  last_kf_t_ = cur->t_ns;
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    stats_.keyframes += 2;
  }
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    std::vector<KeyframeMessage> out;
    out.push_back(MessageFor(*map_.keyframe(kf_ids[0]), KeyframeMessage::Kind::kNew));
    out.push_back(MessageFor(*map_.keyframe(kf_ids[1]), KeyframeMessage::Kind::kNew));
    Emit(std::move(out));
  }
  return true;
}

std::vector<PointCopy> Slam::Impl::LocalMapPoints(const WorkingFrame& frame, int64_t* best_kf) {
  std::vector<PointCopy> out;
  std::lock_guard<std::mutex> lock(map_.mutex());
  // Keyframes that see the last frame's points, by count; then their covisible neighbours.
  std::map<int64_t, int> counts;
  for (int64_t pid : frame.point_ids) {
    if (pid < 0) continue;
    const MapPoint* mp = map_.point(pid);
    if (mp == nullptr || mp->bad) continue;
    for (const auto& [kf_id, kp] : mp->observations) {
      (void)kp;
      ++counts[kf_id];
    }
  }
  std::vector<std::pair<int, int64_t>> ranked;
  for (const auto& [id, n] : counts) ranked.push_back({n, id});
  std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second > b.second;
  });
  std::vector<int64_t> kfs;
  std::set<int64_t> seen;
  for (const auto& r : ranked) {
    if (static_cast<int>(kfs.size()) >= options_.local_map_keyframes) break;
    const SlamKeyframe* kf = map_.keyframe(r.second);
    if (kf == nullptr || kf->bad) continue;
    kfs.push_back(r.second);
    seen.insert(r.second);
  }
  if (kfs.empty() && ref_kf_ >= 0) {
    kfs.push_back(ref_kf_);
    seen.insert(ref_kf_);
  }
  *best_kf = kfs.empty() ? -1 : kfs.front();
  for (size_t i = 0; i < kfs.size() && static_cast<int>(kfs.size()) < options_.local_map_keyframes; ++i) {
    for (int64_t n : map_.BestCovisible(kfs[i], 5)) {
      if (seen.insert(n).second) kfs.push_back(n);
      if (static_cast<int>(kfs.size()) >= options_.local_map_keyframes) break;
    }
  }
  std::unordered_set<int64_t> added;
  for (int64_t kf_id : kfs) {
    const SlamKeyframe* kf = map_.keyframe(kf_id);
    for (int64_t pid : kf->point_ids) {
      if (pid < 0 || !added.insert(pid).second) continue;
      const MapPoint* mp = map_.point(pid);
      if (mp == nullptr || mp->bad) continue;
      out.push_back({pid, mp->p_in_world, mp->descriptor, mp->min_distance, mp->max_distance, mp->view_direction});
    }
  }
  return out;
}

// Projects `points` through `start`, matches them in the frame within `radius` (times the
// level scale), and optimises the pose from all matches. With keep_existing, matches the
// frame already has are kept and only unmatched keypoints can be claimed. Returns inliers.
int Slam::Impl::MatchAndOptimise(WorkingFrame* frame, const std::vector<PointCopy>& points, double radius,
                                 const Rigid3d& start, bool keep_existing) {
  const FrameFeatures& f = frame->features;
  std::unordered_set<int64_t> already;
  if (keep_existing) {
    for (int64_t pid : frame->point_ids) {
      if (pid >= 0) already.insert(pid);
    }
  } else {
    std::fill(frame->point_ids.begin(), frame->point_ids.end(), kNoPoint);
  }
  const Eigen::Vector3d centre = start.Inverse().translation;
  std::vector<Eigen::Vector2d> predicted;
  std::vector<int> levels;
  std::vector<int> which;
  cv::Mat descriptors;
  descriptors.reserve(static_cast<int>(points.size()));
  for (size_t i = 0; i < points.size(); ++i) {
    const PointCopy& p = points[i];
    if (already.count(p.id)) continue;
    Eigen::Vector2d px;
    if (!ProjectPinhole(K_, start, p.p, &px)) continue;
    if (px.x() < 0 || px.y() < 0 || px.x() >= f.width || px.y() >= f.height) continue;
    const Eigen::Vector3d ray = p.p - centre;
    const double dist = ray.norm();
    if (p.max_distance > 0 && (dist < 0.8 * p.min_distance || dist > 1.2 * p.max_distance)) continue;
    if (ray.dot(p.view_direction) < 0.5 * dist) continue;  // seen from more than 60 deg away
    if (p.descriptor.empty()) continue;
    predicted.push_back(px);
    levels.push_back(PredictLevel(dist, p.max_distance, f));
    which.push_back(static_cast<int>(i));
    descriptors.push_back(p.descriptor);
  }
  if (!predicted.empty()) {
    const std::vector<int> found = MatchByProjection(predicted, levels, descriptors, f, radius, options_.match);
    for (size_t q = 0; q < found.size(); ++q) {
      const int kp = found[q];
      if (kp < 0) continue;
      if (keep_existing && frame->point_ids[kp] >= 0) continue;
      frame->point_ids[kp] = points[which[q]].id;
    }
  }
  // Pose from all matches.
  std::unordered_map<int64_t, const PointCopy*> by_id;
  for (const PointCopy& p : points) by_id[p.id] = &p;
  std::vector<PoseObservation> obs;
  std::vector<int> obs_kp;
  for (size_t k = 0; k < frame->point_ids.size(); ++k) {
    const int64_t pid = frame->point_ids[k];
    if (pid < 0) continue;
    auto it = by_id.find(pid);
    if (it == by_id.end()) {
      frame->point_ids[k] = kNoPoint;
      continue;
    }
    const cv::KeyPoint& kp = f.keypoints[k];
    obs.push_back({it->second->p, Eigen::Vector2d(kp.pt.x, kp.pt.y), f.level_scale[kp.octave]});
    obs_kp.push_back(static_cast<int>(k));
  }
  Rigid3d pose = start;
  std::vector<bool> inliers;
  const int n = OptimizePose(K_, obs, options_.pose_opt, &pose, &inliers);
  if (n < 3) return 0;
  frame->cam_from_world = pose;
  for (size_t i = 0; i < obs_kp.size(); ++i) {
    if (!inliers[i]) frame->point_ids[obs_kp[i]] = kNoPoint;
  }
  return n;
}

bool Slam::Impl::TrackFrame(WorkingFrame* frame) {
  // 1. Motion model: the last frame's points through the predicted pose; wider if that fails.
  std::vector<PointCopy> last_points;
  if (have_last_) {
    std::lock_guard<std::mutex> lock(map_.mutex());
    for (int64_t pid : last_frame_.point_ids) {
      if (pid < 0) continue;
      const MapPoint* mp = map_.point(pid);
      if (mp == nullptr || mp->bad) continue;
      last_points.push_back({pid, mp->p_in_world, mp->descriptor, mp->min_distance, mp->max_distance, mp->view_direction});
    }
  }
  const int min_first = std::max(10, options_.min_tracked_inliers / 2);
  int inliers = 0;
  bool ok = false;
  if (have_last_ && !last_points.empty()) {
    const Rigid3d predicted = have_velocity_ ? velocity_ * last_frame_.cam_from_world : last_frame_.cam_from_world;
    inliers = MatchAndOptimise(frame, last_points, options_.track_radius_px, predicted, false);
    ok = inliers >= min_first;
    if (!ok) {
      inliers = MatchAndOptimise(frame, last_points, options_.track_wide_radius_px, predicted, false);
      ok = inliers >= min_first;
    }
    if (!ok && have_velocity_) {
      inliers = MatchAndOptimise(frame, last_points, options_.track_wide_radius_px, last_frame_.cam_from_world, false);
      ok = inliers >= min_first;
    }
  }
  if (!ok) {
    // 2. Recovery against the recent keyframes, then relocalisation against more of them.
    std::vector<int64_t> recent;
    {
      std::lock_guard<std::mutex> lock(map_.mutex());
      std::vector<int64_t> ids = map_.KeyframesOfMap(map_id_);
      for (auto it = ids.rbegin(); it != ids.rend() && recent.size() < 3; ++it) recent.push_back(*it);
    }
    ok = Relocalise(frame, recent);
    if (!ok) ok = Relocalise(frame, RelocalisationCandidates(*frame));
    if (!ok) return false;
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.relocalisations;
  }
  // 3. The local map through the first pose.
  int64_t best_kf = -1;
  const std::vector<PointCopy> local = LocalMapPoints(*frame, &best_kf);
  inliers = MatchAndOptimise(frame, local, options_.refine_radius_px, frame->cam_from_world, true);
  if (inliers < options_.min_tracked_inliers) return false;
  if (best_kf >= 0) ref_kf_ = best_kf;
  // Visibility counters for point culling.
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    for (int64_t pid : frame->point_ids) {
      if (pid < 0) continue;
      if (MapPoint* mp = map_.point(pid)) {
        ++mp->visible;
        ++mp->found;
      }
    }
  }
  if (NeedKeyframe(*frame, inliers)) {
    // Aerial video sees new ground all the time: the next frames need the points the mapper
    // triangulates from the previous keyframe. In replay the tracker waits for them rather
    // than run ahead into an empty map (live mode with frame dropping: wave 2).
    WaitForMapper(options_.max_keyframes_in_mapping - 1);
    MakeKeyframe(*frame);
  }
  return true;
}

std::vector<int64_t> Slam::Impl::RelocalisationCandidates(const WorkingFrame& frame) {
  std::vector<int64_t> out;
  PositionPredictor predictor;
  {
    std::lock_guard<std::mutex> lock(hooks_mutex_);
    predictor = predictor_;
  }
  std::lock_guard<std::mutex> lock(map_.mutex());
  std::vector<int64_t> ids = map_.KeyframesOfMap(map_id_);
  Eigen::Vector3d p;
  if (predictor && predictor(map_id_, frame.t_ns, &p)) {
    // Nearest keyframes to where GPS says the camera is.
    std::sort(ids.begin(), ids.end(), [&](int64_t a, int64_t b) {
      const double da = (map_.keyframe(a)->Centre() - p).squaredNorm();
      const double db = (map_.keyframe(b)->Centre() - p).squaredNorm();
      return da != db ? da < db : a > b;
    });
  } else {
    std::reverse(ids.begin(), ids.end());  // the most recent first
  }
  for (int64_t id : ids) {
    if (static_cast<int>(out.size()) >= options_.relocalisation_candidates) break;
    out.push_back(id);
  }
  return out;
}

bool Slam::Impl::Relocalise(WorkingFrame* frame, const std::vector<int64_t>& candidates) {
  const FrameFeatures& f = frame->features;
  if (f.keypoints.size() < 20) return false;
  cv::Mat K = (cv::Mat_<double>(3, 3) << K_.fx, 0, K_.cx, 0, K_.fy, K_.cy, 0, 0, 1);
  MatchOptions mo = options_.match;
  mo.ratio = std::min(mo.ratio, 0.8);
  for (int64_t kf_id : candidates) {
    std::vector<PointCopy> points;
    cv::Mat descriptors;
    {
      std::lock_guard<std::mutex> lock(map_.mutex());
      const SlamKeyframe* kf = map_.keyframe(kf_id);
      if (kf == nullptr || kf->bad) continue;
      for (size_t k = 0; k < kf->point_ids.size(); ++k) {
        const MapPoint* mp = kf->point_ids[k] >= 0 ? map_.point(kf->point_ids[k]) : nullptr;
        if (mp == nullptr || mp->bad) continue;
        points.push_back({mp->id, mp->p_in_world, mp->descriptor, mp->min_distance, mp->max_distance, mp->view_direction});
        descriptors.push_back(kf->features.descriptors.row(static_cast<int>(k)));
      }
    }
    if (points.size() < 20) continue;
    const std::vector<std::pair<int, int>> matches = MatchBruteForce(descriptors, f.descriptors, mo);
    if (static_cast<int>(matches.size()) < options_.relocalisation_min_inliers / 2) continue;
    std::vector<cv::Point3d> object;
    std::vector<cv::Point2d> image;
    for (const auto& [a, b] : matches) {
      object.emplace_back(points[a].p.x(), points[a].p.y(), points[a].p.z());
      image.emplace_back(f.keypoints[b].pt.x, f.keypoints[b].pt.y);
    }
    cv::Mat rvec, tvec;
    std::vector<int> pnp_inliers;
    cv::setRNGSeed(static_cast<int>(kf_id) + 17);  // deterministic RANSAC
    if (!cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false, 200, 4.0f, 0.99, pnp_inliers,
                            cv::SOLVEPNP_EPNP) ||
        static_cast<int>(pnp_inliers.size()) < options_.relocalisation_min_inliers / 2) {
      continue;
    }
    cv::Mat R;
    cv::Rodrigues(rvec, R);
    Eigen::Matrix3d Re;
    cv::cv2eigen(R, Re);
    Rigid3d pose(Eigen::Quaterniond(Re).normalized(), Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
    std::fill(frame->point_ids.begin(), frame->point_ids.end(), kNoPoint);
    for (int i : pnp_inliers) frame->point_ids[matches[i].second] = points[matches[i].first].id;
    // Refine with the keyframe's points by projection.
    int n = MatchAndOptimise(frame, points, options_.refine_radius_px * 2, pose, true);
    if (n < options_.relocalisation_min_inliers) continue;
    VLOG(1) << "relocalised frame " << frame->index << " against keyframe " << kf_id << " (" << n << " inliers)";
    ref_kf_ = kf_id;
    return true;
  }
  return false;
}

bool Slam::Impl::NeedKeyframe(const WorkingFrame& frame, int inliers) {
  int ref_tracked = 0;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    const int nkf = static_cast<int>(map_.KeyframesOfMap(map_id_).size());
    ref_tracked = map_.TrackedPoints(ref_kf_, nkf <= 2 ? 2 : 3);
  }
  const double dt = static_cast<double>(frame.t_ns - last_kf_t_) * 1e-9;
  const bool old = std::abs(dt) >= options_.keyframe_max_interval_s;
  const bool few = inliers < options_.keyframe_tracked_ratio * ref_tracked;
  const bool weak = inliers < 3 * options_.min_tracked_inliers;
  return old || few || weak;
}

void Slam::Impl::MakeKeyframe(const WorkingFrame& frame) {
  int64_t id = 0;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    auto kf = std::make_unique<SlamKeyframe>();
    kf->id = map_.NewKeyframeId();
    kf->map_id = map_id_;
    kf->frame_index = frame.index;
    kf->t_ns = frame.t_ns;
    kf->cam_from_world = frame.cam_from_world;
    kf->features = frame.features;
    kf->point_ids.assign(frame.features.keypoints.size(), kNoPoint);
    kf->image = frame.image;
    id = kf->id;
    map_.AddKeyframe(std::move(kf));
    for (size_t k = 0; k < frame.point_ids.size(); ++k) {
      const int64_t pid = frame.point_ids[k];
      if (pid < 0) continue;
      const MapPoint* mp = map_.point(pid);
      if (mp == nullptr || mp->bad) continue;
      map_.AddObservation(id, static_cast<int>(k), pid);
    }
  }
  last_kf_ = id;
  last_kf_t_ = frame.t_ns;
  ref_kf_ = id;
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.keyframes;
  }
  if (options_.deterministic) {
    ProcessKeyframe(id);
  } else {
    {
      std::lock_guard<std::mutex> lock(idle_mutex_);
      ++keyframes_pending_;
    }
    keyframe_queue_.Push(id);  // back-pressure: replay never drops a keyframe
  }
}

void Slam::Impl::RecordFramePose(const WorkingFrame& frame) {
  Rigid3d ref_cfw;
  int64_t ref = ref_kf_ >= 0 ? ref_kf_ : last_kf_;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    const SlamKeyframe* kf = map_.keyframe(ref);
    if (kf == nullptr) return;
    ref_cfw = kf->cam_from_world;
  }
  std::lock_guard<std::mutex> lock(frame_poses_mutex_);
  frame_poses_.push_back({map_id_, frame.t_ns, ref, frame.cam_from_world * ref_cfw.Inverse()});
}

// ---------------------------------------------------------------------------------------
// Local mapping.

void Slam::Impl::MapperLoop() {
  while (std::optional<int64_t> id = keyframe_queue_.Pop()) {
    ProcessKeyframe(*id);
    std::lock_guard<std::mutex> lock(idle_mutex_);
    --keyframes_pending_;
    idle_cv_.notify_all();
  }
}

void Slam::Impl::WaitForMapper(int64_t max_pending) {
  if (options_.deterministic) return;
  std::unique_lock<std::mutex> lock(idle_mutex_);
  idle_cv_.wait(lock, [&] { return keyframes_pending_ <= max_pending; });
}

KeyframeMessage Slam::Impl::MessageFor(const SlamKeyframe& kf, KeyframeMessage::Kind kind) {
  KeyframeMessage m;
  m.kind = kind;
  m.id = kf.id;
  m.map_id = kf.map_id;
  m.frame_index = kf.frame_index;
  m.t_ns = kf.t_ns;
  m.world_from_cam = kf.cam_from_world.Inverse();
  if (kind != KeyframeMessage::Kind::kCulled) {
    for (int64_t pid : kf.point_ids) {
      if (pid < 0) continue;
      const MapPoint* mp = map_.point(pid);
      if (mp != nullptr && !mp->bad) m.points_in_world.push_back(mp->p_in_world);
    }
  }
  if (kind == KeyframeMessage::Kind::kNew) m.image = kf.image;
  return m;
}

void Slam::Impl::Emit(std::vector<KeyframeMessage> messages) {
  std::lock_guard<std::mutex> lock(messages_mutex_);
  for (KeyframeMessage& m : messages) messages_.push_back(std::move(m));
}

std::vector<KeyframeMessage> Slam::Impl::TakeMessages() {
  std::lock_guard<std::mutex> lock(messages_mutex_);
  std::vector<KeyframeMessage> out;
  out.swap(messages_);
  return out;
}

void Slam::Impl::ProcessKeyframe(int64_t kf_id) {
  const auto start = std::chrono::steady_clock::now();
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    SlamKeyframe* kf = map_.keyframe(kf_id);
    if (kf == nullptr || kf->bad) return;
    for (int64_t pid : kf->point_ids) {
      if (pid >= 0) map_.UpdatePointGeometry(pid);
    }
  }
  CullRecentPoints(kf_id);
  const int created = TriangulateNewPoints(kf_id);
  const int fused = FuseWithNeighbours(kf_id);
  const std::vector<int64_t> moved = LocalBundleAdjustment(kf_id);
  std::vector<int64_t> culled;
  if (options_.cull_keyframes) culled = CullKeyframes(kf_id);
  std::vector<KeyframeMessage> out;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    map_.PurgeBadPoints();
    out.push_back(MessageFor(*map_.keyframe(kf_id), KeyframeMessage::Kind::kNew));
    for (int64_t id : moved) {
      const SlamKeyframe* kf = map_.keyframe(id);
      if (id != kf_id && kf != nullptr && !kf->bad) out.push_back(MessageFor(*kf, KeyframeMessage::Kind::kUpdate));
    }
    for (int64_t id : culled) out.push_back(MessageFor(*map_.keyframe(id), KeyframeMessage::Kind::kCulled));
    std::lock_guard<std::mutex> slock(stats_mutex_);
    stats_.points = 0;
    for (const auto& [pid, mp] : map_.points()) stats_.points += mp->bad ? 0 : 1;
    stats_.keyframes_culled += static_cast<int64_t>(culled.size());
  }
  Emit(std::move(out));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  VLOG(1) << "keyframe " << kf_id << ": +" << created << " points, " << fused << " fused, " << moved.size()
          << " moved, " << culled.size() << " culled, " << ms << " ms";
  std::lock_guard<std::mutex> lock(stats_mutex_);
  mapping_ms_.push_back(ms);
}

void Slam::Impl::CullRecentPoints(int64_t kf_id) {
  std::lock_guard<std::mutex> lock(map_.mutex());
  std::vector<int64_t> keep;
  for (int64_t pid : recent_points_) {
    MapPoint* mp = map_.point(pid);
    if (mp == nullptr || mp->bad) continue;
    const int64_t age = kf_id - mp->first_keyframe;
    const double ratio = static_cast<double>(mp->found) / std::max(1, mp->visible);
    if (ratio < 0.25) {
      map_.ErasePoint(pid);
    } else if (age >= 2 && mp->observations.size() <= 2) {
      map_.ErasePoint(pid);
    } else if (age < 3) {
      keep.push_back(pid);
    }
  }
  recent_points_.swap(keep);
}

int Slam::Impl::TriangulateNewPoints(int64_t kf_id) {
  // Snapshot the keyframe and its neighbours (features never change once made; poses and
  // point ids are copied under the lock).
  struct View {
    int64_t id;
    Rigid3d cfw;
    const FrameFeatures* f;
    std::vector<int64_t> point_ids;
  };
  View cur;
  std::vector<View> neighbours;
  double median_depth = 1.0;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    const SlamKeyframe* kf = map_.keyframe(kf_id);
    cur = {kf_id, kf->cam_from_world, &kf->features, kf->point_ids};
    median_depth = map_.MedianDepth(kf_id);
    std::vector<int64_t> ids = map_.BestCovisible(kf_id, options_.neighbours_for_triangulation);
    // Aerial flights see new ground at every keyframe: also the previous keyframes in time.
    const std::vector<int64_t> all = map_.KeyframesOfMap(kf->map_id);
    for (auto it = all.rbegin(); it != all.rend() && static_cast<int>(ids.size()) < options_.neighbours_for_triangulation; ++it) {
      if (*it != kf_id && std::find(ids.begin(), ids.end(), *it) == ids.end()) ids.push_back(*it);
    }
    for (int64_t id : ids) {
      const SlamKeyframe* n = map_.keyframe(id);
      if (n == nullptr || n->bad || n->map_id != kf->map_id) continue;
      neighbours.push_back({id, n->cam_from_world, &n->features, n->point_ids});
    }
  }
  const double cos_min_parallax = std::cos(options_.min_triangulation_parallax_deg * M_PI / 180.0);
  const Eigen::Vector3d c0 = cur.cfw.Inverse().translation;
  struct NewPoint {
    int kp0;
    int64_t kf1;
    int kp1;
    Eigen::Vector3d p;
  };
  std::vector<NewPoint> created;
  std::vector<bool> used0(cur.f->keypoints.size(), false);
  for (size_t k = 0; k < cur.point_ids.size(); ++k) used0[k] = cur.point_ids[k] >= 0;
  const Rigid3d wfc0 = cur.cfw.Inverse();
  for (const View& n : neighbours) {
    const Eigen::Vector3d c1 = n.cfw.Inverse().translation;
    const double baseline = (c1 - c0).norm();
    if (baseline < 0.01 * median_depth) continue;  // too little parallax for anything
    std::vector<bool> used1(n.f->keypoints.size(), false);
    for (size_t k = 0; k < n.point_ids.size(); ++k) used1[k] = n.point_ids[k] >= 0;
    // Best match in n for each free keypoint of cur, searched along the epipolar segment
    // between 0.5x and 2x the median depth.
    struct Cand {
      int kp1;
      int dist;
    };
    std::vector<int> best_for1(n.f->keypoints.size(), -1);
    std::vector<int> best_dist1(n.f->keypoints.size(), 256);
    for (size_t k = 0; k < cur.f->keypoints.size(); ++k) {
      if (used0[k]) continue;
      const cv::KeyPoint& kp = cur.f->keypoints[k];
      const Eigen::Vector3d ray_cam((kp.pt.x - K_.cx) / K_.fx, (kp.pt.y - K_.cy) / K_.fy, 1.0);
      Eigen::Vector2d a, b;
      if (!ProjectPinhole(K_, n.cfw, wfc0 * (ray_cam * (0.5 * median_depth)), &a) ||
          !ProjectPinhole(K_, n.cfw, wfc0 * (ray_cam * (2.0 * median_depth)), &b)) {
        continue;
      }
      const Eigen::Vector2d mid = 0.5 * (a + b);
      const Eigen::Vector2d dir = (b - a).norm() > 1e-9 ? Eigen::Vector2d((b - a).normalized()) : Eigen::Vector2d(1, 0);
      const double half = 0.5 * (b - a).norm() + 4.0;
      if (half > 400) continue;
      const cv::Mat d0 = cur.f->descriptors.row(static_cast<int>(k));
      int best = -1, best_d = 256, second_d = 256;
      for (int c : n.f->FeaturesInArea(mid.x(), mid.y(), half, std::max(0, kp.octave - 1), kp.octave + 1)) {
        if (used1[c]) continue;
        const cv::KeyPoint& kq = n.f->keypoints[c];
        const Eigen::Vector2d q(kq.pt.x, kq.pt.y);
        const Eigen::Vector2d off = q - a;
        const double across = std::abs(off.x() * dir.y() - off.y() * dir.x());
        if (across > 3.0 * n.f->level_scale[kq.octave]) continue;
        const int d = DescriptorDistance(d0, n.f->descriptors.row(c));
        if (d < best_d) {
          second_d = best_d;
          best_d = d;
          best = c;
        } else if (d < second_d) {
          second_d = d;
        }
      }
      if (best < 0 || best_d > options_.match.max_distance || best_d > 0.8 * second_d) continue;
      if (best_d < best_dist1[best]) {
        best_dist1[best] = best_d;
        best_for1[best] = static_cast<int>(k);
      }
    }
    for (size_t k1 = 0; k1 < best_for1.size(); ++k1) {
      const int k0 = best_for1[k1];
      if (k0 < 0 || used0[k0]) continue;
      const cv::KeyPoint& p0 = cur.f->keypoints[k0];
      const cv::KeyPoint& p1 = n.f->keypoints[k1];
      const Eigen::Vector2d x0((p0.pt.x - K_.cx) / K_.fx, (p0.pt.y - K_.cy) / K_.fy);
      const Eigen::Vector2d x1((p1.pt.x - K_.cx) / K_.fx, (p1.pt.y - K_.cy) / K_.fy);
      // Parallax of the two rays.
      const Eigen::Vector3d r0 = cur.cfw.rotation.conjugate() * Eigen::Vector3d(x0.x(), x0.y(), 1).normalized();
      const Eigen::Vector3d r1 = n.cfw.rotation.conjugate() * Eigen::Vector3d(x1.x(), x1.y(), 1).normalized();
      if (r0.dot(r1) > cos_min_parallax) continue;
      Eigen::Vector3d X;
      if (!TriangulateLinear(cur.cfw.ToMatrix3x4(), n.cfw.ToMatrix3x4(), x0, x1, &X)) continue;
      Eigen::Vector2d u0, u1;
      if (!ProjectPinhole(K_, cur.cfw, X, &u0) || !ProjectPinhole(K_, n.cfw, X, &u1)) continue;
      const double s0 = cur.f->level_sigma2[p0.octave], s1 = n.f->level_sigma2[p1.octave];
      if ((u0 - Eigen::Vector2d(p0.pt.x, p0.pt.y)).squaredNorm() > 5.991 * s0) continue;
      if ((u1 - Eigen::Vector2d(p1.pt.x, p1.pt.y)).squaredNorm() > 5.991 * s1) continue;
      // Scale consistency: the distance ratio agrees with the octave ratio.
      const double d0 = (X - c0).norm(), d1 = (X - c1).norm();
      if (d0 <= 0 || d1 <= 0) continue;
      const double ratio_dist = d1 / d0;
      const double ratio_octave = cur.f->level_scale[p0.octave] / n.f->level_scale[p1.octave];
      if (ratio_dist * 1.8 < ratio_octave || ratio_dist > ratio_octave * 1.8) continue;
      used0[k0] = true;
      created.push_back({k0, n.id, static_cast<int>(k1), X});
    }
  }
  int made = 0;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    SlamKeyframe* kf = map_.keyframe(kf_id);
    for (const NewPoint& np : created) {
      SlamKeyframe* other = map_.keyframe(np.kf1);
      if (kf->point_ids[np.kp0] >= 0 || other == nullptr || other->bad || other->point_ids[np.kp1] >= 0) continue;
      auto mp = std::make_unique<MapPoint>();
      mp->id = map_.NewPointId();
      mp->map_id = kf->map_id;
      mp->p_in_world = np.p;
      mp->first_keyframe = kf_id;
      const int64_t pid = mp->id;
      map_.AddPoint(std::move(mp));
      map_.AddObservation(kf_id, np.kp0, pid);
      map_.AddObservation(np.kf1, np.kp1, pid);
      map_.UpdatePointGeometry(pid);
      recent_points_.push_back(pid);
      ++made;
    }
  }
  return made;
}

int Slam::Impl::FuseWithNeighbours(int64_t kf_id) {
  // Project the keyframe's points into its neighbours and theirs into it; a match with a
  // keypoint that already has a point merges the two (the one seen more often survives).
  int fused = 0;
  std::vector<int64_t> neighbours;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    neighbours = map_.BestCovisible(kf_id, options_.neighbours_for_triangulation);
  }
  auto fuse_into = [&](int64_t target_id, const std::vector<int64_t>& source_points) {
    std::lock_guard<std::mutex> lock(map_.mutex());
    SlamKeyframe* target = map_.keyframe(target_id);
    if (target == nullptr || target->bad) return;
    const FrameFeatures& f = target->features;
    const Eigen::Vector3d centre = target->Centre();
    std::vector<Eigen::Vector2d> predicted;
    std::vector<int> levels;
    std::vector<int64_t> which;
    cv::Mat descriptors;
    for (int64_t pid : source_points) {
      const MapPoint* mp = map_.point(pid);
      if (mp == nullptr || mp->bad || mp->observations.count(target_id) || mp->descriptor.empty()) continue;
      Eigen::Vector2d px;
      if (!ProjectPinhole(K_, target->cam_from_world, mp->p_in_world, &px)) continue;
      if (px.x() < 0 || px.y() < 0 || px.x() >= f.width || px.y() >= f.height) continue;
      const double dist = (mp->p_in_world - centre).norm();
      predicted.push_back(px);
      levels.push_back(PredictLevel(dist, mp->max_distance, f));
      which.push_back(pid);
      descriptors.push_back(mp->descriptor);
    }
    if (predicted.empty()) return;
    const std::vector<int> found = MatchByProjection(predicted, levels, descriptors, f, 3.0, options_.match);
    for (size_t q = 0; q < found.size(); ++q) {
      const int kp = found[q];
      if (kp < 0) continue;
      const int64_t pid = which[q];
      MapPoint* mp = map_.point(pid);
      if (mp == nullptr || mp->bad || mp->observations.count(target_id)) continue;
      const int64_t existing = target->point_ids[kp];
      if (existing >= 0) {
        MapPoint* other = map_.point(existing);
        if (other == nullptr || other->bad) {
          map_.AddObservation(target_id, kp, pid);
        } else if (other->observations.size() >= mp->observations.size()) {
          map_.ReplacePoint(pid, existing);
        } else {
          map_.ReplacePoint(existing, pid);
        }
      } else {
        map_.AddObservation(target_id, kp, pid);
      }
      ++fused;
    }
  };
  std::vector<int64_t> own;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    for (int64_t pid : map_.keyframe(kf_id)->point_ids) {
      if (pid >= 0) own.push_back(pid);
    }
  }
  for (int64_t n : neighbours) fuse_into(n, own);
  std::vector<int64_t> theirs;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    std::unordered_set<int64_t> seen;
    for (int64_t n : neighbours) {
      const SlamKeyframe* kf = map_.keyframe(n);
      if (kf == nullptr) continue;
      for (int64_t pid : kf->point_ids) {
        if (pid >= 0 && seen.insert(pid).second) theirs.push_back(pid);
      }
    }
  }
  fuse_into(kf_id, theirs);
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    for (int64_t pid : map_.keyframe(kf_id)->point_ids) {
      if (pid >= 0) map_.UpdatePointGeometry(pid);
    }
  }
  return fused;
}

std::vector<int64_t> Slam::Impl::LocalBundleAdjustment(int64_t kf_id) {
  BundleAdjustmentProblem ba;
  ba.intrinsics = K_;
  std::map<int64_t, Rigid3d> before;
  std::map<int64_t, TimestampNs> times;
  int map_id = 0;
  double median_depth = 1.0;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    const SlamKeyframe* kf = map_.keyframe(kf_id);
    map_id = kf->map_id;
    median_depth = map_.MedianDepth(kf_id);
    std::vector<int64_t> local = {kf_id};
    for (int64_t n : map_.BestCovisible(kf_id, options_.ba_window - 1)) {
      if (map_.keyframe(n)->map_id == map_id) local.push_back(n);
    }
    std::set<int64_t> local_set(local.begin(), local.end());
    std::set<int64_t> point_set;
    for (int64_t id : local) {
      for (int64_t pid : map_.keyframe(id)->point_ids) {
        const MapPoint* mp = pid >= 0 ? map_.point(pid) : nullptr;
        if (mp != nullptr && !mp->bad) point_set.insert(pid);
      }
    }
    std::map<int64_t, int> fixed_counts;
    for (int64_t pid : point_set) {
      for (const auto& [obs_kf, kp] : map_.point(pid)->observations) {
        (void)kp;
        if (!local_set.count(obs_kf)) ++fixed_counts[obs_kf];
      }
    }
    std::vector<std::pair<int, int64_t>> fixed_ranked;
    for (const auto& [id, n] : fixed_counts) fixed_ranked.push_back({n, id});
    std::sort(fixed_ranked.rbegin(), fixed_ranked.rend());
    std::set<int64_t> fixed_set;
    for (const auto& fr : fixed_ranked) {
      if (fixed_set.size() >= 20) break;
      fixed_set.insert(fr.second);
    }
    // A map's first keyframe stays fixed (the gauge) when it is in the window.
    const std::vector<int64_t> of_map = map_.KeyframesOfMap(map_id);
    for (int64_t id : local) {
      const SlamKeyframe* k = map_.keyframe(id);
      const bool fixed = !of_map.empty() && id == of_map.front();
      ba.keyframes.push_back({id, k->cam_from_world, fixed});
      before[id] = k->cam_from_world;
      times[id] = k->t_ns;
    }
    for (int64_t id : fixed_set) {
      const SlamKeyframe* k = map_.keyframe(id);
      ba.keyframes.push_back({id, k->cam_from_world, true});
      times[id] = k->t_ns;
    }
    for (int64_t pid : point_set) {
      const MapPoint* mp = map_.point(pid);
      ba.points.push_back({pid, mp->p_in_world, false});
      for (const auto& [obs_kf, kp] : mp->observations) {
        if (!local_set.count(obs_kf) && !fixed_set.count(obs_kf)) continue;
        const SlamKeyframe* k = map_.keyframe(obs_kf);
        const cv::KeyPoint& key = k->features.keypoints[kp];
        ba.observations.push_back({obs_kf, pid, Eigen::Vector2d(key.pt.x, key.pt.y), k->features.level_scale[key.octave]});
      }
    }
  }
  if (ba.keyframes.size() < 2 || ba.observations.empty()) return {};
  std::unique_ptr<BundleAdjustmentExtension> extension;
  {
    BaExtensionFactory factory;
    {
      std::lock_guard<std::mutex> lock(hooks_mutex_);
      factory = ba_factory_;
    }
    if (factory) extension = factory(map_id, times);
  }
  BundleAdjustmentSummary summary;
  std::vector<int> outliers;
  if (!SolveBundleAdjustment(options_.ba, &ba, extension.get(), &summary, &outliers)) {
    LOG(WARNING) << "local BA at keyframe " << kf_id << " failed: " << summary.BriefReport();
    return {};
  }
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.local_ba_runs;
  }
  std::vector<int64_t> moved;
  std::lock_guard<std::mutex> lock(map_.mutex());
  for (const BaKeyframe& k : ba.keyframes) {
    if (k.fixed) continue;
    SlamKeyframe* kf = map_.keyframe(k.id);
    if (kf == nullptr || kf->bad) continue;
    const Rigid3d delta = before[k.id].Inverse() * k.cam_from_world;
    kf->cam_from_world = k.cam_from_world;
    if (delta.translation.norm() > 1e-4 * median_depth || RotationAngle(delta) > 1e-4) moved.push_back(k.id);
  }
  for (const BaPoint& p : ba.points) {
    MapPoint* mp = map_.point(p.id);
    if (mp != nullptr && !mp->bad) mp->p_in_world = p.p_in_world;
  }
  for (int o : outliers) map_.EraseObservation(ba.observations[o].keyframe_id, ba.observations[o].point_id);
  for (const BaPoint& p : ba.points) map_.UpdatePointGeometry(p.id);
  VLOG(1) << summary.BriefReport();
  return moved;
}

std::vector<int64_t> Slam::Impl::CullKeyframes(int64_t kf_id) {
  std::vector<int64_t> culled;
  std::lock_guard<std::mutex> lock(map_.mutex());
  const SlamKeyframe* kf = map_.keyframe(kf_id);
  const std::vector<int64_t> of_map = map_.KeyframesOfMap(kf->map_id);
  if (of_map.size() < 4) return culled;
  for (int64_t id : map_.BestCovisible(kf_id, options_.ba_window)) {
    SlamKeyframe* k = map_.keyframe(id);
    if (k == nullptr || k->bad || k->map_id != kf->map_id || id == of_map[0] || id == of_map[1]) continue;
    int total = 0, redundant = 0;
    for (size_t i = 0; i < k->point_ids.size(); ++i) {
      const MapPoint* mp = k->point_ids[i] >= 0 ? map_.point(k->point_ids[i]) : nullptr;
      if (mp == nullptr || mp->bad) continue;
      ++total;
      if (mp->observations.size() <= 3) continue;
      const int level = k->features.keypoints[i].octave;
      int others = 0;
      for (const auto& [o, kp] : mp->observations) {
        if (o == id) continue;
        const SlamKeyframe* ok = map_.keyframe(o);
        if (ok == nullptr || ok->bad) continue;
        if (ok->features.keypoints[kp].octave <= level + 1 && ++others >= 3) break;
      }
      if (others >= 3) ++redundant;
    }
    if (total > 0 && redundant > options_.keyframe_redundancy * total) {
      map_.EraseKeyframe(id);
      culled.push_back(id);
    }
  }
  return culled;
}

// ---------------------------------------------------------------------------------------

Slam::Slam(const Camera& camera, const SlamOptions& options) {
  std::string reason;
  if (!options.Check(&reason)) throw std::invalid_argument("slam options: " + reason);
  if (!camera.Check(&reason)) throw std::invalid_argument("camera: " + reason);
  impl_ = std::make_unique<Impl>(camera, options);
}

Slam::~Slam() = default;

TrackingState Slam::Track(const Frame& frame) { return impl_->Track(frame); }
void Slam::Finish() { impl_->Finish(); }
std::vector<KeyframeMessage> Slam::TakeMessages() { return impl_->TakeMessages(); }

void Slam::SetBaExtensionFactory(BaExtensionFactory factory) {
  std::lock_guard<std::mutex> lock(impl_->hooks_mutex_);
  impl_->ba_factory_ = std::move(factory);
}

void Slam::SetPositionPredictor(PositionPredictor predictor) {
  std::lock_guard<std::mutex> lock(impl_->hooks_mutex_);
  impl_->predictor_ = std::move(predictor);
}

SlamStats Slam::Stats() const {
  std::lock_guard<std::mutex> lock(impl_->stats_mutex_);
  SlamStats s = impl_->stats_;
  s.median_track_ms = Median(impl_->track_ms_);
  s.median_mapping_ms = Median(impl_->mapping_ms_);
  return s;
}

TrackingState Slam::state() const { return impl_->state_; }
const PinholeIntrinsics& Slam::working_intrinsics() const { return impl_->K_; }

std::vector<std::pair<int, TimedPose>> Slam::KeyframePoses() const {
  std::vector<std::pair<int, TimedPose>> out;
  std::lock_guard<std::mutex> lock(impl_->map_.mutex());
  for (const auto& [id, kf] : impl_->map_.keyframes()) {
    if (kf->bad) continue;
    out.push_back({kf->map_id, TimedPose{kf->t_ns, kf->cam_from_world.Inverse()}});
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.second.t_ns < b.second.t_ns; });
  return out;
}

std::vector<std::pair<int, TimedPose>> Slam::FramePoses() const {
  std::vector<std::pair<int, TimedPose>> out;
  std::lock_guard<std::mutex> lock(impl_->map_.mutex());
  std::lock_guard<std::mutex> lock2(impl_->frame_poses_mutex_);
  for (const Impl::FramePose& fp : impl_->frame_poses_) {
    const SlamKeyframe* kf = impl_->map_.keyframe(fp.ref_kf);
    if (kf == nullptr) continue;
    // A culled reference keyframe keeps its last pose: still a good anchor.
    out.push_back({fp.map_id, TimedPose{fp.t, (fp.cam_from_ref * kf->cam_from_world).Inverse()}});
  }
  return out;
}

}  // namespace orthofuse
