#include "core/slam/orb_extractor.h"

#include <glog/logging.h>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <limits>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <queue>
#include <stdexcept>

namespace orthofuse {
namespace {

constexpr int kPatchSize = 31;      // rBRIEF patch, pixels at the keypoint's level
constexpr int kHalfPatch = 15;      // radius of the intensity-centroid disc
constexpr int kEdge = 19;           // keypoints stay this far from a level's border: the rotated
                                    // BRIEF pattern reaches ~18.4 px, the centroid disc 15 px
constexpr int kFastRadius = 3;      // FAST's Bresenham circle; OpenCV skips this margin

// Half-widths of the centroid disc per row: |u| <= umax[|v|] inside radius kHalfPatch.
std::vector<int> DiscHalfWidths() {
  std::vector<int> umax(kHalfPatch + 1);
  for (int v = 0; v <= kHalfPatch; ++v) {
    umax[v] = static_cast<int>(std::floor(std::sqrt(kHalfPatch * kHalfPatch + 0.5 - v * v)));
  }
  return umax;
}

// Orientation by intensity centroid (Rosin), degrees in [0, 360).
float CentroidAngle(const cv::Mat& image, const cv::Point2f& pt, const std::vector<int>& umax) {
  const int cx = cvRound(pt.x), cy = cvRound(pt.y);
  int64_t m01 = 0, m10 = 0;
  for (int v = -kHalfPatch; v <= kHalfPatch; ++v) {
    const uchar* row = image.ptr<uchar>(cy + v);
    const int w = umax[std::abs(v)];
    int64_t row_sum = 0;
    for (int u = -w; u <= w; ++u) {
      const int value = row[cx + u];
      m10 += u * value;
      row_sum += value;
    }
    m01 += v * row_sum;
  }
  return cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
}

// A quadtree node over keypoint indices.
struct QuadNode {
  float x0, y0, x1, y1;
  std::vector<int> members;
};

// Keeps at most `quota` of `kps`, spread over the area: splits the most populated node of a
// quadtree until there are `quota` non-empty nodes (or nothing can be split), then keeps the
// strongest corner of each node. Deterministic (ties go to the lower index).
std::vector<cv::KeyPoint> DistributeQuadtree(const std::vector<cv::KeyPoint>& kps, int quota,
                                             float x0, float y0, float x1, float y1) {
  if (static_cast<int>(kps.size()) <= quota) return kps;
  std::vector<QuadNode> nodes;
  // Roots roughly square, so that a wide image is not split into thin slabs first.
  const float w = x1 - x0, h = y1 - y0;
  const int roots_x = std::max(1, static_cast<int>(std::lround(w / h)));
  const int roots_y = std::max(1, static_cast<int>(std::lround(h / w)));
  for (int j = 0; j < roots_y; ++j) {
    for (int i = 0; i < roots_x; ++i) {
      nodes.push_back({x0 + w * i / roots_x, y0 + h * j / roots_y, x0 + w * (i + 1) / roots_x,
                       y0 + h * (j + 1) / roots_y, {}});
    }
  }
  for (int k = 0; k < static_cast<int>(kps.size()); ++k) {
    const int i = std::clamp(static_cast<int>((kps[k].pt.x - x0) / w * roots_x), 0, roots_x - 1);
    const int j = std::clamp(static_cast<int>((kps[k].pt.y - y0) / h * roots_y), 0, roots_y - 1);
    nodes[j * roots_x + i].members.push_back(k);
  }
  std::vector<bool> alive(nodes.size(), true);
  int num_leaves = 0;
  // Max-heap on population; the node id breaks ties so the order is deterministic.
  std::priority_queue<std::pair<size_t, int>> heap;
  for (int n = 0; n < static_cast<int>(nodes.size()); ++n) {
    if (nodes[n].members.empty()) {
      alive[n] = false;
      continue;
    }
    ++num_leaves;
    if (nodes[n].members.size() > 1) heap.push({nodes[n].members.size(), -n});
  }
  while (num_leaves < quota && !heap.empty()) {
    const int n = -heap.top().second;
    heap.pop();
    const QuadNode parent = nodes[n];
    if (parent.x1 - parent.x0 < 1.0f && parent.y1 - parent.y0 < 1.0f) continue;  // sub-pixel
    alive[n] = false;
    --num_leaves;
    const float mx = 0.5f * (parent.x0 + parent.x1), my = 0.5f * (parent.y0 + parent.y1);
    QuadNode child[4] = {{parent.x0, parent.y0, mx, my, {}}, {mx, parent.y0, parent.x1, my, {}},
                         {parent.x0, my, mx, parent.y1, {}}, {mx, my, parent.x1, parent.y1, {}}};
    for (int k : parent.members) {
      child[(kps[k].pt.y >= my ? 2 : 0) + (kps[k].pt.x >= mx ? 1 : 0)].members.push_back(k);
    }
    for (QuadNode& c : child) {
      if (c.members.empty()) continue;
      nodes.push_back(std::move(c));
      alive.push_back(true);
      ++num_leaves;
      const int id = static_cast<int>(nodes.size()) - 1;
      if (nodes[id].members.size() > 1) heap.push({nodes[id].members.size(), -id});
    }
  }
  std::vector<int> kept;
  for (size_t n = 0; n < nodes.size(); ++n) {
    if (!alive[n]) continue;
    int best = nodes[n].members.front();
    for (int k : nodes[n].members) {
      if (kps[k].response > kps[best].response || (kps[k].response == kps[best].response && k < best)) best = k;
    }
    kept.push_back(best);
  }
  // The last round of splits may overshoot by up to 3: drop the weakest.
  std::sort(kept.begin(), kept.end(), [&](int a, int b) {
    return kps[a].response != kps[b].response ? kps[a].response > kps[b].response : a < b;
  });
  if (static_cast<int>(kept.size()) > quota) kept.resize(quota);
  std::sort(kept.begin(), kept.end());
  std::vector<cv::KeyPoint> out;
  out.reserve(kept.size());
  for (int k : kept) out.push_back(kps[k]);
  return out;
}

// FAST corners of one level inside [kEdge, size - kEdge), level pixels: the whole level at
// `threshold`, then cells that found nothing again at `min_threshold`.
std::vector<cv::KeyPoint> DetectCorners(const cv::Mat& level, const OrbOptions& options) {
  const int x0 = kEdge, y0 = kEdge, x1 = level.cols - kEdge, y1 = level.rows - kEdge;
  std::vector<cv::KeyPoint> corners;
  if (x1 - x0 < 2 * kFastRadius || y1 - y0 < 2 * kFastRadius) return corners;
  const int m = kFastRadius;
  const cv::Rect area(x0 - m, y0 - m, x1 - x0 + 2 * m, y1 - y0 + 2 * m);
  cv::FAST(level(area), corners, options.fast_threshold, /*nonmaxSuppression=*/true);
  for (cv::KeyPoint& kp : corners) kp.pt += cv::Point2f(static_cast<float>(area.x), static_cast<float>(area.y));

  const int cols = std::max(1, (x1 - x0) / options.cell_size_px);
  const int rows = std::max(1, (y1 - y0) / options.cell_size_px);
  const double cell_w = static_cast<double>(x1 - x0) / cols, cell_h = static_cast<double>(y1 - y0) / rows;
  std::vector<int> count(cols * rows, 0);
  for (const cv::KeyPoint& kp : corners) {
    const int i = std::min(cols - 1, static_cast<int>((kp.pt.x - x0) / cell_w));
    const int j = std::min(rows - 1, static_cast<int>((kp.pt.y - y0) / cell_h));
    ++count[j * cols + i];
  }
  std::vector<cv::KeyPoint> cell_corners;
  // FAST inside one cell at `threshold`; returns how many corners it added.
  auto detect_in_cell = [&](const cv::Rect& inner, int threshold) {
    const cv::Rect cell(inner.x - m, inner.y - m, inner.width + 2 * m, inner.height + 2 * m);
    cv::FAST(level(cell), cell_corners, threshold, true);
    int added = 0;
    for (cv::KeyPoint kp : cell_corners) {
      kp.pt += cv::Point2f(static_cast<float>(cell.x), static_cast<float>(cell.y));
      if (inner.contains(cv::Point(static_cast<int>(kp.pt.x), static_cast<int>(kp.pt.y)))) {
        corners.push_back(kp);
        ++added;
      }
    }
    return added;
  };
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) {
      if (count[j * cols + i] > 0) continue;
      const int cx0 = x0 + static_cast<int>(std::lround(i * cell_w));
      const int cy0 = y0 + static_cast<int>(std::lround(j * cell_h));
      const int cx1 = x0 + static_cast<int>(std::lround((i + 1) * cell_w));
      const int cy1 = y0 + static_cast<int>(std::lround((j + 1) * cell_h));
      const cv::Rect inner(cx0, cy0, cx1 - cx0, cy1 - cy0);
      if (options.min_fast_threshold < options.fast_threshold && detect_in_cell(inner, options.min_fast_threshold) > 0) {
        continue;
      }
      // Still empty: a faint field. FAST starts finding corners at thresholds around the
      // local contrast / 2-3 (measured on blurred noise), so ask for that, never below 2
      // (below that it finds 8-bit quantisation and JPEG noise). On a field at 1/4 contrast
      // with sensor noise this triples the correct matches there (19 -> 59 of a frame's
      // ~480), at the cost of some strong-region features, whose quota it shares.
      if (options.adaptive_contrast_ratio <= 0) continue;
      cv::Scalar mean, stddev;
      cv::meanStdDev(level(inner), mean, stddev);
      const int threshold = static_cast<int>(std::lround(stddev[0] / options.adaptive_contrast_ratio));
      if (threshold >= 2 && threshold < options.min_fast_threshold) detect_in_cell(inner, threshold);
    }
  }
  return corners;
}

}  // namespace

bool OrbOptions::Check(std::string* reason) const {
  if (num_features < 100 || num_features > 20000) return *reason = "num_features: must be in [100, 20000]", false;
  if (num_levels < 1 || num_levels > 16) return *reason = "num_levels: must be in [1, 16]", false;
  if (!(scale_factor > 1.0 && scale_factor <= 2.0)) return *reason = "scale_factor: must be in (1, 2]", false;
  if (fast_threshold < 1 || fast_threshold > 255) return *reason = "fast_threshold: must be in [1, 255]", false;
  if (min_fast_threshold < 1 || min_fast_threshold > fast_threshold) {
    return *reason = "min_fast_threshold: must be in [1, fast_threshold]", false;
  }
  if (cell_size_px < 8 || cell_size_px > 256) return *reason = "cell_size_px: must be in [8, 256]", false;
  if (!(adaptive_contrast_ratio >= 0 && adaptive_contrast_ratio <= 100)) {
    return *reason = "adaptive_contrast_ratio: must be in [0, 100]", false;
  }
  return true;
}

OrbExtractor::OrbExtractor(const OrbOptions& options) : options_(options) {
  std::string reason;
  if (!options_.Check(&reason)) throw std::invalid_argument("OrbOptions: " + reason);
  const int levels = options_.num_levels;
  level_scale_.resize(levels);
  for (int l = 0; l < levels; ++l) level_scale_[l] = std::pow(options_.scale_factor, l);
  // Quota proportional to the level area: a geometric series with ratio 1 / scale^2.
  const double a = 1.0 / (options_.scale_factor * options_.scale_factor);
  const double first = options_.num_features * (1.0 - a) / (1.0 - std::pow(a, levels));
  level_quota_.resize(levels);
  int assigned = 0;
  for (int l = 1; l < levels; ++l) {
    level_quota_[l] = static_cast<int>(std::lround(first * std::pow(a, l)));
    assigned += level_quota_[l];
  }
  level_quota_[0] = options_.num_features - assigned;
}

namespace {

cv::Mat ToGray(const cv::Mat& image) {
  if (image.empty()) throw std::invalid_argument("OrbExtractor::Extract: empty image");
  if (image.type() == CV_8UC1) return image;
  if (image.type() == CV_8UC3) {
    cv::Mat gray;
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    return gray;
  }
  throw std::invalid_argument("OrbExtractor::Extract: image must be CV_8UC1 (or CV_8UC3), got type " +
                              std::to_string(image.type()));
}

// Levels too small to hold a feature stay empty.
std::vector<cv::Mat> BuildPyramid(const cv::Mat& gray, const std::vector<double>& level_scale) {
  std::vector<cv::Mat> pyramid(level_scale.size());
  pyramid[0] = gray;
  for (size_t l = 1; l < level_scale.size(); ++l) {
    const cv::Size size(static_cast<int>(std::lround(gray.cols / level_scale[l])),
                        static_cast<int>(std::lround(gray.rows / level_scale[l])));
    if (size.width < 2 * kEdge + 8 || size.height < 2 * kEdge + 8) break;
    cv::resize(pyramid[l - 1], pyramid[l], size, 0, 0, cv::INTER_LINEAR);
  }
  return pyramid;
}

// At most `quota` oriented keypoints of one level with their descriptors, in level pixels.
std::vector<cv::KeyPoint> ExtractLevel(const cv::Mat& level, int quota, const OrbOptions& options,
                                       const std::vector<int>& umax, cv::ORB& orb, cv::Mat* descriptors) {
  std::vector<cv::KeyPoint> kps =
      DistributeQuadtree(DetectCorners(level, options), quota, kEdge, kEdge, static_cast<float>(level.cols - kEdge),
                         static_cast<float>(level.rows - kEdge));
  for (cv::KeyPoint& kp : kps) {
    kp.angle = CentroidAngle(level, kp.pt, umax);
    kp.octave = 0;  // cv::ORB sees a one-level pyramid
    kp.size = static_cast<float>(kPatchSize);
  }
  // cv::ORB keeps the given angles and blurs the level itself (7x7, sigma 2) before the
  // binary tests; our keypoints are inside its border, so none is dropped (and if one were,
  // keypoints and descriptors would still correspond).
  if (!kps.empty()) orb.compute(level, kps, *descriptors);
  return kps;
}

}  // namespace

FrameFeatures OrbExtractor::Extract(const cv::Mat& image) const {
  const cv::Mat gray = ToGray(image);
  const int levels = options_.num_levels;
  FrameFeatures f;
  f.width = gray.cols;
  f.height = gray.rows;
  f.level_scale = level_scale_;
  f.level_sigma2.resize(levels);
  for (int l = 0; l < levels; ++l) f.level_sigma2[l] = level_scale_[l] * level_scale_[l];
  const std::vector<cv::Mat> pyramid = BuildPyramid(gray, level_scale_);

  // From the coarsest level down, so that what a small level cannot supply is asked of the
  // finer (larger) levels and the frame still gets about num_features.
  std::vector<std::vector<cv::KeyPoint>> per_level(levels);
  std::vector<cv::Mat> per_level_desc(levels);
  const std::vector<int> umax = DiscHalfWidths();
  // One per call: cv::ORB is not documented as safe for concurrent compute() calls.
  cv::Ptr<cv::ORB> orb = cv::ORB::create(options_.num_features, static_cast<float>(options_.scale_factor), 1,
                                         /*edgeThreshold=*/kEdge - kFastRadius, 0, 2, cv::ORB::HARRIS_SCORE,
                                         kPatchSize, options_.fast_threshold);
  int carry = 0;
  for (int l = levels - 1; l >= 0; --l) {
    const int quota = level_quota_[l] + carry;
    if (pyramid[l].empty() || quota <= 0) {
      carry = std::max(0, quota);
      continue;
    }
    const cv::Mat& level = pyramid[l];
    std::vector<cv::KeyPoint> kps = ExtractLevel(level, quota, options_, umax, *orb, &per_level_desc[l]);
    carry = std::max(0, quota - static_cast<int>(kps.size()));
    const double sx = static_cast<double>(gray.cols) / level.cols, sy = static_cast<double>(gray.rows) / level.rows;
    for (cv::KeyPoint& kp : kps) {
      // Pixel-centre convention of cv::resize: x0 = (x_l + 0.5) * s - 0.5.
      kp.pt.x = static_cast<float>((kp.pt.x + 0.5) * sx - 0.5);
      kp.pt.y = static_cast<float>((kp.pt.y + 0.5) * sy - 0.5);
      kp.octave = l;
      kp.size = static_cast<float>(kPatchSize * level_scale_[l]);
    }
    per_level[l] = std::move(kps);
  }
  if (carry > 0) VLOG(1) << "ORB: " << carry << " features short of " << options_.num_features;

  size_t total = 0;
  for (const auto& kps : per_level) total += kps.size();
  f.keypoints.reserve(total);
  f.descriptors.create(static_cast<int>(total), 32, CV_8U);
  int row = 0;
  for (int l = 0; l < levels; ++l) {
    if (per_level[l].empty()) continue;
    per_level_desc[l].copyTo(f.descriptors.rowRange(row, row + per_level_desc[l].rows));
    row += per_level_desc[l].rows;
    f.keypoints.insert(f.keypoints.end(), per_level[l].begin(), per_level[l].end());
  }
  f.BuildGrid();
  return f;
}

void FrameFeatures::BuildGrid() {
  grid_cols_ = std::max(1, static_cast<int>(std::ceil(width / kGridCellPx)));
  grid_rows_ = std::max(1, static_cast<int>(std::ceil(height / kGridCellPx)));
  const size_t cells = static_cast<size_t>(grid_cols_) * grid_rows_;
  std::vector<int> cell_of(keypoints.size());
  grid_start_.assign(cells + 1, 0);
  for (size_t k = 0; k < keypoints.size(); ++k) {
    const cv::Point2f& p = keypoints[k].pt;
    const int i = std::clamp(static_cast<int>(std::floor(p.x / kGridCellPx)), 0, grid_cols_ - 1);
    const int j = std::clamp(static_cast<int>(std::floor(p.y / kGridCellPx)), 0, grid_rows_ - 1);
    cell_of[k] = j * grid_cols_ + i;
    ++grid_start_[cell_of[k] + 1];
  }
  for (size_t c = 0; c < cells; ++c) grid_start_[c + 1] += grid_start_[c];
  grid_entries_.resize(keypoints.size());
  std::vector<int> fill(grid_start_.begin(), grid_start_.end() - 1);
  for (size_t k = 0; k < keypoints.size(); ++k) {  // increasing index within each cell
    const cv::KeyPoint& kp = keypoints[k];
    grid_entries_[fill[cell_of[k]]++] = {kp.pt.x, kp.pt.y, kp.octave, static_cast<int>(k)};
  }
  grid_num_points_ = keypoints.size();
}

std::vector<int> FrameFeatures::FeaturesInArea(double x, double y, double r, int min_level,
                                               int max_level) const {
  std::vector<int> out;
  FeaturesInArea(x, y, r, min_level, max_level, &out);
  return out;
}

void FrameFeatures::FeaturesInArea(double x, double y, double r, int min_level, int max_level,
                                   std::vector<int>* out) const {
  out->clear();
  if (!(r >= 0) || !std::isfinite(x) || !std::isfinite(y)) return;
  const double r2 = r * r;
  const int top = max_level >= 0 ? max_level : std::numeric_limits<int>::max();
  if (grid_num_points_ != keypoints.size() || grid_start_.empty()) {
    LOG_FIRST_N(WARNING, 1) << "FrameFeatures::FeaturesInArea: grid is stale, call BuildGrid()";
    for (int k = 0; k < static_cast<int>(keypoints.size()); ++k) {
      const cv::KeyPoint& kp = keypoints[k];
      if (kp.octave < min_level || kp.octave > top) continue;
      const double dx = kp.pt.x - x, dy = kp.pt.y - y;
      if (dx * dx + dy * dy <= r2) out->push_back(k);
    }
    return;
  }
  // Keypoints outside the image were clamped into the border cells: extend the range there.
  auto cell = [](double v, int n) { return std::clamp(static_cast<int>(std::floor(v / kGridCellPx)), 0, n - 1); };
  const int i0 = cell(x - r, grid_cols_), i1 = cell(x + r, grid_cols_);
  const int j0 = cell(y - r, grid_rows_), j1 = cell(y + r, grid_rows_);
  for (int j = j0; j <= j1; ++j) {
    // The cells i0..i1 of a row are contiguous in grid_entries_.
    const GridEntry* e = grid_entries_.data() + grid_start_[j * grid_cols_ + i0];
    const GridEntry* end = grid_entries_.data() + grid_start_[j * grid_cols_ + i1 + 1];
    for (; e != end; ++e) {
      if (e->octave < min_level || e->octave > top) continue;
      const double dx = e->x - x, dy = e->y - y;
      if (dx * dx + dy * dy <= r2) out->push_back(e->index);
    }
  }
  if (j1 > j0 || i1 > i0) std::sort(out->begin(), out->end());
}

void FrameFeatures::FeaturesNearSegment(double ax, double ay, double bx, double by, double w,
                                        int min_level, int max_level, std::vector<int>* out) const {
  out->clear();
  if (!(w >= 0) || !std::isfinite(ax) || !std::isfinite(ay) || !std::isfinite(bx) || !std::isfinite(by)) return;
  const double dx = bx - ax, dy = by - ay;
  const double len2 = dx * dx + dy * dy;
  const double w2 = w * w;
  const int top = max_level >= 0 ? max_level : std::numeric_limits<int>::max();
  auto near = [&](double px, double py) {
    const double t = len2 > 0 ? std::clamp(((px - ax) * dx + (py - ay) * dy) / len2, 0.0, 1.0) : 0.0;
    const double ex = px - (ax + t * dx), ey = py - (ay + t * dy);
    return ex * ex + ey * ey <= w2;
  };
  if (grid_num_points_ != keypoints.size() || grid_start_.empty()) {
    LOG_FIRST_N(WARNING, 1) << "FrameFeatures::FeaturesNearSegment: grid is stale, call BuildGrid()";
    for (int k = 0; k < static_cast<int>(keypoints.size()); ++k) {
      const cv::KeyPoint& kp = keypoints[k];
      if (kp.octave >= min_level && kp.octave <= top && near(kp.pt.x, kp.pt.y)) out->push_back(k);
    }
    return;
  }
  auto cell = [](double v, int n) { return std::clamp(static_cast<int>(std::floor(v / kGridCellPx)), 0, n - 1); };
  const int j0 = cell(std::min(ay, by) - w, grid_rows_), j1 = cell(std::max(ay, by) + w, grid_rows_);
  for (int j = j0; j <= j1; ++j) {
    // A capsule point in this row (border rows reach past the image) is within w of a
    // segment point whose y is within w of the row: the x range of those, widened by w.
    const double y0 = j == 0 ? -std::numeric_limits<double>::infinity() : j * kGridCellPx - w;
    const double y1 = j == grid_rows_ - 1 ? std::numeric_limits<double>::infinity() : (j + 1) * kGridCellPx + w;
    double t0 = 0.0, t1 = 1.0;
    if (dy != 0) {
      double ta = (y0 - ay) / dy, tb = (y1 - ay) / dy;
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      if (t0 > t1) continue;
    } else if (ay < y0 || ay > y1) {
      continue;
    }
    const double xa = ax + t0 * dx, xb = ax + t1 * dx;
    const int i0 = cell(std::min(xa, xb) - w, grid_cols_), i1 = cell(std::max(xa, xb) + w, grid_cols_);
    const GridEntry* e = grid_entries_.data() + grid_start_[j * grid_cols_ + i0];
    const GridEntry* end = grid_entries_.data() + grid_start_[j * grid_cols_ + i1 + 1];
    for (; e != end; ++e) {
      if (e->octave >= min_level && e->octave <= top && near(e->x, e->y)) out->push_back(e->index);
    }
  }
  std::sort(out->begin(), out->end());
}

int DescriptorDistance(const cv::Mat& a, const cv::Mat& b) {
  if (a.type() != CV_8U || b.type() != CV_8U || a.rows != 1 || b.rows != 1 || a.cols != 32 || b.cols != 32) {
    return 256;
  }
  return HammingDistance32(a.ptr<uchar>(0), b.ptr<uchar>(0));
}

// Debian's x86-64 baseline has no POPCNT instruction, so __builtin_popcountll would call
// libgcc's bit-twiddling routine (it was 30 % of the photo aligner's time); a popcnt clone is
// picked at load time on CPUs that have it.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("popcnt", "default")))
#endif
int HammingDistance32(const uchar* a, const uchar* b) {
  int dist = 0;
  for (int i = 0; i < 32; i += 8) {
    uint64_t va, vb;
    std::memcpy(&va, a + i, 8);
    std::memcpy(&vb, b + i, 8);
    dist += __builtin_popcountll(va ^ vb);
  }
  return dist;
}

}  // namespace orthofuse
