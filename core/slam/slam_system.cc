#include "core/slam/slam_system.h"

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

#include "core/slam/internal/slam_impl.h"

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
  slam.Get("abort_ba_when_tracker_waits", &o->abort_ba_when_tracker_waits);
  slam.Get("ba_min_iterations_before_abort", &o->ba.min_iterations_before_abort);
  slam.Get("cull_keyframes", &o->cull_keyframes);
  slam.Get("lost_frames_before_new_map", &o->lost_frames_before_new_map);
  slam.Get("deterministic", &o->deterministic);
  slam.Validate(*o);
}

std::string SlamStats::BriefReport() const {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(1);
  s << "SLAM: " << frames_tracked << "/" << frames << " frames tracked";
  if (frames_backfilled > 0) {
    s << " (" << frames_backfilled << " after initialisation";
    if (frames_tracked_backwards > 0) s << ", " << frames_tracked_backwards << " of them backwards";
    s << ")";
  }
  s << ", " << keyframes << " keyframes ("
    << keyframes_culled << " culled), " << points << " points, " << maps << " map(s), "
    << relocalisations << " relocalisation(s); track " << median_track_ms << " ms/frame, mapping "
    << median_mapping_ms << " ms/keyframe (medians)";
  return s.str();
}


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
      AcceptTrackedFrame(std::move(wf));
    } else {
      state_ = TrackingState::kLost;
      have_velocity_ = false;
      if (++frames_lost_in_a_row_ >= options_.lost_frames_before_new_map) {
        LOG(WARNING) << "SLAM: lost for " << frames_lost_in_a_row_ << " frames; starting map " << map_id_ + 1
                     << " (the georeference joins it to the others)";
        ++map_id_;
        state_ = TrackingState::kInitializing;
        init_ref_.reset();
        init_backlog_.clear();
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
int Slam::current_map_id() const { return impl_->map_id_; }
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
  // In time order (frames seen while initialising are tracked after the map exists).
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.second.t_ns < b.second.t_ns; });
  return out;
}

}  // namespace orthofuse
