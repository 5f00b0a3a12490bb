#include "core/slam/feature_matcher.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace orthofuse {
namespace {

constexpr int kHistogramBins = 30;

int Hamming(const uchar* a, const uchar* b) { return HammingDistance32(a, b); }

void CheckDescriptors(const cv::Mat& d, size_t expected_rows, const char* what) {
  if (d.rows == 0 && expected_rows == 0) return;
  if (d.type() != CV_8U || d.cols != 32 || static_cast<size_t>(d.rows) != expected_rows) {
    throw std::invalid_argument(std::string(what) + ": descriptors must be " + std::to_string(expected_rows) +
                                " x 32 CV_8U, got " + std::to_string(d.rows) + " x " + std::to_string(d.cols) +
                                " of type " + std::to_string(d.type()));
  }
}

void CheckOptions(const MatchOptions& options, const char* what) {
  std::string reason;
  if (!options.Check(&reason)) throw std::invalid_argument(std::string(what) + ": MatchOptions: " + reason);
}

// Best and second-best distance of `query` over `candidates` (rows of `d`).
struct Nearest {
  int best_index = -1;
  int best = 257;
  int second = 257;
};

template <typename Range>
Nearest FindNearest(const uchar* query, const cv::Mat& d, const Range& candidates) {
  Nearest n;
  for (int j : candidates) {
    const int dist = Hamming(query, d.ptr<uchar>(j));
    if (dist < n.best) {
      n.second = n.best;
      n.best = dist;
      n.best_index = j;
    } else if (dist < n.second) {
      n.second = dist;
    }
  }
  return n;
}

bool Accept(const Nearest& n, const MatchOptions& options) {
  if (n.best_index < 0 || n.best > options.max_distance) return false;
  return n.second > 256 || n.best < options.ratio * n.second;  // a lone candidate passes
}

// One-to-one assignment: query -> (target, distance); a target claimed twice goes to the
// better distance (the earlier query on ties). Returns for each query the target or -1.
std::vector<int> Resolve(const std::vector<int>& target, const std::vector<int>& distance, int num_targets) {
  std::vector<int> owner(num_targets, -1);
  std::vector<int> out(target.size(), -1);
  for (int q = 0; q < static_cast<int>(target.size()); ++q) {
    const int t = target[q];
    if (t < 0) continue;
    const int o = owner[t];
    if (o >= 0 && distance[o] <= distance[q]) continue;
    if (o >= 0) out[o] = -1;
    owner[t] = q;
    out[q] = t;
  }
  return out;
}

}  // namespace

bool MatchOptions::Check(std::string* reason) const {
  if (max_distance < 0 || max_distance > 256) return *reason = "max_distance: must be in [0, 256]", false;
  if (!(ratio > 0 && ratio <= 1)) return *reason = "ratio: must be in (0, 1]", false;
  if (max_level < -1) return *reason = "max_level: must be >= -1", false;
  return true;
}

std::vector<int> RotationConsistent(const std::vector<float>& angle_diff_deg) {
  std::vector<std::vector<int>> bins(kHistogramBins);
  for (int k = 0; k < static_cast<int>(angle_diff_deg.size()); ++k) {
    double a = std::fmod(static_cast<double>(angle_diff_deg[k]), 360.0);
    if (!std::isfinite(a)) continue;
    if (a < 0) a += 360.0;
    const int bin = std::min(kHistogramBins - 1, static_cast<int>(a * kHistogramBins / 360.0));
    bins[bin].push_back(k);
  }
  std::vector<int> order(kHistogramBins);
  for (int b = 0; b < kHistogramBins; ++b) order[b] = b;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return bins[a].size() > bins[b].size(); });
  std::vector<int> kept;
  const size_t top = bins[order[0]].size();
  for (int r = 0; r < 3; ++r) {
    const std::vector<int>& bin = bins[order[r]];
    if (bin.empty() || (r > 0 && bin.size() < 0.1 * top)) break;
    kept.insert(kept.end(), bin.begin(), bin.end());
  }
  std::sort(kept.begin(), kept.end());
  return kept;
}

std::vector<std::pair<int, int>> MatchInWindow(const FrameFeatures& ref, const FrameFeatures& cur,
                                               double window_px, const MatchOptions& options) {
  CheckOptions(options, "MatchInWindow");
  CheckDescriptors(ref.descriptors, ref.keypoints.size(), "MatchInWindow (ref)");
  CheckDescriptors(cur.descriptors, cur.keypoints.size(), "MatchInWindow (cur)");
  const int n = static_cast<int>(ref.keypoints.size());
  std::vector<int> target(n, -1), distance(n, 257);
  if (!(window_px >= 0) || cur.keypoints.empty()) return {};
  std::vector<int> candidates;
  for (int i = 0; i < n; ++i) {
    const cv::KeyPoint& kp = ref.keypoints[i];
    if (options.max_level >= 0 && kp.octave > options.max_level) continue;
    cur.FeaturesInArea(kp.pt.x, kp.pt.y, window_px, std::max(0, kp.octave - 1), kp.octave + 1, &candidates);
    const Nearest nearest = FindNearest(ref.descriptors.ptr<uchar>(i), cur.descriptors, candidates);
    if (!Accept(nearest, options)) continue;
    target[i] = nearest.best_index;
    distance[i] = nearest.best;
  }
  const std::vector<int> assigned = Resolve(target, distance, static_cast<int>(cur.keypoints.size()));
  std::vector<std::pair<int, int>> matches;
  for (int i = 0; i < n; ++i) {
    if (assigned[i] >= 0) matches.emplace_back(i, assigned[i]);
  }
  if (!options.check_orientation || matches.empty()) return matches;
  std::vector<float> diff(matches.size());
  for (size_t k = 0; k < matches.size(); ++k) {
    diff[k] = ref.keypoints[matches[k].first].angle - cur.keypoints[matches[k].second].angle;
  }
  std::vector<std::pair<int, int>> kept;
  for (int k : RotationConsistent(diff)) kept.push_back(matches[k]);
  return kept;
}

std::vector<int> MatchByProjection(const std::vector<Eigen::Vector2d>& predicted_px,
                                   const std::vector<int>& predicted_level,
                                   const cv::Mat& query_descriptors, const FrameFeatures& cur,
                                   double radius_px, const MatchOptions& options) {
  CheckOptions(options, "MatchByProjection");
  if (predicted_level.size() != predicted_px.size()) {
    throw std::invalid_argument("MatchByProjection: " + std::to_string(predicted_px.size()) + " pixels but " +
                                std::to_string(predicted_level.size()) + " levels");
  }
  CheckDescriptors(query_descriptors, predicted_px.size(), "MatchByProjection (query)");
  CheckDescriptors(cur.descriptors, cur.keypoints.size(), "MatchByProjection (cur)");
  const int n = static_cast<int>(predicted_px.size());
  std::vector<int> target(n, -1), distance(n, 257);
  const int num_levels = static_cast<int>(cur.level_scale.size());
  if (cur.keypoints.empty() || !(radius_px >= 0)) return target;
  std::vector<int> candidates;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d& p = predicted_px[i];
    if (!p.allFinite()) continue;
    const int level = std::clamp(predicted_level[i], 0, std::max(0, num_levels - 1));
    const double scale = num_levels > 0 ? cur.level_scale[level] : 1.0;
    cur.FeaturesInArea(p.x(), p.y(), radius_px * scale, level - 1, level + 1, &candidates);
    const Nearest nearest = FindNearest(query_descriptors.ptr<uchar>(i), cur.descriptors, candidates);
    if (!Accept(nearest, options)) continue;
    target[i] = nearest.best_index;
    distance[i] = nearest.best;
  }
  return Resolve(target, distance, static_cast<int>(cur.keypoints.size()));
}

std::vector<std::pair<int, int>> MatchBruteForce(const cv::Mat& descriptors_a, const cv::Mat& descriptors_b,
                                                 const MatchOptions& options) {
  CheckOptions(options, "MatchBruteForce");
  CheckDescriptors(descriptors_a, static_cast<size_t>(descriptors_a.rows), "MatchBruteForce (a)");
  CheckDescriptors(descriptors_b, static_cast<size_t>(descriptors_b.rows), "MatchBruteForce (b)");
  const int na = descriptors_a.rows, nb = descriptors_b.rows;
  std::vector<int> target(na, -1), distance(na, 257);
  struct AllRows {
    int n;
    struct It {
      int i;
      int operator*() const { return i; }
      It& operator++() { return ++i, *this; }
      bool operator!=(const It& o) const { return i != o.i; }
    };
    It begin() const { return {0}; }
    It end() const { return {n}; }
  };
  for (int i = 0; i < na; ++i) {
    const Nearest nearest = FindNearest(descriptors_a.ptr<uchar>(i), descriptors_b, AllRows{nb});
    if (!Accept(nearest, options)) continue;
    target[i] = nearest.best_index;
    distance[i] = nearest.best;
  }
  const std::vector<int> assigned = Resolve(target, distance, nb);
  std::vector<std::pair<int, int>> matches;
  for (int i = 0; i < na; ++i) {
    if (assigned[i] >= 0) matches.emplace_back(i, assigned[i]);
  }
  return matches;
}

}  // namespace orthofuse
