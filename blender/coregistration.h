#pragma once

// Co-registration of a session onto others over their overlap (issue 24): each flight floats
// by its own GPS error (the mosaic's absolute offset is the GPS log's flight-mean error), so
// two flights over the same ground disagree by about a metre. Here the overlap is matched
// image to image, one window per region tile that both cover (phase correlation refined by
// Lucas-Kanade, blender/image_shift.h), and a 2-D similarity (or a translation when
// the overlap is too narrow to fix a rotation) is fitted robustly to the shifts.
//
//   std::vector<OverlapShift> d = MeasureOverlapShifts(ref, 0, s_ref, flight, 1, s_flight,
//                                                      common_tiles, grid, level, &cache, {});
//   SimilarityFit fit = FitCorrection(d, grid.GsdM(level), pivot, grid.TileSizeM(level));
//   s_flight = fit.correction.After(s_flight);
//
// Thread-safety: none (shares the caller's tile cache).

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "blender/region_sources.h"
#include "blender/tile_grid.h"

namespace orthofuse {

struct CoregOptions {
  int apron_px = 128;                  // window = region tile grown by this, each side (>= 0)
  double min_overlap_fraction = 0.25;  // of the window both must cover, (0, 1]
  double min_response = 0.05;          // phase-correlation peak response to accept a window
  double min_stddev = 3.0;             // grey-level std-dev a window needs (flat ground: no shift)
  int max_windows_per_pair = 200;      // evenly subsampled beyond this (bounds the time)
  bool Check(std::string* reason) const;
};

// One window's measurement: `moved` shows the ground `shift_px` (region px, x east, y south)
// away from where `fixed` shows it.
struct OverlapShift {
  TileId tile;
  Eigen::Vector2d centre_m;  // the window centre, region map metres
  cv::Point2d shift_px;
  double response = 0;
};

// The shifts of `moved` against `fixed` (each through its correction) in those of `tiles`
// (region level) where both cover enough textured ground.
std::vector<OverlapShift> MeasureOverlapShifts(const SessionMosaic& fixed, int fixed_index,
                                               const Similarity2d& fixed_sim, const SessionMosaic& moved,
                                               int moved_index, const Similarity2d& moved_sim,
                                               const std::vector<TileId>& tiles, const TileGrid& grid,
                                               int level, RegionTileCache* cache, const CoregOptions& options);

// The correction that moves `moved` onto `fixed` (apply as fit.correction.After(moved_sim)).
struct SimilarityFit {
  Similarity2d correction;     // region → region
  int windows = 0;             // measurements given
  int used = 0;                // kept as inliers
  bool translation_only = true;
  double median_before_px = 0; // median |shift| of the measurements
  double median_residual_px = 0;  // median |residual| of the inliers after the fit
};

// Robust least squares (two rounds, measurements beyond 3× the median residual + 0.3 px
// dropped): a similarity when at least 6 windows spread (RMS about their centre) over more
// than a tile width,
// else the median translation; a similarity changing the scale by more than 2 % or turning
// more than 2° is refused for the translation. No measurement: the identity.
SimilarityFit FitCorrection(const std::vector<OverlapShift>& shifts, double gsd_m, const Eigen::Vector2d& pivot,
                            double tile_size_m);

// Ground control points in OpenDroneMap's gcp_list.txt format: the first line names the
// CRS of the coordinates ("EPSG:32631", "WGS84" = longitude latitude, or a PROJ string),
// then one observation per line: `geo_x geo_y geo_z im_x im_y image_name [gcp_name]`
// ('#' lines and blank lines skipped). Here image_name (relative to the file, or absolute)
// must be a georeferenced raster, e.g. a session's mosaic.tif or mosaic.vrt, in which the
// point was picked: (im_x, im_y) its pixel coordinates (corner convention, as QGIS and ODM
// give them). Raw photos or video frames are not supported.
struct GcpObservation {
  std::string name;              // gcp_name, or "line N"
  Eigen::Vector2d true_m;        // geo_x, geo_y in the region CRS, metres
  std::string raster;            // the raster's absolute path
  Eigen::Vector2d shown_m;       // where the raster shows it, map metres (the raster's CRS)
  int line = 0;
};
// Reads the file, converting the coordinates to `epsg`. Throws InputError naming the file
// and line for a bad line, an unknown CRS, a raster that cannot be opened, has no
// geotransform or another CRS than `epsg`.
std::vector<GcpObservation> ReadGcpList(const std::string& path, int epsg);

// The region-wide correction (region → true map metres) from points `shown` (region metres)
// that should be at `truth`: a similarity (about `pivot`) from two or more points spread over
// more than 1 m, else the mean translation. *rms_m: the RMS residual after it.
Similarity2d FitPointCorrection(const std::vector<Eigen::Vector2d>& shown, const std::vector<Eigen::Vector2d>& truth,
                                const Eigen::Vector2d& pivot, double* rms_m);

}  // namespace orthofuse
