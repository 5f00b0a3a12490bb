#pragma once

// DEM rasters (issue 4's ground model from the simulator's truth/dem.tif, or any elevation
// GeoTIFF): single band (Float32 or any numeric type), heights in metres above the WGS84
// ellipsoid, nodata where undefined. HeightGridFromDem needs a north-up raster in a projected
// CRS with an EPSG code (UTM/UPS or 3857); DemRaster (the simulator's world.dem) takes any
// CRS. Both read through geotiff_io's ReadFloatRaster. In blender/ because only blender
// includes GDAL.

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "blender/geotiff_io.h"
#include "core/geometry/height_grid.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {

// Reads band 1 of a north-up DEM as CV_32F with NaN at nodata, and its grid (epsg from the
// CRS's authority code): ReadFloatRaster with north_up. Throws InputError naming the file
// when it cannot be opened, has no georeference, is rotated or has more than one band.
cv::Mat ReadDemBand(const std::string& path, RasterGrid* grid);

// A single-band elevation raster in any CRS GDAL reads, in memory, sampled at WGS84 positions.
// Thread-safety: HeightAt is const but uses one OGR transformation: one thread at a time.
class DemRaster {
 public:
  // Throws InputError naming the file, its message prefixed with `context` (e.g.
  // "world.dem: "), when it cannot be opened, has no band, no geotransform or CRS, or no
  // transformation from WGS84 (ReadFloatRaster without north_up).
  explicit DemRaster(const std::string& path, const std::string& context = "");
  ~DemRaster();
  // Bilinear height (the raster's unit, taken as metres) at a WGS84 position; false where the
  // raster does not cover it or one of the four neighbours is nodata.
  bool HeightAt(double lat_deg, double lon_deg, double* height_m) const;
  // Heights at many positions at once (one batched CRS transformation); NaN where undefined.
  void HeightsAt(const double* lat_deg, const double* lon_deg, int n, double* height_m) const;
  const std::string& path() const { return path_; }

 private:
  struct Impl;
  std::string path_;
  std::unique_ptr<Impl> impl_;
};

// The session's ENU height grid of a DEM: every cell of `options.cell_m` whose centre lies
// inside the raster gets the ENU z of the DEM surface above that centre, exactly (the point
// (x, y, z) whose ellipsoidal height equals the DEM's bilinear sample at its own lat/lon,
// found by fixed-point steps through `enu`); cells over nodata stay empty (filled from
// neighbours, else `fallback`). Throws InputError as ReadDemBand, or naming the file when
// its CRS is not a supported projection or no cell is defined.
HeightGrid HeightGridFromDem(const std::string& path, const LocalEnu& enu, const GroundPlane& fallback,
                             const HeightGridOptions& options = HeightGridOptions());

}  // namespace orthofuse
