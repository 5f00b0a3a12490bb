// The SLAM's local mapping: triangulation, fusion, local BA, culling, the keyframe
// messages (Slam::Impl, core/slam_impl.h).
#include <Eigen/Core>
#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <map>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include "core/slam/internal/slam_impl.h"

namespace orthofuse {

// ---------------------------------------------------------------------------------------
// Local mapping.

void Slam::Impl::MapperLoop() {
  while (std::optional<int64_t> id = keyframe_queue_.Pop()) {
    ProcessKeyframe(*id);
    std::lock_guard<std::mutex> lock(idle_mutex_);
    --keyframes_pending_;
    ++keyframes_mapped_;
    idle_cv_.notify_all();
  }
}

int64_t Slam::Impl::KeyframesMapped() {
  std::lock_guard<std::mutex> lock(idle_mutex_);
  return keyframes_mapped_;
}

void Slam::Impl::WaitForMapper(int64_t max_pending) {
  if (options_.deterministic) return;
  std::unique_lock<std::mutex> lock(idle_mutex_);
  if (keyframes_pending_ <= max_pending) return;
  ba_abort_.store(true, std::memory_order_relaxed);
  idle_cv_.wait(lock, [&] { return keyframes_pending_ <= max_pending; });
  ba_abort_.store(false, std::memory_order_relaxed);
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

namespace {
// CPU time of the calling thread, ms: the mapper's own work, whatever else the machine runs.
double ThreadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

namespace slam_internal {

SolverThread::SolverThread() : thread_([this] { Loop(); }) {}

SolverThread::~SolverThread() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

double SolverThread::Run(const std::function<void()>& job) {
  std::unique_lock<std::mutex> lock(mutex_);
  job_ = &job;
  done_ = false;
  cv_.notify_all();
  cv_.wait(lock, [&] { return done_; });
  return cpu_ms_;
}

void SolverThread::Loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    cv_.wait(lock, [&] { return stop_ || job_ != nullptr; });
    if (job_ == nullptr) return;  // stop_ and nothing left to run
    const std::function<void()>* job = job_;
    lock.unlock();
    const double start = ThreadCpuMs();
    (*job)();
    const double cpu = ThreadCpuMs() - start;
    lock.lock();
    cpu_ms_ = cpu;
    job_ = nullptr;
    done_ = true;
    cv_.notify_all();
  }
}

}  // namespace slam_internal

void Slam::Impl::ProcessKeyframe(int64_t kf_id) {
  const auto start = std::chrono::steady_clock::now();
  const double start_cpu_ms = ThreadCpuMs();
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    SlamKeyframe* kf = map_.keyframe(kf_id);
    if (kf == nullptr || kf->bad) return;
    for (int64_t pid : kf->point_ids) {
      if (pid >= 0) map_.UpdatePointGeometry(pid);
    }
  }
  auto since_ms = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
  };
  CullRecentPoints(kf_id);
  auto t = std::chrono::steady_clock::now();
  const int created = TriangulateNewPoints(kf_id);
  const double triangulate_ms = since_ms(t);
  t = std::chrono::steady_clock::now();
  const int fused = FuseWithNeighbours(kf_id);
  const double fuse_ms = since_ms(t);
  t = std::chrono::steady_clock::now();
  const double ba_start_cpu_ms = ThreadCpuMs();
  double solver_cpu_ms = 0.0;
  const std::vector<int64_t> moved = LocalBundleAdjustment(kf_id, &solver_cpu_ms);
  const double ba_ms = since_ms(t);
  const double ba_cpu_ms = ThreadCpuMs() - ba_start_cpu_ms + solver_cpu_ms;
  t = std::chrono::steady_clock::now();
  std::vector<int64_t> culled;
  if (options_.cull_keyframes) culled = CullKeyframes(kf_id);
  const double cull_ms = since_ms(t);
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
    stats_.points = map_.num_good_points();
    stats_.keyframes_culled += static_cast<int64_t>(culled.size());
  }
  Emit(std::move(out));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  VLOG(1) << "keyframe " << kf_id << ": +" << created << " points, " << fused << " fused, " << moved.size()
          << " moved, " << culled.size() << " culled, " << ms << " ms (triangulation " << triangulate_ms
          << ", fusion " << fuse_ms << ", BA " << ba_ms << ", keyframe culling " << cull_ms << "; CPU "
          << ThreadCpuMs() - start_cpu_ms + solver_cpu_ms << " ms, BA " << ba_cpu_ms << ")";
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
    std::vector<int> candidates;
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
      const uchar* d0 = cur.f->descriptors.ptr<uchar>(static_cast<int>(k));
      int best = -1, best_d = 256, second_d = 256;
      // The candidates: within `half` of the segment's middle and 3 level-pixels across it,
      // gathered from the grid cells along the segment (a superset: the tests below decide),
      // in index order.
      const int min_level = std::max(0, kp.octave - 1), max_level = kp.octave + 1;
      const int top_level = std::min(max_level, static_cast<int>(n.f->level_scale.size()) - 1);
      const double across_max = 3.0 * n.f->level_scale[std::max(0, top_level)];
      const Eigen::Vector2d e0 = mid - half * dir, e1 = mid + half * dir;
      n.f->FeaturesNearSegment(e0.x(), e0.y(), e1.x(), e1.y(), across_max + 0.5, min_level, max_level,
                               &candidates);
      for (int c : candidates) {
        if (used1[c]) continue;
        const cv::KeyPoint& kq = n.f->keypoints[c];
        const Eigen::Vector2d q(kq.pt.x, kq.pt.y);
        if ((q - mid).squaredNorm() > half * half) continue;
        const Eigen::Vector2d off = q - a;
        const double across = std::abs(off.x() * dir.y() - off.y() * dir.x());
        if (across > 3.0 * n.f->level_scale[kq.octave]) continue;
        const int d = HammingDistance32(d0, n.f->descriptors.ptr<uchar>(c));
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

std::vector<int64_t> Slam::Impl::LocalBundleAdjustment(int64_t kf_id, double* solver_cpu_ms) {
  *solver_cpu_ms = 0.0;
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
  BundleAdjustmentOptions ba_options = options_.ba;
  if (options_.abort_ba_when_tracker_waits && !options_.deterministic) ba_options.abort = &ba_abort_;
  bool solved = false;
  if (ba_thread_ == nullptr) ba_thread_ = std::make_unique<SolverThread>();
  *solver_cpu_ms = ba_thread_->Run(
      [&] { solved = SolveBundleAdjustment(ba_options, &ba, extension.get(), &summary, &outliers); });
  if (!solved) {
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

}  // namespace orthofuse
