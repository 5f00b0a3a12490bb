#pragma once

// What the map renderer reads of a session folder (every file but the tiles is optional and
// read defensively; keys may be missing):
//   tiles/L<l>/<c>_<r>.tif   the mosaic (the finest level present), its EPSG from a tile
//   keyframes.csv            time,lat,lon,alt,qw,qx,qy,qz → the flight track
//   footprints.geojson       one WGS84 Polygon per blended keyframe (id, t_v_s, order, map_id)
//   frames.csv               index,t_v_s,state,map_id → frames and tracking state
//   stats.json               the run's figures (app/pipeline/session_record.h, format
//                            orthofuse-stats-1: frames, frames_by_state, keyframes_in_mosaic,
//                            frames_per_s, georeferenced, t_vg_s; optional gps.path)
//   sync.json                the georeference (t_vg_s, t_vg_sigma_s, status)
// These are the files the pipeline writes (MappingPipeline::Finish, SessionRecord); the
// time-lapse reveals the footprints in their `order`.
// Everything geographic is projected into the mosaic's map CRS (metres) at load time.

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "blender/tile_grid.h"

namespace orthofuse {

// One keyframe footprint on the ground, map CRS metres (outer ring, not closed).
struct SessionFootprint {
  int64_t id = 0;
  double t_v_s = 0;   // video clock, seconds
  int order = 0;      // 0-based blend order
  int map_id = 0;
  std::vector<Eigen::Vector2d> ring_m;
};

// A point of the flight track: a keyframe's camera centre (or a GPS fix), map CRS metres.
struct TrackPoint {
  double t_s = 0;         // video clock (keyframes) or GPS clock (fixes), seconds
  Eigen::Vector2d xy_m;   // easting, northing
  double alt_m = 0;       // ellipsoidal height (NaN when unknown)
};

// The status line's figures (NaN / -1 where the session does not say).
struct SessionStatus {
  int64_t frames = -1;          // frames pushed (stats.json frames, else frames.csv rows)
  int64_t frames_lost = -1;     // of them, tracking state "lost"
  std::string tracking;         // the last frame's state in frames.csv ("" = unknown)
  int64_t keyframes = -1;       // keyframes in the mosaic
  double t_vg_s = std::numeric_limits<double>::quiet_NaN();        // clock offset t_g - t_v
  double t_vg_sigma_s = std::numeric_limits<double>::quiet_NaN();  // its 1-sigma
  std::string georef;           // sync.json status, else "published"/"none" from stats.json
  double fps = std::numeric_limits<double>::quiet_NaN();           // pipeline frames/s
};

struct SessionData {
  std::string dir;
  TileGrid grid;                 // the default grid (0.05 m · 2^L, 256 px)
  int level = -1;                // mosaic level (finest level with tiles), -1 = no tile
  int epsg = 0;                  // map CRS of the tiles
  std::vector<TileId> tiles;     // every tile of `level` on disk, sorted
  TileBoundsM bounds;            // union of those tiles, map metres
  std::vector<TrackPoint> keyframes;   // keyframes.csv, in file order
  std::vector<TrackPoint> gps_fixes;   // the GPS log named by stats.json (if readable)
  std::vector<SessionFootprint> footprints;  // sorted by order
  SessionStatus status;
};

// Reads a session folder. Throws InputError naming the folder when it has no tile, or naming
// the file (and line / key) when a present file is malformed. `read_gps`: also read the GPS
// log stats.json names (skipped with a warning when it is gone).
SessionData LoadSession(const std::string& dir, bool read_gps = true);

// Reads (again) every file of a session but the tiles: keyframes, footprints, GPS fixes,
// status, projected into `epsg`. Replaces those fields of *s (s->dir is the folder). Throws
// InputError as LoadSession does; an unknown EPSG leaves them empty (logged).
void ReadSessionOverlays(const std::string& dir, int epsg, bool read_gps, SessionData* s);

// The tiles of `level` found under dir/tiles/L<level>; the finest level present when
// level < 0 (then *found_level is set). Sorted.
std::vector<TileId> ScanTiles(const std::string& dir, int level, int* found_level);

}  // namespace orthofuse
