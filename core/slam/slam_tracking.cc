// The SLAM's tracking thread: initialisation, frame tracking, relocalisation, keyframe
// decisions (Slam::Impl, core/slam_impl.h).
#include <Eigen/Core>
#include <glog/logging.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <unordered_set>

#include "core/slam/internal/slam_impl.h"

namespace orthofuse {

void Slam::Impl::Initialize(WorkingFrame frame) {
  if (state_ == TrackingState::kNoImages) state_ = TrackingState::kInitializing;
  if (!init_ref_ || static_cast<int>(init_ref_->features.keypoints.size()) < options_.init_min_matches) {
    if (init_ref_) KeepForBackfill(std::move(*init_ref_));
    init_ref_ = std::move(frame);
    frames_since_init_ref_ = 0;
    return;
  }
  ++frames_since_init_ref_;
  const std::vector<std::pair<int, int>> matches =
      MatchInWindow(init_ref_->features, frame.features, options_.init_window_px, options_.match);
  if (static_cast<int>(matches.size()) < options_.init_min_matches) {
    VLOG(1) << "init: " << matches.size() << " matches, new reference frame";
    KeepForBackfill(std::move(*init_ref_));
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
    VLOG(1) << "init: frames " << init_ref_->index << " and " << frame.index << ", " << matches.size()
            << " matches, S_H " << result.score_h << ", S_F " << result.score_f << ": " << why_not;
    if (frames_since_init_ref_ > 90) {
      KeepForBackfill(std::move(*init_ref_));
      init_ref_ = std::move(frame);
      frames_since_init_ref_ = 0;
    } else {
      KeepForBackfill(std::move(frame));
    }
    return;
  }
  if (CreateInitialMap(*init_ref_, &frame, matches, result)) {
    state_ = TrackingState::kTracking;
    have_velocity_ = false;
    RecordFramePose(frame);
    std::vector<int64_t> pair;
    {
      std::lock_guard<std::mutex> lock(map_.mutex());
      pair = map_.KeyframesOfMap(map_id_);
    }
    const int backfilled = pair.size() >= 2 ? BackfillInitFrames(pair[0], pair[1], *init_ref_, frame) : 0;
    last_frame_ = std::move(frame);
    have_last_ = true;
    init_ref_.reset();
    init_backlog_.clear();
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.maps;
    stats_.frames_tracked += backfilled;
    stats_.frames_lost -= backfilled;
    stats_.frames_backfilled += backfilled;
  } else {
    KeepForBackfill(std::move(frame));
  }
}

void Slam::Impl::KeepForBackfill(WorkingFrame frame) {
  init_backlog_.push_back(std::move(frame));
  if (init_backlog_.size() > kMaxInitBacklog) init_backlog_.erase(init_backlog_.begin());
  // The newest frames keep their image, so that they can become keyframes when the map is
  // extended back over them; the older ones keep only their features.
  if (init_backlog_.size() > kMaxInitBacklogImages) {
    init_backlog_[init_backlog_.size() - 1 - kMaxInitBacklogImages].image.release();
  }
}

namespace {
// `frames` ordered by their distance in time from t0, nearest first (ties keep their order).
std::vector<WorkingFrame*> NearestInTimeFirst(std::vector<WorkingFrame*> frames, TimestampNs t0) {
  auto distance = [t0](const WorkingFrame* f) { return std::abs(static_cast<double>(f->t_ns - t0)); };
  std::stable_sort(frames.begin(), frames.end(),
                   [&](const WorkingFrame* a, const WorkingFrame* b) { return distance(a) < distance(b); });
  return frames;
}
}  // namespace

int Slam::Impl::BackfillInitFrames(int64_t kf0, int64_t kf1, const WorkingFrame& ref, const WorkingFrame& cur) {
  // kf0's own frame: a keyframe, but seen (and counted lost) while the map did not exist.
  WorkingFrame first = ref;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    const SlamKeyframe* kf = map_.keyframe(kf0);
    if (kf == nullptr || map_.keyframe(kf1) == nullptr) return 0;
    first.cam_from_world = kf->cam_from_world;
    first.point_ids = kf->point_ids;
  }
  RecordFramePose(first);
  int tracked = 1;
  if (init_backlog_.empty()) return tracked;
  // Frames between the two initial keyframes are interpolated between them; those before
  // the first are tracked backwards from it.
  const TimestampNs t_lo = std::min(ref.t_ns, cur.t_ns), t_hi = std::max(ref.t_ns, cur.t_ns);
  std::vector<WorkingFrame*> between, before;
  for (WorkingFrame& f : init_backlog_) (f.t_ns > t_lo && f.t_ns < t_hi ? between : before).push_back(&f);
  tracked += TrackBetweenInitKeyframes(kf0, kf1, between);
  const int backwards = TrackBackwards(kf0, std::move(first), cur, before);
  tracked += backwards;
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    stats_.frames_tracked_backwards += backwards;
  }
  VLOG(1) << "init: " << tracked - 1 << " of the " << init_backlog_.size()
          << " frames seen while initialising tracked against the new map";
  return tracked;
}

int Slam::Impl::TrackBetweenInitKeyframes(int64_t kf0, int64_t kf1, const std::vector<WorkingFrame*>& frames) {
  if (frames.empty()) return 0;
  // The map is the two initial keyframes: all of its points.
  std::vector<PointCopy> points;
  struct Known {
    TimestampNs t;
    Rigid3d cam_from_world;
  };
  std::vector<Known> known;
  TimestampNs t0 = 0;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    std::unordered_set<int64_t> added;
    for (int64_t id : {kf0, kf1}) {
      const SlamKeyframe* kf = map_.keyframe(id);
      if (kf == nullptr) return 0;
      known.push_back({kf->t_ns, kf->cam_from_world});
      for (int64_t pid : kf->point_ids) {
        const MapPoint* mp = pid >= 0 ? map_.point(pid) : nullptr;
        if (mp == nullptr || mp->bad || !added.insert(pid).second) continue;
        points.push_back(CopyOf(*mp));
      }
    }
    t0 = map_.keyframe(kf0)->t_ns;
  }
  const std::vector<WorkingFrame*> order = NearestInTimeFirst(frames, t0);
  const int min_first = std::max(10, options_.min_tracked_inliers / 2);
  int tracked = 0;
  for (WorkingFrame* f : order) {
    // The two known poses nearest in time: linear inter- or extrapolation (bounded) between them.
    std::vector<const Known*> near;
    for (const Known& k : known) near.push_back(&k);
    std::partial_sort(near.begin(), near.begin() + 2, near.end(), [&](const Known* a, const Known* b) {
      return std::abs(static_cast<double>(a->t - f->t_ns)) < std::abs(static_cast<double>(b->t - f->t_ns));
    });
    const Known& a = *near[0];
    const Known& b = *near[1];
    const double ratio = a.t == b.t ? 0.0
                                    : std::clamp(static_cast<double>(f->t_ns - a.t) / static_cast<double>(b.t - a.t), -3.0, 4.0);
    const Rigid3d predicted = Interpolate(a.cam_from_world, b.cam_from_world, ratio);
    int inliers = MatchAndOptimise(f, points, options_.track_wide_radius_px, predicted, false);
    if (inliers < min_first) inliers = MatchAndOptimise(f, points, options_.track_wide_radius_px, a.cam_from_world, false);
    if (inliers >= min_first) {
      inliers = MatchAndOptimise(f, points, options_.refine_radius_px, f->cam_from_world, true);
    }
    VLOG(2) << "frame " << f->index << ": tracked between the initial keyframes, " << inliers << " inliers";
    if (inliers < options_.min_tracked_inliers) continue;
    RecordFramePose(*f);
    known.push_back({f->t_ns, f->cam_from_world});
    ++tracked;
  }
  return tracked;
}

int Slam::Impl::TrackBackwards(int64_t kf0, WorkingFrame first, const WorkingFrame& cur,
                               const std::vector<WorkingFrame*>& frames) {
  if (frames.empty()) return 0;
  const std::vector<WorkingFrame*> order = NearestInTimeFirst(frames, first.t_ns);
  // The forward run's state, given back at the end (the caller makes `cur` the last frame).
  const int64_t ref_kf = ref_kf_, last_kf = last_kf_;
  const TimestampNs last_kf_t = last_kf_t_;
  // The tracker runs as on live video, from kf0 away from kf1: the motion from the second
  // initial keyframe to the first, per frame, predicts the next; keyframes are made (and
  // mapped) as usual, so the map grows back over the frames it missed.
  const int64_t apart = std::max<int64_t>(1, std::abs(first.index - cur.index));
  velocity_ = Interpolate(Rigid3d::Identity(), first.cam_from_world * cur.cam_from_world.Inverse(),
                          1.0 / static_cast<double>(apart));
  velocity_dt_ns_ = (first.t_ns - cur.t_ns) / apart;
  have_velocity_ = true;
  last_frame_ = std::move(first);
  have_last_ = true;
  ref_kf_ = last_kf_ = kf0;
  last_kf_t_ = last_frame_.t_ns;
  int tracked = 0, lost_in_a_row = 0;
  for (WorkingFrame* f : order) {
    if (TrackFrame(f)) {
      VLOG(2) << "frame " << f->index << ": tracked backwards from the initial keyframes";
      AcceptTrackedFrame(std::move(*f));
      lost_in_a_row = 0;
      ++tracked;
    } else {
      VLOG(1) << "frame " << f->index << ": not tracked backwards from the initial keyframes";
      have_velocity_ = false;
      if (++lost_in_a_row >= options_.lost_frames_before_new_map) break;
    }
  }
  ref_kf_ = ref_kf;
  last_kf_ = last_kf;
  last_kf_t_ = last_kf_t;
  have_velocity_ = false;
  return tracked;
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
  // Each point once, at its first occurrence (keyframe order, then keypoint order), without
  // a hash set's node per point.
  std::vector<int64_t> ids;
  for (int64_t kf_id : kfs) {
    for (int64_t pid : map_.keyframe(kf_id)->point_ids) {
      if (pid >= 0) ids.push_back(pid);
    }
  }
  std::vector<std::pair<int64_t, int>> order(ids.size());
  for (size_t i = 0; i < ids.size(); ++i) order[i] = {ids[i], static_cast<int>(i)};
  std::sort(order.begin(), order.end());
  std::vector<char> first(ids.size(), 0);
  for (size_t i = 0; i < order.size(); ++i) {
    if (i == 0 || order[i].first != order[i - 1].first) first[order[i].second] = 1;
  }
  out.reserve(order.size());
  for (size_t i = 0; i < ids.size(); ++i) {
    if (!first[i]) continue;
    const MapPoint* mp = map_.point(ids[i]);
    if (mp == nullptr || mp->bad) continue;
    out.push_back(CopyOf(*mp));
  }
  return out;
}

// Projects `points` through `start`, matches them in the frame within `radius` (times the
// level scale), and optimises the pose from all matches. With keep_existing, matches the
// frame already has are kept and only unmatched keypoints can be claimed. Returns inliers.
int Slam::Impl::MatchAndOptimise(WorkingFrame* frame, const std::vector<PointCopy>& points, double radius,
                                 const Rigid3d& start, bool keep_existing) {
  const FrameFeatures& f = frame->features;
  // Sorted id arrays instead of hash sets: one allocation, not one per point (the local map
  // holds thousands of points, and this runs several times per frame).
  std::vector<int64_t> already;
  if (keep_existing) {
    for (int64_t pid : frame->point_ids) {
      if (pid >= 0) already.push_back(pid);
    }
    std::sort(already.begin(), already.end());
  } else {
    std::fill(frame->point_ids.begin(), frame->point_ids.end(), kNoPoint);
  }
  const Eigen::Vector3d centre = start.Inverse().translation;
  std::vector<Eigen::Vector2d> predicted;
  std::vector<int> levels;
  std::vector<int> which;
  predicted.reserve(points.size());
  levels.reserve(points.size());
  which.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const PointCopy& p = points[i];
    if (!already.empty() && std::binary_search(already.begin(), already.end(), p.id)) continue;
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
  }
  if (!predicted.empty()) {
    cv::Mat descriptors(static_cast<int>(which.size()), 32, CV_8U);
    for (size_t q = 0; q < which.size(); ++q) {
      points[which[q]].descriptor.copyTo(descriptors.row(static_cast<int>(q)));
    }
    const std::vector<int> found = MatchByProjection(predicted, levels, descriptors, f, radius, options_.match);
    for (size_t q = 0; q < found.size(); ++q) {
      const int kp = found[q];
      if (kp < 0) continue;
      if (keep_existing && frame->point_ids[kp] >= 0) continue;
      frame->point_ids[kp] = points[which[q]].id;
    }
  }
  // Pose from all matches.
  // id -> point; the last of equal ids, as a map assignment would keep.
  std::vector<std::pair<int64_t, int>> by_id(points.size());
  for (size_t i = 0; i < points.size(); ++i) by_id[i] = {points[i].id, static_cast<int>(i)};
  std::sort(by_id.begin(), by_id.end());
  std::vector<PoseObservation> obs;
  std::vector<int> obs_kp;
  for (size_t k = 0; k < frame->point_ids.size(); ++k) {
    const int64_t pid = frame->point_ids[k];
    if (pid < 0) continue;
    auto it = std::upper_bound(by_id.begin(), by_id.end(), std::make_pair(pid, std::numeric_limits<int>::max()));
    if (it == by_id.begin() || std::prev(it)->first != pid) {
      frame->point_ids[k] = kNoPoint;
      continue;
    }
    const PointCopy& point = points[std::prev(it)->second];
    const cv::KeyPoint& kp = f.keypoints[k];
    obs.push_back({point.p, Eigen::Vector2d(kp.pt.x, kp.pt.y), f.level_scale[kp.octave]});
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

Rigid3d Slam::Impl::PredictPose(const WorkingFrame& frame) const {
  if (!have_velocity_) return last_frame_.cam_from_world;
  const TimestampNs dt = frame.t_ns - last_frame_.t_ns;
  if (velocity_dt_ns_ <= 0 || dt <= 0 || dt == velocity_dt_ns_) return velocity_ * last_frame_.cam_from_world;
  // Irregular frame times: the same motion per second, not per frame (bounded: a long gap
  // is better predicted short than far past the last frame).
  const double ratio = std::min(4.0, static_cast<double>(dt) / static_cast<double>(velocity_dt_ns_));
  return Interpolate(Rigid3d::Identity(), velocity_, ratio) * last_frame_.cam_from_world;
}

std::vector<PointCopy> Slam::Impl::LastFramePoints() {
  std::vector<PointCopy> out;
  if (!have_last_) return out;
  std::lock_guard<std::mutex> lock(map_.mutex());
  std::unordered_set<int64_t> added;
  auto add = [&](int64_t pid) {
    if (pid < 0 || !added.insert(pid).second) return;
    const MapPoint* mp = map_.point(pid);
    if (mp == nullptr || mp->bad) return;
    out.push_back(CopyOf(*mp));
  };
  for (int64_t pid : last_frame_.point_ids) add(pid);
  const SlamKeyframe* kf = last_kf_ >= 0 ? map_.keyframe(last_kf_) : nullptr;
  if (kf != nullptr && !kf->bad && kf->frame_index == last_frame_.index && kf->map_id == map_id_) {
    for (int64_t pid : kf->point_ids) add(pid);
  }
  return out;
}

bool Slam::Impl::TrackFrame(WorkingFrame* frame) {
  // 1. Motion model: the last frame's points through the predicted pose; wider if that fails.
  const int min_first = std::max(10, options_.min_tracked_inliers / 2);
  int inliers = 0;
  bool ok = false;
  const Rigid3d predicted = PredictPose(*frame);
  auto by_motion = [&](const std::vector<PointCopy>& points, const char* what) {
    if (points.empty()) return false;
    inliers = MatchAndOptimise(frame, points, options_.track_radius_px, predicted, false);
    int wide = -1, still = -1;
    if (inliers < min_first) wide = inliers = MatchAndOptimise(frame, points, options_.track_wide_radius_px, predicted, false);
    if (inliers < min_first && have_velocity_) {
      still = inliers = MatchAndOptimise(frame, points, options_.track_wide_radius_px, last_frame_.cam_from_world, false);
    }
    VLOG(2) << "frame " << frame->index << ": " << what << " " << points.size() << " points, " << inliers
            << " inliers (wide " << wide << ", from the last pose " << still << ")";
    return inliers >= min_first;
  };
  if (have_last_) {
    ok = by_motion(LastFramePoints(), "last frame");
    bool mapper_busy = false;
    if (!ok && !options_.deterministic) {
      std::lock_guard<std::mutex> lock(idle_mutex_);
      mapper_busy = keyframes_pending_ > 0;
    }
    if (mapper_busy) {
      // The last keyframe is still in local mapping: its new points are what this frame
      // needs when the drone moves far per frame (deterministic mode has them already).
      WaitForMapper(0);
      ok = by_motion(LastFramePoints(), "last frame after mapping");
    }
    if (!ok) {
      // The local map around the last frame (more points than it matched itself).
      int64_t unused = -1;
      ok = by_motion(LocalMapPoints(last_frame_, &unused), "local map");
    }
  }
  if (!ok) {
    // 2. Recovery against the recent keyframes, then relocalisation against more of them.
    VLOG(1) << "frame " << frame->index << ": the motion model failed (" << inliers << " inliers), recovering";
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
  const int64_t mapped_before = KeyframesMapped();
  int64_t best_kf = -1;
  const std::vector<PointCopy> local = LocalMapPoints(*frame, &best_kf);
  inliers = MatchAndOptimise(frame, local, options_.refine_radius_px, frame->cam_from_world, true);
  if (inliers < options_.min_tracked_inliers) return false;
  if (best_kf >= 0) ref_kf_ = best_kf;
  bool need_keyframe = NeedKeyframe(*frame, inliers);
  if (need_keyframe) {
    // Aerial video sees new ground all the time: the next frames need the points the mapper
    // triangulates from the previous keyframe. In replay the tracker waits for them rather
    // than run ahead into an empty map (live mode with frame dropping: wave 2).
    WaitForMapper(options_.max_keyframes_in_mapping - 1);
    if (KeyframesMapped() != mapped_before) {
      // The mapper finished a keyframe after this frame's local map was taken: the points
      // it triangulated (the new ground this frame shares with that keyframe) were not
      // matched. A keyframe made without them starts with fewer points and a weaker link to
      // its predecessor, and on a flight where every frame is a keyframe that compounds
      // until tracking is lost. So match the local map again before the frame becomes one.
      best_kf = -1;
      const std::vector<PointCopy> fresh = LocalMapPoints(*frame, &best_kf);
      const Rigid3d first = frame->cam_from_world;
      const std::vector<int64_t> first_ids = frame->point_ids;
      const int again = MatchAndOptimise(frame, fresh, options_.refine_radius_px, first, true);
      VLOG(2) << "frame " << frame->index << ": local map again after mapping, " << fresh.size() << " points, "
              << inliers << " -> " << again << " inliers";
      if (again >= inliers) {
        inliers = again;
        if (best_kf >= 0) ref_kf_ = best_kf;
        need_keyframe = NeedKeyframe(*frame, inliers);
      } else {
        frame->cam_from_world = first;
        frame->point_ids = first_ids;
      }
    }
  }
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
  // A frame kept from before the map existed may have no image left (KeepForBackfill).
  if (need_keyframe && !frame->image.empty()) MakeKeyframe(*frame);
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
        points.push_back(CopyOf(*mp));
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

void Slam::Impl::AcceptTrackedFrame(WorkingFrame frame) {
  if (have_last_) {
    velocity_ = frame.cam_from_world * last_frame_.cam_from_world.Inverse();
    velocity_dt_ns_ = frame.t_ns - last_frame_.t_ns;
    have_velocity_ = true;
  }
  RecordFramePose(frame);
  last_frame_ = std::move(frame);
  have_last_ = true;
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

}  // namespace orthofuse
