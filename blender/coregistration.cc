#include "blender/coregistration.h"

#include <Eigen/Dense>
#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include <gdal_priv.h>
#include <ogr_spatialref.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "blender/gdal_env.h"
#include "blender/image_shift.h"
#include "core/base/input_error.h"
#include "core/base/median.h"

namespace orthofuse {

bool CoregOptions::Check(std::string* reason) const {
  auto bad = [&](const std::string& r) {
    if (reason != nullptr) *reason = r;
    return false;
  };
  if (apron_px < 0 || apron_px > 4096) return bad("apron_px must be in [0, 4096]");
  if (!(min_overlap_fraction > 0 && min_overlap_fraction <= 1)) return bad("min_overlap_fraction must be in (0, 1]");
  if (!(min_response >= 0 && min_response <= 1)) return bad("min_response must be in [0, 1]");
  if (!(min_stddev >= 0)) return bad("min_stddev must be >= 0");
  if (max_windows_per_pair < 1) return bad("max_windows_per_pair must be >= 1");
  return true;
}

namespace {
cv::Mat Grey(const cv::Mat& bgra) {
  cv::Mat g;
  cv::cvtColor(bgra, g, cv::COLOR_BGRA2GRAY);
  g.convertTo(g, CV_32F);
  return g;
}
}  // namespace

std::vector<OverlapShift> MeasureOverlapShifts(const SessionMosaic& fixed, int fixed_index,
                                               const Similarity2d& fixed_sim, const SessionMosaic& moved,
                                               int moved_index, const Similarity2d& moved_sim,
                                               const std::vector<TileId>& tiles, const TileGrid& grid,
                                               int level, RegionTileCache* cache, const CoregOptions& options) {
  std::vector<OverlapShift> out;
  const size_t step = std::max<size_t>(1, (tiles.size() + options.max_windows_per_pair - 1) /
                                              static_cast<size_t>(options.max_windows_per_pair));
  const double g = grid.GsdM(level);
  for (size_t i = 0; i < tiles.size(); i += step) {
    const TileId& t = tiles[i];
    const cv::Rect win = TileWindowPx(grid, t, options.apron_px);
    const WarpedWindow a = WarpSessionWindow(fixed, fixed_index, fixed_sim, grid, level, win, cache, false);
    if (a.covered_px < options.min_overlap_fraction * win.area()) continue;
    const WarpedWindow b = WarpSessionWindow(moved, moved_index, moved_sim, grid, level, win, cache, false);
    if (b.covered_px < options.min_overlap_fraction * win.area()) continue;
    const cv::Mat mask = a.covered & b.covered;
    if (cv::countNonZero(mask) < options.min_overlap_fraction * win.area()) continue;
    cv::Mat ga = Grey(a.bgra), gb = Grey(b.bgra);
    cv::Scalar mean, sd, mean_b, sd_b;
    cv::meanStdDev(ga, mean, sd, mask);
    cv::meanStdDev(gb, mean_b, sd_b, mask);
    if (sd[0] < options.min_stddev || sd_b[0] < options.min_stddev) continue;
    // The same contrast and brightness in both: flights differ in exposure, and the
    // Lucas-Kanade refinement assumes constant brightness (a gain biases it).
    ga = (ga - mean[0]) * (40.0 / sd[0]) + 128.0;
    gb = (gb - mean_b[0]) * (40.0 / sd_b[0]) + 128.0;
    double response = 0;
    const cv::Point2d d = MaskedPhaseShift(ga, gb, mask, 512, &response);
    if (response < options.min_response || !std::isfinite(d.x) || !std::isfinite(d.y)) continue;
    OverlapShift s;
    s.tile = t;
    s.centre_m = Eigen::Vector2d((win.x + 0.5 * win.width) * g, -(win.y + 0.5 * win.height) * g);
    s.shift_px = d;
    s.response = response;
    out.push_back(s);
  }
  VLOG(1) << "coregistration: " << moved.name() << " against " << fixed.name() << ": " << out.size() << " of "
          << tiles.size() << " windows measured";
  return out;
}

SimilarityFit FitCorrection(const std::vector<OverlapShift>& shifts, double gsd_m, const Eigen::Vector2d& pivot,
                            double tile_size_m) {
  SimilarityFit fit;
  fit.correction = Similarity2d::Identity(pivot);
  fit.windows = static_cast<int>(shifts.size());
  if (shifts.empty()) return fit;
  // Where `moved` shows a point (src) → where it should (dst): minus the shift.
  std::vector<Eigen::Vector2d> src, dst;
  std::vector<double> before;
  for (const OverlapShift& s : shifts) {
    src.push_back(s.centre_m);
    dst.push_back(s.centre_m + Eigen::Vector2d(-s.shift_px.x * gsd_m, s.shift_px.y * gsd_m));
    before.push_back(std::hypot(s.shift_px.x, s.shift_px.y));
  }
  fit.median_before_px = Median(before);
  std::vector<char> inlier(src.size(), 1);
  auto residuals = [&](const Similarity2d& c) {
    std::vector<double> r(src.size());
    for (size_t i = 0; i < src.size(); ++i) r[i] = (c.Apply(src[i]) - dst[i]).norm() / gsd_m;
    return r;
  };
  auto translation = [&]() {
    std::vector<double> dx, dy;
    for (size_t i = 0; i < src.size(); ++i) {
      if (!inlier[i]) continue;
      dx.push_back(dst[i].x() - src[i].x());
      dy.push_back(dst[i].y() - src[i].y());
    }
    return Similarity2d::Translation(pivot, Median(dx), Median(dy));
  };
  auto similarity = [&](bool* ok) {
    int n = 0;
    for (char c : inlier) n += c;
    Eigen::MatrixXd A(2 * n, 4);
    Eigen::VectorXd y(2 * n);
    int row = 0;
    for (size_t i = 0; i < src.size(); ++i) {
      if (!inlier[i]) continue;
      const Eigen::Vector2d p = src[i] - pivot, q = dst[i] - pivot;
      A.row(row) << p.x(), -p.y(), 1, 0;
      y(row++) = q.x();
      A.row(row) << p.y(), p.x(), 0, 1;
      y(row++) = q.y();
    }
    const Eigen::Vector4d x = A.colPivHouseholderQr().solve(y);
    Similarity2d c = Similarity2d::Identity(pivot);
    c.a = x(0);
    c.b = x(1);
    c.tx = x(2);
    c.ty = x(3);
    *ok = std::isfinite(c.a) && std::fabs(c.Scale() - 1) <= 0.02 && std::fabs(c.AngleDeg()) <= 2.0;
    return c;
  };
  auto spread_ok = [&]() {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    int n = 0;
    for (size_t i = 0; i < src.size(); ++i) {
      if (inlier[i]) mean += src[i] - pivot, ++n;
    }
    if (n < 6) return false;
    mean /= n;
    double var = 0;
    for (size_t i = 0; i < src.size(); ++i) {
      if (inlier[i]) var += (src[i] - pivot - mean).squaredNorm();
    }
    return std::sqrt(var / n) > tile_size_m;
  };
  Similarity2d c = translation();
  for (int round = 0; round < 3; ++round) {
    bool ok = false;
    fit.translation_only = true;
    if (spread_ok()) {
      const Similarity2d s = similarity(&ok);
      if (ok) {
        c = s;
        fit.translation_only = false;
      }
    }
    if (fit.translation_only) c = translation();
    if (round == 2) break;
    const std::vector<double> r = residuals(c);
    std::vector<double> kept;
    for (size_t i = 0; i < r.size(); ++i) {
      if (inlier[i]) kept.push_back(r[i]);
    }
    const double limit = 3 * Median(kept) + 0.3;
    for (size_t i = 0; i < r.size(); ++i) inlier[i] = r[i] <= limit ? 1 : 0;
  }
  fit.correction = c;
  const std::vector<double> r = residuals(c);
  std::vector<double> kept;
  for (size_t i = 0; i < r.size(); ++i) {
    if (inlier[i]) kept.push_back(r[i]);
  }
  fit.used = static_cast<int>(kept.size());
  fit.median_residual_px = Median(kept);
  return fit;
}

std::vector<GcpObservation> ReadGcpList(const std::string& path, int epsg) {
  namespace fs = std::filesystem;
  EnsureGdalRegistered();
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open the GCP file");
  std::string line;
  int n = 0;
  std::string crs_text;
  while (crs_text.empty() && std::getline(in, line)) {
    ++n;
    const size_t b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    crs_text = line.substr(b, line.find_last_not_of(" \t\r") - b + 1);
  }
  if (crs_text.empty()) throw InputError(path, "empty GCP file (the first line names the CRS)");
  OGRSpatialReference from, to;
  if (from.SetFromUserInput(crs_text == "WGS84" ? "EPSG:4326" : crs_text.c_str()) != OGRERR_NONE) {
    throw InputError(InputLocation{path, n}, "unknown coordinate system \"" + crs_text + "\"");
  }
  if (to.importFromEPSG(epsg) != OGRERR_NONE) throw InputError(path, "unknown region EPSG " + std::to_string(epsg));
  from.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  to.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> ct(OGRCreateCoordinateTransformation(&from, &to));
  if (!ct) throw InputError(InputLocation{path, n}, "no transformation from \"" + crs_text + "\" to EPSG:" + std::to_string(epsg));
  const fs::path base = fs::absolute(path).parent_path();
  std::vector<GcpObservation> out;
  while (std::getline(in, line)) {
    ++n;
    const size_t b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    std::istringstream ss(line);
    double gx, gy, gz, ix, iy;
    std::string image, name;
    if (!(ss >> gx >> gy >> gz >> ix >> iy >> image)) {
      throw InputError(InputLocation{path, n}, "expected 'geo_x geo_y geo_z im_x im_y image_name [gcp_name]'");
    }
    ss >> name;
    GcpObservation o;
    o.line = n;
    o.name = name.empty() ? "line " + std::to_string(n) : name;
    double x = gx, y = gy, z = gz;
    if (!ct->Transform(1, &x, &y, &z)) throw InputError(InputLocation{path, n}, "cannot transform the coordinates");
    o.true_m = Eigen::Vector2d(x, y);
    const fs::path raster = fs::path(image).is_absolute() ? fs::path(image) : base / image;
    std::error_code ec;
    o.raster = fs::weakly_canonical(raster, ec).string();
    std::unique_ptr<GDALDataset> ds(GDALDataset::Open(o.raster.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
    if (!ds) {
      throw InputError(InputLocation{path, n}, "image " + image + " is not a raster GDAL opens (the image must be a "
                                               "georeferenced mosaic, e.g. SESSION/mosaic.tif; photos are not supported)");
    }
    double gt[6];
    if (ds->GetGeoTransform(gt) != CE_None) throw InputError(InputLocation{path, n}, "image " + image + " has no geotransform");
    const OGRSpatialReference* srs = ds->GetSpatialRef();
    const char* code = srs != nullptr ? srs->GetAuthorityCode(nullptr) : nullptr;
    if (code == nullptr || std::atoi(code) != epsg) {
      throw InputError(InputLocation{path, n}, "image " + image + " is not in the region's EPSG:" + std::to_string(epsg));
    }
    o.shown_m = Eigen::Vector2d(gt[0] + ix * gt[1] + iy * gt[2], gt[3] + ix * gt[4] + iy * gt[5]);
    out.push_back(o);
  }
  if (out.empty()) throw InputError(path, "no ground control point in the file");
  return out;
}

Similarity2d FitPointCorrection(const std::vector<Eigen::Vector2d>& shown, const std::vector<Eigen::Vector2d>& truth,
                                const Eigen::Vector2d& pivot, double* rms_m) {
  Similarity2d c = Similarity2d::Identity(pivot);
  const size_t n = shown.size();
  if (n == 0) return c;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : shown) mean += p;
  mean /= static_cast<double>(n);
  double spread = 0;
  for (const Eigen::Vector2d& p : shown) spread = std::max(spread, (p - mean).norm());
  if (n >= 2 && spread > 1.0) {
    Eigen::MatrixXd A(2 * n, 4);
    Eigen::VectorXd y(2 * n);
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d p = shown[i] - pivot, q = truth[i] - pivot;
      A.row(2 * i) << p.x(), -p.y(), 1, 0;
      y(2 * i) = q.x();
      A.row(2 * i + 1) << p.y(), p.x(), 0, 1;
      y(2 * i + 1) = q.y();
    }
    const Eigen::Vector4d x = A.colPivHouseholderQr().solve(y);
    c.a = x(0);
    c.b = x(1);
    c.tx = x(2);
    c.ty = x(3);
  } else {
    Eigen::Vector2d d = Eigen::Vector2d::Zero();
    for (size_t i = 0; i < n; ++i) d += truth[i] - shown[i];
    d /= static_cast<double>(n);
    c.tx = d.x();
    c.ty = d.y();
  }
  if (rms_m != nullptr) {
    double s = 0;
    for (size_t i = 0; i < n; ++i) s += (c.Apply(shown[i]) - truth[i]).squaredNorm();
    *rms_m = std::sqrt(s / static_cast<double>(n));
  }
  return c;
}

}  // namespace orthofuse
