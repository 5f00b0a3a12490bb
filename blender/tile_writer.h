#pragma once

#include <opencv2/core.hpp>

#include <set>
#include <string>
#include <utility>
#include <vector>

#include "blender/tile_grid.h"

namespace orthofuse {

// Writes the session's tiles and keeps its mosaic.vrt current:
//   <session>/tiles/L<level>/<col>_<row>.tif   north-up BGRA GeoTIFF (alpha = coverage),
//                                              DEFLATE, PixelIsArea, the session's EPSG,
//                                              geotransform exactly the tile grid's
//   <session>/mosaic.vrt                        GDAL VRT over every tile of one level
// Both are written atomically (to `.tmp`, then renamed), so a viewer never reads half a file.
// Tiles already on disk (a resumed session) are found at construction and stay in the VRT.
//
// Thread-safety: none. One writer thread owns the object and every GDAL dataset it opens
// (WriteTiles encodes on helper threads it joins before returning).
//
//   TileWriter writer(session_dir, 32649, TileGrid());
//   for (const auto& [id, bgra] : dirty) writer.WriteTile(id, bgra);
//   writer.UpdateVrt();   // once per batch
class TileWriter {
 public:
  struct Options {
    // Level the VRT is built over; -1: the finest level that has any tile.
    int vrt_level = -1;
    bool deflate = true;  // DEFLATE + horizontal predictor inside the tile GeoTIFFs
    // ZLEVEL of the tiles: 1, the fastest. The live tiles are rewritten at every update
    // (620-760 writes per phantom3-village run); level 1 saved ~5 ms of CPU per tile against
    // GDAL's default 6 and made them 6 % larger (docs/benchmarks.md, "Blender"). `orthofuse
    // export` writes its COG at GDAL's default.
    int deflate_level = 1;
  };

  // Creates <session>/tiles. Throws InputError naming the folder when it cannot be created
  // or written, or std::invalid_argument when the EPSG code is not a known CRS.
  TileWriter(const std::string& session_dir, int epsg, const TileGrid& grid);
  TileWriter(const std::string& session_dir, int epsg, const TileGrid& grid,
             const Options& options);

  // Writes (or rewrites) one tile from a CV_8UC4 BGRA image of tile_px × tile_px pixels,
  // row 0 at the north edge. Marks the VRT dirty. Throws InputError naming the file on
  // failure (unwritable folder, disk full); the previous version of the tile then stays.
  void WriteTile(const TileId& tile, const cv::Mat& bgra);
  // Writes many tiles as WriteTile does, `threads` tiles at a time (each its own GDAL dataset:
  // DEFLATE dominates a tile write). Every tile is attempted; the first failure is rethrown
  // after the others, naming its file.
  void WriteTiles(const std::vector<std::pair<TileId, cv::Mat>>& tiles, int threads = 2);

  // Rewrites mosaic.vrt (the VrtLevel() tiles, RGBA, extent = their bounding box, missing
  // tiles read as alpha 0) when a tile was added since the last call; a rewrite of an
  // existing tile does not change the VRT. Through the VRT, uncovered pixels (alpha 0) read
  // as colour 0. The XML is written from the tile grid without opening any tile: O(tiles)
  // text per call (~1.6 KB per tile), so call it once per batch. Returns true when it wrote.
  // Throws InputError naming the VRT on failure.
  bool UpdateVrt();

  // The level UpdateVrt uses (Options::vrt_level, or the finest level written); -1 when no
  // tile exists yet.
  int VrtLevel() const;

  // <session>/tiles/L<level>/<col>_<row>.tif
  std::string TilePath(const TileId& tile) const;
  // <session>/mosaic.vrt
  std::string VrtPath() const;
  // Every tile on disk (found at start or written since), sorted.
  const std::set<TileId>& tiles() const { return tiles_; }
  const TileGrid& grid() const { return grid_; }
  int epsg() const { return epsg_; }

 private:
  void ScanExistingTiles();
  void EnsureLevelDir(int level);
  // Writes the VRT over `level`'s tiles to `path` (a temporary).
  void WriteVrtFile(const std::string& path, int level) const;

  std::string session_dir_;
  int epsg_;
  std::string srs_wkt_;  // the EPSG code's CRS as WKT1, for the VRT
  TileGrid grid_;
  Options options_;
  std::set<TileId> tiles_;
  std::set<int> level_dirs_;  // tiles/L<level> folders known to exist
  bool vrt_dirty_ = false;
};

}  // namespace orthofuse
