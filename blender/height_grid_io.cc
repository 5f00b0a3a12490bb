#include "blender/height_grid_io.h"

#include <glog/logging.h>
#include <ogr_spatialref.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <utility>
#include <vector>

#include "core/base/input_error.h"

namespace orthofuse {
namespace {

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

// Bilinear DEM sample at continuous raster coordinates (pixel centres at +0.5); NaN when any
// of the four neighbours is nodata or outside.
double Sample(const cv::Mat& dem, double col, double row) {
  const double u = col - 0.5, v = row - 0.5;
  const int c = static_cast<int>(std::floor(u)), r = static_cast<int>(std::floor(v));
  if (c < 0 || r < 0 || c + 1 >= dem.cols || r + 1 >= dem.rows) {
    // At the outer half pixel: nearest (still defined inside the raster).
    const int cc = std::clamp(static_cast<int>(std::floor(col)), 0, dem.cols - 1);
    const int rr = std::clamp(static_cast<int>(std::floor(row)), 0, dem.rows - 1);
    if (col < 0 || row < 0 || col >= dem.cols || row >= dem.rows) return kNan;
    return dem.at<float>(rr, cc);
  }
  const double a = u - c, b = v - r;
  return (1 - b) * ((1 - a) * dem.at<float>(r, c) + a * dem.at<float>(r, c + 1)) +
         b * ((1 - a) * dem.at<float>(r + 1, c) + a * dem.at<float>(r + 1, c + 1));
}

}  // namespace

cv::Mat ReadDemBand(const std::string& path, RasterGrid* grid) {
  FloatRaster raster = ReadFloatRaster(path);
  *grid = raster.grid;
  return raster.values;
}

struct DemRaster::Impl {
  cv::Mat heights;           // CV_32F, nodata as NaN
  double pixel_from_geo[6];  // inverse geotransform
  OGRSpatialReference wgs84, crs;
  std::unique_ptr<OGRCoordinateTransformation> to_crs;
};

DemRaster::DemRaster(const std::string& path, const std::string& context)
    : path_(path), impl_(std::make_unique<Impl>()) {
  FloatRasterReadOptions options;
  options.north_up = false;
  options.context = context;
  FloatRaster raster = ReadFloatRaster(path, options);
  std::copy(raster.pixel_from_geo, raster.pixel_from_geo + 6, impl_->pixel_from_geo);
  if (impl_->crs.importFromWkt(raster.crs_wkt.c_str()) != OGRERR_NONE) {
    throw InputError(path, context + "no transformation from WGS84 to its CRS");
  }
  impl_->crs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  impl_->wgs84.SetWellKnownGeogCS("WGS84");
  impl_->wgs84.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);  // x = lon, y = lat
  impl_->to_crs.reset(OGRCreateCoordinateTransformation(&impl_->wgs84, &impl_->crs));
  if (!impl_->to_crs) throw InputError(path, context + "no transformation from WGS84 to its CRS");
  impl_->heights = std::move(raster.values);
}

DemRaster::~DemRaster() = default;

void DemRaster::HeightsAt(const double* lat_deg, const double* lon_deg, int n, double* height_m) const {
  std::vector<double> x(lon_deg, lon_deg + n), y(lat_deg, lat_deg + n);
  std::vector<int> ok(n, 0);
  impl_->to_crs->Transform(n, x.data(), y.data(), nullptr, ok.data());
  const cv::Mat& hm = impl_->heights;
  const double* g = impl_->pixel_from_geo;
  for (int i = 0; i < n; ++i) {
    height_m[i] = kNan;
    if (!ok[i]) continue;
    // Pixel coordinates with pixel centres at integers.
    const double u = g[0] + g[1] * x[i] + g[2] * y[i] - 0.5, v = g[3] + g[4] * x[i] + g[5] * y[i] - 0.5;
    if (!(u >= 0 && v >= 0 && u <= hm.cols - 1 && v <= hm.rows - 1)) continue;
    const int c = std::min(static_cast<int>(u), std::max(0, hm.cols - 2));
    const int r = std::min(static_cast<int>(v), std::max(0, hm.rows - 2));
    const int c1 = std::min(c + 1, hm.cols - 1), r1 = std::min(r + 1, hm.rows - 1);
    const double fu = u - c, fv = v - r;
    const double a = hm.at<float>(r, c), b = hm.at<float>(r, c1), d = hm.at<float>(r1, c), e = hm.at<float>(r1, c1);
    height_m[i] = (1 - fv) * ((1 - fu) * a + fu * b) + fv * ((1 - fu) * d + fu * e);  // NaN if any is
  }
}

bool DemRaster::HeightAt(double lat_deg, double lon_deg, double* height_m) const {
  HeightsAt(&lat_deg, &lon_deg, 1, height_m);
  return std::isfinite(*height_m);
}

HeightGrid HeightGridFromDem(const std::string& path, const LocalEnu& enu, const GroundPlane& fallback,
                             const HeightGridOptions& options) {
  RasterGrid raster;
  const cv::Mat dem = ReadDemBand(path, &raster);
  std::unique_ptr<MapProjection> map;
  try {
    map = MapProjectionFromEpsg(raster.epsg);
  } catch (const std::invalid_argument& e) {
    throw InputError(path, std::string("its CRS is not usable: ") + e.what());
  }
  // ENU bounding box of the raster (corners and edge midpoints at the origin's height).
  Eigen::AlignedBox2d box;
  const double w = raster.width_px * raster.gsd_m, h = raster.height_px * raster.gsd_m;
  for (double fx : {0.0, 0.5, 1.0}) {
    for (double fy : {0.0, 0.5, 1.0}) {
      LatLon ll;
      if (!map->TryReverse(Eigen::Vector2d(raster.x_min_m + fx * w, raster.y_max_m - fy * h), &ll)) continue;
      const Eigen::Vector3d p = enu.Forward(Geodetic{ll.lat_deg, ll.lon_deg, enu.origin().alt_m});
      box.extend(p.head<2>());
    }
  }
  HeightGrid grid(fallback, options);
  if (box.isEmpty()) throw InputError(path, "the DEM does not project into the session's ENU frame");
  const double cell = options.cell_m;
  std::vector<HeightGrid::CellValue> cells;
  for (int j = static_cast<int>(std::floor(box.min().y() / cell)); j * cell < box.max().y(); ++j) {
    for (int i = static_cast<int>(std::floor(box.min().x() / cell)); i * cell < box.max().x(); ++i) {
      // The surface point above the cell centre: z such that the ellipsoidal height of
      // (x, y, z) equals the DEM at (x, y, z)'s own lat/lon.
      Eigen::Vector3d q((i + 0.5) * cell, (j + 0.5) * cell, fallback.HeightAt((i + 0.5) * cell, (j + 0.5) * cell));
      double height = kNan;
      for (int it = 0; it < 5; ++it) {
        const Geodetic g = enu.Reverse(q);
        Eigen::Vector2d en;
        if (!map->TryForward(LatLon{g.lat_deg, g.lon_deg}, &en)) break;
        const double dem_h = Sample(dem, (en.x() - raster.x_min_m) / raster.gsd_m, (raster.y_max_m - en.y()) / raster.gsd_m);
        if (!std::isfinite(dem_h)) break;
        const double step = dem_h - g.alt_m;
        q.z() += step;
        height = q.z();
        if (std::fabs(step) < 1e-4) break;
      }
      if (std::isfinite(height)) cells.push_back({i, j, height});
    }
  }
  if (cells.empty()) throw InputError(path, "no DEM cell is defined (all nodata or outside)");
  grid.SetCellHeights(cells);
  LOG(INFO) << "DEM " << path << ": " << grid.BriefReport();
  return grid;
}

}  // namespace orthofuse
