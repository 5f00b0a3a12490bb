#include "core/slam_map.h"

#include <algorithm>

#include "core/orb_extractor.h"

namespace orthofuse {

SlamKeyframe* SlamMap::AddKeyframe(std::unique_ptr<SlamKeyframe> kf) {
  SlamKeyframe* raw = kf.get();
  keyframes_[kf->id] = std::move(kf);
  return raw;
}

MapPoint* SlamMap::AddPoint(std::unique_ptr<MapPoint> point) {
  MapPoint* raw = point.get();
  points_[point->id] = std::move(point);
  return raw;
}

SlamKeyframe* SlamMap::keyframe(int64_t id) {
  auto it = keyframes_.find(id);
  return it == keyframes_.end() ? nullptr : it->second.get();
}

MapPoint* SlamMap::point(int64_t id) {
  auto it = points_.find(id);
  return it == points_.end() ? nullptr : it->second.get();
}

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
    if (it != points_.end() && it->second->bad) points_.erase(it);
  }
  bad_points_.clear();
}

void SlamMap::UpdatePointGeometry(int64_t point_id) {
  MapPoint* mp = point(point_id);
  if (mp == nullptr || mp->bad || mp->observations.empty()) return;
  std::vector<cv::Mat> descriptors;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  int n = 0;
  int64_t newest = -1;
  int newest_kp = -1;
  for (const auto& [kf_id, kp] : mp->observations) {
    SlamKeyframe* kf = keyframe(kf_id);
    if (kf == nullptr || kf->bad || kp < 0 || kp >= kf->features.descriptors.rows) continue;
    descriptors.push_back(kf->features.descriptors.row(kp));
    const Eigen::Vector3d ray = mp->p_in_world - kf->Centre();
    if (ray.norm() > 0) direction += ray.normalized();
    ++n;
    if (kf_id > newest) {
      newest = kf_id;
      newest_kp = kp;
    }
  }
  if (n == 0) return;
  mp->view_direction = direction.normalized();
  // Distance range at which the point's ORB scale can be matched (ORB-SLAM's
  // UpdateNormalAndDepth), from the newest observation.
  SlamKeyframe* ref = keyframe(newest);
  const FrameFeatures& f = ref->features;
  const double dist = (mp->p_in_world - ref->Centre()).norm();
  const int level = f.keypoints[newest_kp].octave;
  const double level_factor = level < static_cast<int>(f.level_scale.size()) ? f.level_scale[level] : 1.0;
  const int levels = static_cast<int>(f.level_scale.size());
  mp->max_distance = dist * level_factor;
  mp->min_distance = mp->max_distance / (levels > 0 ? f.level_scale[levels - 1] : 1.0);
  // Descriptor: the one with the least median distance to the others.
  if (descriptors.size() <= 2) {
    mp->descriptor = descriptors.back().clone();
    return;
  }
  const size_t m = descriptors.size();
  std::vector<std::vector<int>> d(m, std::vector<int>(m, 0));
  for (size_t i = 0; i < m; ++i) {
    for (size_t j = i + 1; j < m; ++j) {
      d[i][j] = d[j][i] = DescriptorDistance(descriptors[i], descriptors[j]);
    }
  }
  int best_median = 1 << 30;
  size_t best = 0;
  for (size_t i = 0; i < m; ++i) {
    std::vector<int> row = d[i];
    std::nth_element(row.begin(), row.begin() + (m - 1) / 2, row.end());
    const int median = row[(m - 1) / 2];
    if (median < best_median) {
      best_median = median;
      best = i;
    }
  }
  mp->descriptor = descriptors[best].clone();
}

std::vector<int64_t> SlamMap::BestCovisible(int64_t kf_id, int n) const {
  auto it = keyframes_.find(kf_id);
  if (it == keyframes_.end()) return {};
  std::vector<std::pair<int, int64_t>> ranked;
  for (const auto& [other, weight] : it->second->covisibility) {
    auto o = keyframes_.find(other);
    if (o == keyframes_.end() || o->second->bad) continue;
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
  auto it = keyframes_.find(kf_id);
  if (it == keyframes_.end()) return 1.0;
  const SlamKeyframe& kf = *it->second;
  std::vector<double> depths;
  for (int64_t pid : kf.point_ids) {
    if (pid < 0) continue;
    auto p = points_.find(pid);
    if (p == points_.end() || p->second->bad) continue;
    depths.push_back((kf.cam_from_world * p->second->p_in_world).z());
  }
  if (depths.empty()) return 1.0;
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  return depths[depths.size() / 2];
}

int SlamMap::TrackedPoints(int64_t kf_id, int min_observations) const {
  auto it = keyframes_.find(kf_id);
  if (it == keyframes_.end()) return 0;
  int n = 0;
  for (int64_t pid : it->second->point_ids) {
    if (pid < 0) continue;
    auto p = points_.find(pid);
    if (p == points_.end() || p->second->bad) continue;
    if (static_cast<int>(p->second->observations.size()) >= min_observations) ++n;
  }
  return n;
}

}  // namespace orthofuse
