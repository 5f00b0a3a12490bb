#pragma once

// The session's by-products beside the mosaic (issue 23), written at the end of a run from
// what the run already has: a surface model (dsm.tif), the sparse georeferenced points
// (points.ply) and the track and footprints as GeoJSON layers (WGS84) for QGIS and web maps.
// Each function takes plain data (ENU metres and the session's LocalEnu / EPSG), writes one
// file atomically (`path.tmp`, then renamed) and throws InputError naming the path when it
// cannot. Stateless; thread-safe for different paths (GDAL is registered once per process).
//
//   DsmSummary dsm = WriteDsm(points_in_enu, enu, epsg, DsmOptions{}, session + "/dsm.tif");
//   WritePointsPly(points_in_enu, colours_rgb, enu, epsg, session + "/points.ply");
//   WriteTrackGeoJson(keyframes, fixes, enu, session + "/track.geojson");
//   WriteFootprintsGeoJson(footprints, enu, session + "/footprints.geojson");

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry/geodesy.h"

namespace orthofuse {

struct DsmOptions {
  double cell_m = 2.0;         // DSM pixel edge in map (UTM) metres, (0, 1000]
  int min_points = 3;          // points a cell needs for a height (else nodata), >= 1; 3: a median, not a mean of 2
  double margin_m = 0.0;       // extra border around the points' extent, metres, >= 0
  double nodata = -9999.0;     // the band's nodata value, written where no height is known
  int max_size_px = 16384;     // the larger raster side may not exceed this, [16, 65536]
  // Returns false and says why (starting with the field name) when a value is invalid.
  bool Check(std::string* reason) const;
};

// What WriteDsm wrote.
struct DsmSummary {
  int epsg = 0;
  int width_px = 0, height_px = 0;
  double cell_m = 0;
  double x_min_m = 0, y_max_m = 0;  // top-left corner, map metres
  int64_t points_used = 0;          // finite points that fell into the raster
  int64_t cells_known = 0;          // cells with a height
  double height_min_m = 0, height_max_m = 0;  // over known cells, ellipsoidal metres
  // "dsm: 412 x 380 px of 2 m (EPSG:32649), 61234 of 156560 cells known, 18000 points".
  std::string BriefReport() const;
};

// Writes a surface model as a single-band Float32 GeoTIFF in EPSG `epsg` (a UTM/UPS code or
// 3857): each cell's value is the median ellipsoidal height (WGS84, metres, the same datum as
// the simulator's truth/dem.tif and the GPS) of the points inside it, `options.nodata` where
// fewer than min_points fell. The band carries unit "m", its nodata and a description stating
// the cell size. Non-finite points are skipped; no finite point → InputError.
DsmSummary WriteDsm(const std::vector<Eigen::Vector3d>& points_in_enu, const LocalEnu& enu, int epsg,
                    const DsmOptions& options, const std::string& path);

// What WritePointsPly wrote.
struct PlySummary {
  int64_t points = 0;
  double offset_e_m = 0, offset_n_m = 0;  // x = easting − offset_e, y = northing − offset_n
  int epsg = 0;
};

// Writes the points as a binary little-endian PLY: float x, y, z and uchar red, green, blue
// per vertex, x/y in map metres of EPSG `epsg` minus an offset (the points' minimum, floored
// to 100 m, so float32 keeps millimetres), z the ellipsoidal height in metres. The header
// states the CRS and the offset as comments: "comment crs EPSG:32649", "comment offset_e_m
// 387600", "comment offset_n_m 2995400", "comment z ellipsoidal_height_m". `colours_rgb`
// is empty (grey 200) or one RGB triple per point. Non-finite points are skipped.
PlySummary WritePointsPly(const std::vector<Eigen::Vector3d>& points_in_enu,
                          const std::vector<std::array<uint8_t, 3>>& colours_rgb, const LocalEnu& enu,
                          int epsg, const std::string& path);

// A keyframe of the camera track: its camera centre in ENU metres.
struct TrackKeyframe {
  int64_t id = 0;
  double t_v_s = 0;  // video clock, seconds
  int map_id = 0;
  Eigen::Vector3d p_in_enu = Eigen::Vector3d::Zero();
};

// A GPS fix as the georeference saw it.
struct TrackFix {
  double t_g_s = 0;  // GPS clock, seconds
  Eigen::Vector3d p_in_enu = Eigen::Vector3d::Zero();
  bool used = true;          // used by the georeference (false: rejected as an outlier)
  double residual_m = -1;    // horizontal distance to the georeferenced track, metres (< 0: unknown)
};

// Writes track.geojson: one FeatureCollection (WGS84 lon/lat, height in metres as the third
// coordinate) through OGR's GeoJSON driver, with a "kind" property on every feature:
// "track" (one LineString per map, keyframes in time order; properties map_id, keyframes),
// "keyframe" (a Point each; id, t_v_s, map_id) and "gps_fix" (a Point each; t_g_s, used,
// residual_m, null when unknown).
void WriteTrackGeoJson(const std::vector<TrackKeyframe>& keyframes, const std::vector<TrackFix>& fixes,
                       const LocalEnu& enu, const std::string& path);

// A keyframe's ground footprint as blended into the mosaic.
struct FootprintRecord {
  int64_t id = 0;
  double t_v_s = 0;  // video clock, seconds
  int order = 0;     // 0-based blend order
  int map_id = 0;
  std::vector<Eigen::Vector3d> ring_in_enu;  // the polygon's corners (ENU metres, any orientation)
};

// Writes footprints.geojson, the contract of the session folder: a FeatureCollection in WGS84
// (lon, lat), one Polygon per keyframe (the ring closed, counter-clockwise as RFC 7946 asks),
// properties id (int), t_v_s (real), order (int), map_id (int). Records with fewer than 3
// corners are skipped.
void WriteFootprintsGeoJson(const std::vector<FootprintRecord>& footprints, const LocalEnu& enu,
                            const std::string& path);

// Writes a PNG hillshade (8-bit grey + alpha, transparent where the DSM has no value) of a
// single-band DSM GeoTIFF, GDAL's hillshade (azimuth 315, altitude 45); `z_factor` scales
// heights (2 exaggerates gentle relief). For a picture of a sparse DSM, `fill_cells` > 0 first
// fills holes up to that many cells from their known neighbours (GDALFillNodata, on a copy in
// memory; the file is not changed), and `min_width_px` > 0 enlarges the picture (bilinear,
// alpha nearest) to at least that width. Throws InputError naming the file on failure.
void WriteHillshadePng(const std::string& dsm_path, const std::string& png_path, double z_factor = 1.0,
                       int fill_cells = 0, int min_width_px = 0);

// What WriteOverviewPng wrote: its size and the raster's extent in its CRS.
struct OverviewPng {
  int width_px = 0, height_px = 0;
  int epsg = 0;                                 // 0 when the CRS has no EPSG code
  double x_min_m = 0, y_min_m = 0, x_max_m = 0, y_max_m = 0;  // the raster's extent
  double gsd_m = 0;                             // the raster's own pixel size
  int raster_width_px = 0, raster_height_px = 0;
};

// Writes an overview PNG (RGBA) of a north-up raster (e.g. SESSION/mosaic.vrt or a COG), its
// longer side at most `max_px` pixels (never upsampled), averaging.
OverviewPng WriteOverviewPng(const std::string& raster_path, const std::string& png_path, int max_px);

// The RGB of a north-up RGB(A) raster with an EPSG code (e.g. SESSION/mosaic.vrt) under each
// point (nearest pixel; the point's map position in the raster's CRS), `fallback` where the
// raster has no pixel there (outside it, or alpha 0). For colouring points.ply. Throws
// InputError naming the raster when it cannot be opened or has no EPSG code.
std::vector<std::array<uint8_t, 3>> SampleRasterColours(const std::string& raster_path,
                                                        const std::vector<Eigen::Vector3d>& points_in_enu,
                                                        const LocalEnu& enu, std::array<uint8_t, 3> fallback);

// One XYZ web tile (EPSG:3857, 256 px, y from the north) of SESSION/mosaic.vrt as PNG bytes,
// rendered on demand (bilinear), or "" when the tile holds no mosaic pixel. For `orthofuse
// serve` during live, before any `export --xyz`. Opens its own datasets: thread-safe.
// Throws InputError when the VRT cannot be opened, std::invalid_argument for a bad z/x/y.
std::string RenderWebTilePng(const std::string& session_dir, int z, int x, int y);

}  // namespace orthofuse
