#include "core/slam/slam_map.h"

#include <algorithm>
#include <cstring>

#include "core/slam/orb_extractor.h"

namespace orthofuse {

namespace {
template <typename T>
void SetIndex(std::vector<T*>* index, int64_t id, T* value, int64_t max_id) {
  if (id < 0 || id >= max_id) return;
  if (static_cast<size_t>(id) >= index->size()) {
    if (value == nullptr) return;
    index->resize(std::max(static_cast<size_t>(id) + 1, 2 * index->size()), nullptr);
  }
  (*index)[static_cast<size_t>(id)] = value;
}
}  // namespace

SlamKeyframe* SlamMap::AddKeyframe(std::unique_ptr<SlamKeyframe> kf) {
  SlamKeyframe* raw = kf.get();
  keyframes_[kf->id] = std::move(kf);
  SetIndex(&keyframe_index_, raw->id, raw, kMaxIndexedId);
  return raw;
}

MapPoint* SlamMap::AddPoint(std::unique_ptr<MapPoint> point) {
  MapPoint* raw = point.get();
  points_[point->id] = std::move(point);
  SetIndex(&point_index_, raw->id, raw, kMaxIndexedId);
  return raw;
}

const SlamKeyframe* SlamMap::FindKeyframe(int64_t id) const {
  if (id >= 0 && id < kMaxIndexedId) {
    return static_cast<size_t>(id) < keyframe_index_.size() ? keyframe_index_[static_cast<size_t>(id)] : nullptr;
  }
  auto it = keyframes_.find(id);
  return it == keyframes_.end() ? nullptr : it->second.get();
}

const MapPoint* SlamMap::FindPoint(int64_t id) const {
  if (id >= 0 && id < kMaxIndexedId) {
    return static_cast<size_t>(id) < point_index_.size() ? point_index_[static_cast<size_t>(id)] : nullptr;
  }
  auto it = points_.find(id);
  return it == points_.end() ? nullptr : it->second.get();
}

SlamKeyframe* SlamMap::keyframe(int64_t id) { return const_cast<SlamKeyframe*>(FindKeyframe(id)); }

MapPoint* SlamMap::point(int64_t id) { return const_cast<MapPoint*>(FindPoint(id)); }

void SlamMap::AddObservation(int64_t kf_id, int kp, int64_t point_id) {
  SlamKeyframe* kf = keyframe(kf_id);
  MapPoint* mp = point(point_id);
  if (kf == nullptr || mp == nullptr || kp < 0 || kp >= static_cast<int>(kf->point_ids.size())) {
    return;
  }
  if (mp->observations.count(kf_id)) return;  // a point is seen once per keyframe
  if (kf->point_ids[kp] >= 0 && kf->point_ids[kp] != point_id) {
    EraseObservation(kf_id, kf->point_ids[kp]);
  }
  for (const auto& [other, unused] : mp->observations) {
    (void)unused;
    if (other == kf_id) continue;
    ++kf->covisibility[other];
    if (SlamKeyframe* o = keyframe(other)) ++o->covisibility[kf_id];
  }
  mp->observations[kf_id] = kp;
  mp->descriptor_stale = true;
  kf->point_ids[kp] = point_id;
}

void SlamMap::EraseObservation(int64_t kf_id, int64_t point_id) {
  SlamKeyframe* kf = keyframe(kf_id);
  MapPoint* mp = point(point_id);
  if (mp == nullptr) return;
  auto it = mp->observations.find(kf_id);
  if (it == mp->observations.end()) return;
  if (kf != nullptr && it->second >= 0 && it->second < static_cast<int>(kf->point_ids.size()) &&
      kf->point_ids[it->second] == point_id) {
    kf->point_ids[it->second] = -1;
  }
  mp->observations.erase(it);
  mp->descriptor_stale = true;
  for (const auto& [other, unused] : mp->observations) {
    (void)unused;
    auto dec = [](std::map<int64_t, int>* cov, int64_t id) {
      auto c = cov->find(id);
      if (c != cov->end() && --c->second <= 0) cov->erase(c);
    };
    if (kf != nullptr) dec(&kf->covisibility, other);
    if (SlamKeyframe* o = keyframe(other)) dec(&o->covisibility, kf_id);
  }
  if (mp->observations.size() < 2 && !mp->bad) ErasePoint(point_id);
}

void SlamMap::ErasePoint(int64_t point_id) {
  MapPoint* mp = point(point_id);
  if (mp == nullptr || mp->bad) return;
  mp->bad = true;
  bad_points_.push_back(point_id);
  const std::map<int64_t, int> observations = mp->observations;
  for (const auto& [kf_id, kp] : observations) {
    SlamKeyframe* kf = keyframe(kf_id);
    if (kf != nullptr && kp >= 0 && kp < static_cast<int>(kf->point_ids.size()) &&
        kf->point_ids[kp] == point_id) {
      kf->point_ids[kp] = -1;
    }
  }
  // Covisibility counts between the observers drop by one for each pair.
  for (auto a = observations.begin(); a != observations.end(); ++a) {
    for (auto b = std::next(a); b != observations.end(); ++b) {
      SlamKeyframe* ka = keyframe(a->first);
      SlamKeyframe* kb = keyframe(b->first);
      if (ka != nullptr) {
        auto c = ka->covisibility.find(b->first);
        if (c != ka->covisibility.end() && --c->second <= 0) ka->covisibility.erase(c);
      }
      if (kb != nullptr) {
        auto c = kb->covisibility.find(a->first);
        if (c != kb->covisibility.end() && --c->second <= 0) kb->covisibility.erase(c);
      }
    }
  }
  mp->observations.clear();
}

void SlamMap::EraseKeyframe(int64_t kf_id) {
  SlamKeyframe* kf = keyframe(kf_id);
  if (kf == nullptr || kf->bad) return;
  const std::vector<int64_t> ids = kf->point_ids;
  for (int64_t pid : ids) {
    if (pid >= 0) EraseObservation(kf_id, pid);
  }
  for (const auto& [other, unused] : kf->covisibility) {
    (void)unused;
    if (SlamKeyframe* o = keyframe(other)) o->covisibility.erase(kf_id);
  }
  kf->covisibility.clear();
  kf->bad = true;
}

void SlamMap::ReplacePoint(int64_t from, int64_t to) {
  MapPoint* a = point(from);
  MapPoint* b = point(to);
  if (a == nullptr || b == nullptr || a->bad || b->bad || from == to) return;
  const std::map<int64_t, int> observations = a->observations;
  const int visible = a->visible, found = a->found;
  ErasePoint(from);
  for (const auto& [kf_id, kp] : observations) {
    SlamKeyframe* kf = keyframe(kf_id);
    if (kf == nullptr || kf->bad || b->observations.count(kf_id) || kf->point_ids[kp] >= 0) continue;
    AddObservation(kf_id, kp, to);
  }
  b->visible += visible;
  b->found += found;
  UpdatePointGeometry(to);
}

void SlamMap::PurgeBadPoints() {
  // Only the points made bad since the last purge (a scan of every point each keyframe
  // grew with the flight).
  for (int64_t id : bad_points_) {
    auto it = points_.find(id);
    if (it != points_.end() && it->second->bad) {
      SetIndex(&point_index_, id, static_cast<MapPoint*>(nullptr), kMaxIndexedId);
      points_.erase(it);
    }
  }
  bad_points_.clear();
}

void SlamMap::UpdatePointGeometry(int64_t point_id) {
  MapPoint* mp = point(point_id);
  if (mp == nullptr || mp->bad || mp->observations.empty()) return;
  // Raw descriptor rows (no cv::Mat headers: this runs for every point after each local BA).
  thread_local std::vector<const uchar*> descriptors;
  descriptors.clear();
  const bool want_descriptor = mp->descriptor_stale || mp->descriptor.empty();
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  int n = 0;
  const SlamKeyframe* ref = nullptr;  // the newest observation's keyframe
  int newest_kp = -1;
  for (const auto& [kf_id, kp] : mp->observations) {
    const SlamKeyframe* kf = keyframe(kf_id);
    if (kf == nullptr || kf->bad || kp < 0 || kp >= kf->features.descriptors.rows) continue;
    if (want_descriptor) descriptors.push_back(kf->features.descriptors.ptr<uchar>(kp));
    const Eigen::Vector3d ray = mp->p_in_world - kf->Centre();
    if (ray.norm() > 0) direction += ray.normalized();
    ++n;
    ref = kf;  // observations are in increasing keyframe id order
    newest_kp = kp;
  }
  if (n == 0) return;
  mp->view_direction = direction.normalized();
  // Distance range at which the point's ORB scale can be matched (ORB-SLAM's
  // UpdateNormalAndDepth), from the newest observation.
  const FrameFeatures& f = ref->features;
  const double dist = (mp->p_in_world - ref->Centre()).norm();
  const int level = f.keypoints[newest_kp].octave;
  const double level_factor = level < static_cast<int>(f.level_scale.size()) ? f.level_scale[level] : 1.0;
  const int levels = static_cast<int>(f.level_scale.size());
  mp->max_distance = dist * level_factor;
  mp->min_distance = mp->max_distance / (levels > 0 ? f.level_scale[levels - 1] : 1.0);
  if (!want_descriptor) return;
  mp->descriptor_stale = false;
  // Descriptor: the one with the least median distance to the others.
  auto take = [&](const uchar* d) {
    // In place when no copy shares the row (copies are made under the map's lock, which the
    // caller holds); else a fresh row, so that copies handed out keep theirs.
    const cv::Mat& old = mp->descriptor;
    const bool sole = old.rows == 1 && old.cols == 32 && old.type() == CV_8U && old.u != nullptr &&
                      __atomic_load_n(&old.u->refcount, __ATOMIC_ACQUIRE) == 1;
    if (!sole) mp->descriptor = cv::Mat(1, 32, CV_8U);
    std::memcpy(mp->descriptor.ptr<uchar>(0), d, 32);
  };
  if (descriptors.size() <= 2) {
    take(descriptors.back());
    return;
  }
  const size_t m = descriptors.size();
  thread_local std::vector<int> d;
  thread_local std::vector<int> row;
  d.assign(m * m, 0);
  for (size_t i = 0; i < m; ++i) {
    for (size_t j = i + 1; j < m; ++j) {
      d[i * m + j] = d[j * m + i] = HammingDistance32(descriptors[i], descriptors[j]);
    }
  }
  int best_median = 1 << 30;
  size_t best = 0;
  for (size_t i = 0; i < m; ++i) {
    row.assign(d.begin() + static_cast<std::ptrdiff_t>(i * m), d.begin() + static_cast<std::ptrdiff_t>((i + 1) * m));
    std::nth_element(row.begin(), row.begin() + (m - 1) / 2, row.end());
    const int median = row[(m - 1) / 2];
    if (median < best_median) {
      best_median = median;
      best = i;
    }
  }
  take(descriptors[best]);
}

std::vector<int64_t> SlamMap::BestCovisible(int64_t kf_id, int n) const {
  const SlamKeyframe* kf = FindKeyframe(kf_id);
  if (kf == nullptr) return {};
  std::vector<std::pair<int, int64_t>> ranked;
  for (const auto& [other, weight] : kf->covisibility) {
    const SlamKeyframe* o = FindKeyframe(other);
    if (o == nullptr || o->bad) continue;
    ranked.push_back({weight, other});
  }
  // Ties broken by id so that the result is deterministic.
  std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second > b.second;
  });
  std::vector<int64_t> out;
  for (const auto& r : ranked) {
    if (static_cast<int>(out.size()) >= n) break;
    out.push_back(r.second);
  }
  return out;
}

std::vector<int64_t> SlamMap::KeyframesOfMap(int map_id) const {
  std::vector<int64_t> out;
  for (const auto& [id, kf] : keyframes_) {
    if (!kf->bad && kf->map_id == map_id) out.push_back(id);
  }
  return out;
}

double SlamMap::MedianDepth(int64_t kf_id) const {
  const SlamKeyframe* found = FindKeyframe(kf_id);
  if (found == nullptr) return 1.0;
  const SlamKeyframe& kf = *found;
  std::vector<double> depths;
  for (int64_t pid : kf.point_ids) {
    if (pid < 0) continue;
    const MapPoint* p = FindPoint(pid);
    if (p == nullptr || p->bad) continue;
    depths.push_back((kf.cam_from_world * p->p_in_world).z());
  }
  if (depths.empty()) return 1.0;
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  return depths[depths.size() / 2];
}

int SlamMap::TrackedPoints(int64_t kf_id, int min_observations) const {
  const SlamKeyframe* kf = FindKeyframe(kf_id);
  if (kf == nullptr) return 0;
  int n = 0;
  for (int64_t pid : kf->point_ids) {
    if (pid < 0) continue;
    const MapPoint* p = FindPoint(pid);
    if (p == nullptr || p->bad) continue;
    if (static_cast<int>(p->observations.size()) >= min_observations) ++n;
  }
  return n;
}

}  // namespace orthofuse
