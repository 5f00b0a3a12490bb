#pragma once

#include <string>

#include "app/pipeline/app_config.h"

namespace orthofuse {

// `orthofuse map INPUT --out SESSION`: the mapping back end fed from known poses — an NPU
// Drone-Map dataset (its trajectory.txt, GPS.Origin and Plane) or a simulated flight (its
// truth/poses.csv and world origin, flat ground). Every frame with a pose is a keyframe:
// ortho-rectified, blended into the multiband tile grid, and its dirty tiles written as
// GeoTIFFs with mosaic.vrt kept current. The SLAM and the time sync will feed the same path.
// Bands, memory budget, gain compensation and view-angle clip come from config.blender.
struct MapArgs {
  std::string input;     // NPU dataset or simulated flight folder
  std::string out_dir;   // the session folder
  double gsd_m = 0;      // mosaic GSD; 0 = the tile-grid level at the keyframes' median GSD
  bool force = false;    // write into a non-empty folder
  bool check_alignment = false;   // measure each keyframe's shift against the previous one
  std::string dem_path;  // "" = the plane; else a DEM GeoTIFF as the height grid (its plane the fallback)
};
int RunMap(const MapArgs& args, const AppConfig& config);

// `orthofuse export SESSION`: one Cloud-Optimized GeoTIFF (SESSION/mosaic.tif, with
// overviews) from the session's mosaic.vrt, and optionally XYZ web tiles
// (SESSION/xyz/{z}/{x}/{y}.png, EPSG:3857).
struct ExportArgs {
  std::string session_dir;
  std::string cog_path;       // "" = SESSION/mosaic.tif
  int xyz_min_zoom = -1;      // < 0: no web tiles
  int xyz_max_zoom = -1;
  std::string xyz_format = "PNG";  // PNG or WEBP
};
int RunExport(const ExportArgs& args);

}  // namespace orthofuse
