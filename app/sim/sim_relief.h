#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <string>

#include "app/sim/sim_scenario.h"
#include "blender/geotiff_io.h"
#include "blender/height_grid_io.h"
#include "core/geometry/geodesy.h"
#include "app/sim/height_field.h"

namespace orthofuse {

// The simulator's relief (world.relief): procedural hills or a DEM GeoTIFF (blender's
// DemRaster, any CRS) resampled onto a HeightField in the world ENU frame, and the truth DEM
// (truth/dem.tif) written from it through blender/geotiff_io's single-band Float32 writer.

// How far below the world origin's ground the relief may reach under [min_m, max_m] (ENU),
// metres >= 0, to size the camera footprints before the relief is built: 2·amplitude for
// hills (the bound of the shifted noise), the sampled DEM's depth for a DEM, 0 for none.
double ReliefDepthBelowOrigin(const SimWorldOptions& world, const Eigen::Vector2d& min_m,
                              const Eigen::Vector2d& max_m);

// The world's relief over at least [min_m, max_m] (ENU metres around the origin), heights in
// ENU z (0 = the origin's ground). Empty for relief "none". For "dem" the ENU origin's height
// is the DEM's at the origin: `world->origin_alt_m` is set to it. Throws InputError when the
// DEM does not cover every grid node (naming the file and the extent needed).
HeightField MakeSimRelief(SimWorldOptions* world, const Eigen::Vector2d& min_m, const Eigen::Vector2d& max_m);

// Writes truth/dem.tif: single-band Float32 GeoTIFF of ellipsoidal heights (metres above
// WGS84) of the relief at each pixel centre, in the CRS `utm`, pixels of `gsd_m` (>= 1 m,
// snapped to multiples of it) covering `extent` (e.g. the truth ortho's grid); nodata
// (kDemNodata) outside the relief's grid. Flat worlds (empty relief) write the plane's
// heights. Atomic (written to .tmp, renamed). Returns the grid written.
constexpr double kDemNodata = -9999.0;
RasterGrid WriteTruthDem(const std::string& path, const HeightField& relief, const LocalEnu& enu,
                         const UtmProjection& utm, const RasterGrid& extent, double gsd_m);

// Reads a Float32/any single-band raster written by WriteTruthDem (north-up, EPSG CRS) back:
// CV_32F heights (nodata as NaN) and its grid (blender's ReadDemBand). Throws InputError
// naming the file.
cv::Mat ReadDemRaster(const std::string& path, RasterGrid* grid);

}  // namespace orthofuse
