#include "app/sim/sim_relief.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "core/base/input_error.h"

namespace orthofuse {

namespace {

// The height grid a relief may have: 4096² nodes (64 MB of floats).
constexpr int64_t kMaxReliefNodes = int64_t{4096} * 4096;

// Node grid (origin and size) of spacing s covering [min_m, max_m], nodes at multiples of s.
void NodeGrid(const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m, double s, Eigen::Vector2d* origin,
              int* cols, int* rows) {
  *origin = Eigen::Vector2d(std::floor(min_m.x() / s) * s, std::floor(min_m.y() / s) * s);
  *cols = std::max(2, static_cast<int>(std::ceil((max_m.x() - origin->x()) / s)) + 1);
  *rows = std::max(2, static_cast<int>(std::ceil((max_m.y() - origin->y()) / s)) + 1);
}

std::string Extent(const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m) {
  char buf[160];
  std::snprintf(buf, sizeof(buf), "ENU [%.0f, %.0f] x [%.0f, %.0f] m around the world origin", min_m.x(),
                max_m.x(), min_m.y(), max_m.y());
  return buf;
}

}  // namespace

double ReliefDepthBelowOrigin(const SimWorldOptions& world, const Eigen::Vector2d& min_m,
                              const Eigen::Vector2d& max_m) {
  if (world.relief == "hills") return 2 * world.relief_amplitude_m;
  if (world.relief != "dem") return 0;
  const DemRaster dem(world.dem, "world.dem: ");
  const LocalEnu enu(Geodetic{world.origin_lat_deg, world.origin_lon_deg, world.origin_alt_m});
  std::vector<double> lat, lon;
  constexpr int kN = 41;  // a coarse lattice is enough to size footprints
  for (int j = 0; j < kN; ++j)
    for (int i = 0; i < kN; ++i) {
      const Geodetic g = enu.Reverse(Eigen::Vector3d(min_m.x() + (max_m.x() - min_m.x()) * i / (kN - 1),
                                                     min_m.y() + (max_m.y() - min_m.y()) * j / (kN - 1), 0));
      lat.push_back(g.lat_deg), lon.push_back(g.lon_deg);
    }
  std::vector<double> h(lat.size());
  dem.HeightsAt(lat.data(), lon.data(), static_cast<int>(lat.size()), h.data());
  double origin_h = 0;
  if (!dem.HeightAt(world.origin_lat_deg, world.origin_lon_deg, &origin_h))
    throw InputError(world.dem, "world.dem: the DEM does not cover the world origin");
  double lowest = origin_h;
  for (double v : h)
    if (std::isfinite(v)) lowest = std::min(lowest, v);
  return origin_h - lowest + 5.0;  // + the lattice's sampling slack
}

HeightField MakeSimRelief(SimWorldOptions* world, const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m) {
  if (world->relief == "none") return HeightField();
  const double s = world->relief_spacing_m;
  Eigen::Vector2d origin;
  int cols = 0, rows = 0;
  NodeGrid(min_m, max_m, s, &origin, &cols, &rows);
  if (static_cast<int64_t>(cols) * rows > kMaxReliefNodes) {
    throw InputError("world.relief_spacing_m", "a " + std::to_string(cols) + " x " + std::to_string(rows) +
                                                   " node height grid is too large; use a coarser spacing");
  }
  if (world->relief == "hills") {
    HillsOptions o;
    o.amplitude_m = world->relief_amplitude_m;
    o.wavelength_m = world->relief_wavelength_m;
    o.seed = static_cast<uint64_t>(world->seed);
    o.spacing_m = s;
    std::string why;
    if (!o.Check(&why)) throw InputError("world", why);
    return MakeProceduralHills(o, min_m, max_m);
  }
  // A DEM: the ENU origin moves onto the DEM's ground at the world origin.
  const DemRaster dem(world->dem, "world.dem: ");
  double origin_h = 0;
  if (!dem.HeightAt(world->origin_lat_deg, world->origin_lon_deg, &origin_h))
    throw InputError(world->dem, "world.dem: the DEM does not cover the world origin");
  world->origin_alt_m = origin_h;
  const LocalEnu enu(Geodetic{world->origin_lat_deg, world->origin_lon_deg, world->origin_alt_m});
  const size_t n = static_cast<size_t>(cols) * rows;
  std::vector<double> lat(n), lon(n), alt(n);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const Geodetic g = enu.Reverse(Eigen::Vector3d(origin.x() + c * s, origin.y() + r * s, 0));
      lat[static_cast<size_t>(r) * cols + c] = g.lat_deg;
      lon[static_cast<size_t>(r) * cols + c] = g.lon_deg;
    }
  dem.HeightsAt(lat.data(), lon.data(), static_cast<int>(n), alt.data());
  cv::Mat heights(rows, cols, CV_32F);
  int64_t missing = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(alt[i])) {
      ++missing;
      continue;
    }
    // The ellipsoidal height as ENU z (the plane falls below the ellipsoid with distance).
    heights.at<float>(static_cast<int>(i / cols), static_cast<int>(i % cols)) =
        static_cast<float>(enu.Forward(Geodetic{lat[i], lon[i], alt[i]}).z());
  }
  if (missing > 0) {
    throw InputError(world->dem, "world.dem: " + std::to_string(missing) + " of " + std::to_string(n) +
                                     " height grid nodes have no DEM data; the DEM must cover " +
                                     Extent(origin, origin + s * Eigen::Vector2d(cols - 1, rows - 1)));
  }
  return HeightField(heights, origin, s);
}

RasterGrid WriteTruthDem(const std::string& path, const HeightField& relief, const LocalEnu& enu,
                         const UtmProjection& utm, const RasterGrid& extent, double gsd_m) {
  RasterGrid grid;
  grid.epsg = utm.epsg();
  grid.gsd_m = std::max(1.0, gsd_m);
  grid.x_min_m = std::floor(extent.x_min_m / grid.gsd_m) * grid.gsd_m;
  grid.y_max_m = std::ceil(extent.y_max_m / grid.gsd_m) * grid.gsd_m;
  const double x_max = extent.x_min_m + extent.width_px * extent.gsd_m;
  const double y_min = extent.y_max_m - extent.height_px * extent.gsd_m;
  grid.width_px = static_cast<int>(std::ceil((x_max - grid.x_min_m) / grid.gsd_m));
  grid.height_px = static_cast<int>(std::ceil((grid.y_max_m - y_min) / grid.gsd_m));
  cv::Mat dem(grid.height_px, grid.width_px, CV_32F, cv::Scalar(kDemNodata));
  const double alt0 = enu.origin().alt_m;
  const Eigen::Vector2d lo = relief.empty() ? Eigen::Vector2d(-1e18, -1e18) : relief.min_m();
  const Eigen::Vector2d hi = relief.empty() ? Eigen::Vector2d(1e18, 1e18) : relief.max_m();
  cv::parallel_for_(cv::Range(0, grid.height_px), [&](const cv::Range& range) {
    for (int r = range.start; r < range.end; ++r) {
      float* row = dem.ptr<float>(r);
      for (int c = 0; c < grid.width_px; ++c) {
        LatLon ll;
        if (!utm.TryReverse(Eigen::Vector2d(grid.ColToX(c), grid.RowToY(r)), &ll)) continue;
        const Eigen::Vector3d e = enu.Forward(Geodetic{ll.lat_deg, ll.lon_deg, alt0});
        if (e.x() < lo.x() || e.y() < lo.y() || e.x() > hi.x() || e.y() > hi.y()) continue;
        const double z = relief.empty() ? 0.0 : relief.HeightAt(e.x(), e.y());
        row[c] = static_cast<float>(enu.Reverse(Eigen::Vector3d(e.x(), e.y(), z)).alt_m);
      }
    }
  });

  FloatGeoTiffWriteOptions options;
  options.nodata = kDemNodata;
  options.unit = "m";
  options.description = "height above the WGS84 ellipsoid";
  WriteFloatGeoTiff(path, dem, grid, options);
  return grid;
}

cv::Mat ReadDemRaster(const std::string& path, RasterGrid* grid) { return ReadDemBand(path, grid); }

}  // namespace orthofuse
