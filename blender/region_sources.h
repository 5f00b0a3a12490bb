#pragma once

// What a regional merge (issue 24) reads: the sessions' tiles, warped onto a window of the
// region's tile grid through each session's correction (a 2-D similarity in map metres),
// with a byte-bounded cache of decoded tiles.
//
//   TileGrid grid;
//   SessionMosaic a("/data/flight1"), b("/data/flight2");   // tiles/L<l>/<c>_<r>.tif
//   RegionTileCache cache(64 << 20);
//   Similarity2d s = Similarity2d::Translation(pivot, 0.4, -0.2);   // region = s(session)
//   WarpedWindow w = WarpSessionWindow(b, s, grid, a.level(), window_px, &cache, true);
//
// Thread-safety: none (one thread per merge job; GDAL datasets opened and closed per tile).

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <list>
#include <map>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "blender/tile_grid.h"

namespace orthofuse {

// region = pivot + t + s·R(θ)·(session − pivot), in map metres, written with a = s·cos θ,
// b = s·sin θ: x' = px + tx + a·(x − px) − b·(y − py), y' = py + ty + b·(x − px) + a·(y − py).
// The pivot (a point near the region, fixed per region) keeps the numbers small.
struct Similarity2d {
  double pivot_x = 0, pivot_y = 0;
  double a = 1, b = 0, tx = 0, ty = 0;

  static Similarity2d Identity(const Eigen::Vector2d& pivot);
  static Similarity2d Translation(const Eigen::Vector2d& pivot, double dx, double dy);
  Eigen::Vector2d Apply(const Eigen::Vector2d& session_m) const;
  Eigen::Vector2d ApplyInverse(const Eigen::Vector2d& region_m) const;
  // (this ∘ inner)(p) = this(inner(p)); both must share the pivot.
  Similarity2d After(const Similarity2d& inner) const;
  double Scale() const;
  double AngleDeg() const;
  bool IsIdentity() const { return a == 1 && b == 0 && tx == 0 && ty == 0; }
  // "shift (+0.412, -0.187) m, rotation +0.010°, scale 1.00002".
  std::string BriefReport() const;
};

// One session folder as a mosaic source: its finest level's tiles (tiles/L<l>/<c>_<r>.tif,
// found by listing the folder), its CRS (read from one tile) and, when the session wrote
// them (`blender.write_weights`), its blend-weight rasters weights/L<l>/<c>_<r>.tif
// (Float32, Σ of the keyframe weights at each pixel).
class SessionMosaic {
 public:
  // Throws InputError naming the folder when it has no tiles or a tile has no EPSG CRS.
  SessionMosaic(const std::string& dir, const TileGrid& grid);

  const std::string& dir() const { return dir_; }    // absolute, normalised
  const std::string& name() const { return name_; }  // the folder's last component
  int epsg() const { return epsg_; }
  int level() const { return level_; }
  double gsd_m() const { return grid_.GsdM(level_); }
  const std::set<TileId>& tiles() const { return tiles_; }
  bool has_weights() const { return has_weights_; }
  // Bounding box of every tile, map metres.
  TileBoundsM Bounds() const;

  std::string TilePath(const TileId& t) const;
  std::string WeightPath(const TileId& t) const;
  // "<bytes>:<mtime ns>" of the tile file (and its weight raster), "" when absent: what a
  // merged tile remembers of its inputs to skip itself when nothing changed.
  std::string TileStamp(const TileId& t) const;

 private:
  std::string dir_, name_;
  TileGrid grid_;
  int epsg_ = 0;
  int level_ = 0;
  std::set<TileId> tiles_;
  bool has_weights_ = false;
};

// Decoded session tiles (BGRA) and weight rasters, least recently used dropped beyond a byte
// budget. Keyed by (session index, tile, kind).
class RegionTileCache {
 public:
  explicit RegionTileCache(size_t budget_bytes) : budget_(budget_bytes) {}
  // The tile's BGRA (CV_8UC4) or weight (CV_32F); empty when the session has no such file.
  // Throws InputError naming the file when it exists but cannot be read.
  cv::Mat Get(int session, const SessionMosaic& s, const TileId& t, bool weight);
  size_t bytes() const { return bytes_; }
  size_t peak_bytes() const { return peak_; }

 private:
  using Key = std::tuple<int, int, int, int, bool>;  // session, level, col, row, weight
  size_t budget_;
  size_t bytes_ = 0, peak_ = 0;
  std::list<Key> lru_;  // front = most recent
  std::map<Key, std::pair<cv::Mat, std::list<Key>::iterator>> entries_;
};

// A session's content on a window of the region grid.
struct WarpedWindow {
  cv::Mat bgra;    // CV_8UC4, the window's size; alpha as read (bilinear at the edges)
  cv::Mat covered; // CV_8U, 255 where alpha is 255 (fully inside the session's coverage)
  cv::Mat weight;  // CV_32F session blend weight × covered (empty unless asked and available)
  int covered_px = 0;
};

// The session tiles (at the session's level) that the window reads through `region_from_session`.
std::vector<TileId> SourceTilesOfWindow(const SessionMosaic& s, const Similarity2d& region_from_session,
                                        const TileGrid& grid, int region_level, const cv::Rect& window_px);

// Session `s` (cache index `index`) resampled onto region window `window_px`: global pixel
// indices of `region_level` (column = x / GSD, row = −y / GSD, so row 0 is the line y = 0 and
// rows run south). An identity correction at the same level copies pixels exactly; any other
// is bilinear. `want_weight`: also the session's weight raster (when it has them).
WarpedWindow WarpSessionWindow(const SessionMosaic& s, int index, const Similarity2d& region_from_session,
                               const TileGrid& grid, int region_level, const cv::Rect& window_px,
                               RegionTileCache* cache, bool want_weight);

// Region window (global px of `level`) of a grid tile: its core grown by `apron_px`.
cv::Rect TileWindowPx(const TileGrid& grid, const TileId& tile, int apron_px);

}  // namespace orthofuse
