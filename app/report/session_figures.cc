#include "app/report/session_figures.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "core/geometry/geodesy.h"

namespace orthofuse {

double CoverageGrid::AreaAtLeast(int n) const {
  int64_t cells = 0;
  for (size_t k = std::max(1, n); k < histogram.size(); ++k) cells += histogram[k];
  return static_cast<double>(cells) * cell_m * cell_m;
}

CoverageGrid ComputeCoverage(const std::vector<FootprintRow>& footprints, double cell_m, int epsg) {
  CoverageGrid grid;
  const FootprintRow* first = nullptr;
  for (const FootprintRow& f : footprints) {
    if (f.ring_lon_lat.size() >= 3) {
      first = &f;
      break;
    }
  }
  if (first == nullptr) return grid;
  grid.epsg = epsg != 0 ? epsg : UtmProjection::ForFirstFix(first->ring_lon_lat[0].second, first->ring_lon_lat[0].first).epsg();
  const std::unique_ptr<MapProjection> projection = MapProjectionFromEpsg(grid.epsg);
  std::vector<std::vector<cv::Point2d>> rings;
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (const FootprintRow& f : footprints) {
    std::vector<cv::Point2d> ring;
    for (const auto& [lon, lat] : f.ring_lon_lat) {
      Eigen::Vector2d en;
      if (!projection->TryForward(LatLon{lat, lon}, &en)) continue;
      ring.emplace_back(en.x(), en.y());
      lo = lo.cwiseMin(en);
      hi = hi.cwiseMax(en);
    }
    if (ring.size() >= 3) rings.push_back(std::move(ring));
  }
  if (rings.empty()) return grid;
  grid.cell_m = cell_m > 0 ? cell_m : std::max(0.25, (hi - lo).maxCoeff() / 512.0);
  const double c = grid.cell_m;
  grid.x_min_m = std::floor(lo.x() / c) * c;
  grid.y_max_m = std::ceil(hi.y() / c) * c;
  const int cols = std::max(1, static_cast<int>(std::ceil((hi.x() - grid.x_min_m) / c)));
  const int rows = std::max(1, static_cast<int>(std::ceil((grid.y_max_m - lo.y()) / c)));
  grid.counts = cv::Mat(rows, cols, CV_16U, cv::Scalar(0));
  cv::Mat one(rows, cols, CV_16U);
  for (const auto& ring : rings) {
    // Pixel coordinates with 8 fractional bits: cell (col, row) is covered when its centre is inside.
    std::vector<cv::Point> px;
    for (const cv::Point2d& p : ring) {
      px.emplace_back(static_cast<int>(std::lround(((p.x - grid.x_min_m) / c - 0.5) * 256)),
                      static_cast<int>(std::lround(((grid.y_max_m - p.y) / c - 0.5) * 256)));
    }
    std::vector<cv::Point> hull;
    cv::convexHull(px, hull);
    const cv::Rect box = cv::boundingRect(hull);
    const cv::Rect roi = cv::Rect(box.x / 256 - 1, box.y / 256 - 1, box.width / 256 + 3, box.height / 256 + 3) &
                         cv::Rect(0, 0, cols, rows);
    if (roi.empty()) continue;
    cv::Mat mask = one(roi);
    mask.setTo(0);
    for (cv::Point& p : hull) p -= cv::Point(roi.x * 256, roi.y * 256);
    cv::fillConvexPoly(mask, hull, cv::Scalar(1), cv::LINE_8, 8);
    cv::Mat counts = grid.counts(roi);
    counts += mask;
  }
  grid.histogram.assign(1, 0);
  int64_t covered = 0, sum = 0;
  for (int r = 0; r < rows; ++r) {
    for (int col = 0; col < cols; ++col) {
      const int n = grid.counts.at<uint16_t>(r, col);
      if (n == 0) continue;
      if (n >= static_cast<int>(grid.histogram.size())) grid.histogram.resize(n + 1, 0);
      ++grid.histogram[n];
      ++covered;
      sum += n;
      grid.max_overlap = std::max(grid.max_overlap, n);
    }
  }
  grid.area_m2 = static_cast<double>(covered) * c * c;
  grid.mean_overlap = covered > 0 ? static_cast<double>(sum) / covered : 0.0;
  return grid;
}

cv::Mat CoverageImage(const CoverageGrid& grid, int max_count) {
  if (grid.counts.empty()) return cv::Mat();
  max_count = std::max(1, max_count);
  cv::Mat scaled(grid.counts.size(), CV_8U);
  for (int r = 0; r < scaled.rows; ++r) {
    for (int c = 0; c < scaled.cols; ++c) {
      const int n = std::min<int>(grid.counts.at<uint16_t>(r, c), max_count);
      scaled.at<uint8_t>(r, c) = static_cast<uint8_t>(max_count == 1 ? 255 : (n - 1) * 255 / (max_count - 1));
    }
  }
  cv::Mat colour, bgra;
  cv::applyColorMap(scaled, colour, cv::COLORMAP_VIRIDIS);
  cv::cvtColor(colour, bgra, cv::COLOR_BGR2BGRA);
  for (int r = 0; r < bgra.rows; ++r) {
    for (int c = 0; c < bgra.cols; ++c) {
      if (grid.counts.at<uint16_t>(r, c) == 0) bgra.at<cv::Vec4b>(r, c)[3] = 0;
    }
  }
  return bgra;
}

double VideoT0(const SessionData& s) {
  double t0 = std::numeric_limits<double>::infinity();
  for (const FrameRow& f : s.frames) t0 = std::min(t0, f.t_v_s);
  if (!std::isfinite(t0)) {
    for (const KeyframeRow& k : s.keyframes) t0 = std::min(t0, k.t_v_s);
  }
  return std::isfinite(t0) ? t0 : 0.0;
}

std::vector<std::pair<double, int>> KeyframeRate(const std::vector<KeyframeRow>& keyframes, double bin_s) {
  std::vector<std::pair<double, int>> bins;
  if (keyframes.empty() || !(bin_s > 0)) return bins;
  double t0 = keyframes[0].t_v_s, t1 = t0;
  for (const KeyframeRow& k : keyframes) {
    t0 = std::min(t0, k.t_v_s);
    t1 = std::max(t1, k.t_v_s);
  }
  const int n = static_cast<int>(std::floor((t1 - t0) / bin_s)) + 1;
  for (int i = 0; i < n; ++i) bins.emplace_back(t0 + i * bin_s, 0);
  for (const KeyframeRow& k : keyframes) ++bins[std::min(n - 1, static_cast<int>((k.t_v_s - t0) / bin_s))].second;
  return bins;
}

std::vector<StateSegment> StateSegments(const std::vector<FrameRow>& frames) {
  std::vector<StateSegment> out;
  for (const FrameRow& f : frames) {
    if (out.empty() || out.back().state != f.state || out.back().map_id != f.map_id) {
      out.push_back({f.state, f.t_v_s, f.t_v_s, 0, f.map_id});
    }
    out.back().t1_s = f.t_v_s;
    ++out.back().frames;
  }
  return out;
}

int FillResiduals(const std::vector<KeyframeRow>& keyframes, double t_vg_s, double max_gap_s,
                  std::vector<FixRow>* fixes) {
  if (keyframes.size() < 2 || !std::isfinite(t_vg_s)) return 0;
  std::vector<KeyframeRow> k = keyframes;
  std::sort(k.begin(), k.end(), [](const auto& a, const auto& b) { return a.t_v_s < b.t_v_s; });
  const LocalEnu enu(Geodetic{k[0].lat_deg, k[0].lon_deg, k[0].alt_m});
  int filled = 0;
  for (FixRow& f : *fixes) {
    if (f.residual_m >= 0) continue;
    const double t = f.t_g_s - t_vg_s;
    auto it = std::upper_bound(k.begin(), k.end(), t, [](double v, const KeyframeRow& r) { return v < r.t_v_s; });
    if (it != k.begin() && std::abs((it - 1)->t_v_s - t) <= 1e-3) {  // a keyframe at the fix (photos)
      const Eigen::Vector3d p = enu.Forward(Geodetic{(it - 1)->lat_deg, (it - 1)->lon_deg, (it - 1)->alt_m});
      f.residual_m = (enu.Forward(Geodetic{f.lat_deg, f.lon_deg, p.z() + k[0].alt_m}) - p).head<2>().norm();
      ++filled;
      continue;
    }
    if (it == k.begin() || it == k.end()) continue;
    const KeyframeRow& a = *(it - 1);
    const KeyframeRow& b = *it;
    if (b.t_v_s - a.t_v_s > max_gap_s) continue;
    const double u = b.t_v_s > a.t_v_s ? (t - a.t_v_s) / (b.t_v_s - a.t_v_s) : 0.0;
    const Eigen::Vector3d pa = enu.Forward(Geodetic{a.lat_deg, a.lon_deg, a.alt_m});
    const Eigen::Vector3d pb = enu.Forward(Geodetic{b.lat_deg, b.lon_deg, b.alt_m});
    const Eigen::Vector3d track = pa + u * (pb - pa);
    const Eigen::Vector3d fix = enu.Forward(Geodetic{f.lat_deg, f.lon_deg, track.z() + k[0].alt_m});
    f.residual_m = (fix - track).head<2>().norm();
    ++filled;
  }
  return filled;
}

}  // namespace orthofuse
