#pragma once

// The CPU side of the map renderer's tile cache: the mosaic's tiles at its own level (read
// from the session's GeoTIFFs, or handed over by the live pipeline) and every coarser level
// above it, built on demand by 2×2 averaging of the four children (so a view of the whole
// 3 km session reads 256-px tiles, never 14 000 of them per frame). Tile images are BGRA
// with colour premultiplied by alpha (made so as they are read or pushed: the blender's
// tiles carry colour under alpha 0), so averaging and GL blending of partly covered tiles
// are exact.
// Images are kept under a byte budget, least recently used out first; a version per tile
// (bumped by Update() on the tile and all its ancestors) tells stale copies apart.
//
//   TileSource source(session.dir, session.level, session.tiles, TileGrid(), {});
//   cv::Mat coarse = source.Get({session.level + 3, 12, 97});   // 2048-px-wide area
//   source.Update({session.level, 100, 781}, new_bgra);          // from a TileEvent
//
// Thread-safety: every public method is thread-safe (one mutex; files are read and tiles
// averaged outside it).

#include <cstddef>
#include <cstdint>
#include <list>
#include <mutex>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include <opencv2/core.hpp>

#include "blender/tile_grid.h"

namespace orthofuse {

class TileSource {
 public:
  struct Options {
    size_t budget_bytes = size_t{512} << 20;  // tile images kept in memory, bytes, >= 1 tile
    bool Check(std::string* reason) const;
  };

  // `base_level`: the mosaic's level (its tiles under session_dir/tiles/L<base_level>);
  // `tiles`: those on disk now. Throws std::invalid_argument for bad options.
  TileSource(const std::string& session_dir, int base_level, const std::vector<TileId>& tiles,
             const TileGrid& grid, const Options& options);

  int base_level() const { return base_level_; }
  const TileGrid& grid() const { return grid_; }
  // True when the tile (any level ≥ base) has mosaic data under it.
  bool Exists(const TileId& tile) const;
  // Current version of a tile (0 when it never changed since start); thread-safe.
  int64_t Version(const TileId& tile) const;
  // The tile's image, CV_8UC4 tile_px², premultiplied BGRA, row 0 at the north edge, and
  // its version in *version. Empty when no data exists under the tile or it cannot be read
  // (logged). Levels below base are not served (empty).
  cv::Mat Get(const TileId& tile, int64_t* version = nullptr);
  // A new content for a base-level tile (the live feed): `bgra` empty = re-read its file.
  // Bumps the version of the tile and its ancestors. Tiles of other levels are ignored.
  void Update(const TileId& tile, const cv::Mat& bgra);
  // Bytes of tile images held now.
  size_t bytes() const;

 private:
  struct Entry {
    cv::Mat image;
    int64_t version = 0;
    std::list<TileId>::iterator lru;
  };
  static TileId Parent(const TileId& t) { return {t.level + 1, FloorHalf(t.col), FloorHalf(t.row)}; }
  static int FloorHalf(int v) { return v >= 0 ? v / 2 : -((-v + 1) / 2); }
  cv::Mat Build(const TileId& tile);
  cv::Mat ReadBase(const TileId& tile) const;
  void Put(const TileId& tile, const cv::Mat& image, int64_t version);  // lock held
  void MarkExists(const TileId& tile);                                   // lock held
  int64_t VersionLocked(const TileId& tile) const;

  std::string session_dir_;
  int base_level_;
  TileGrid grid_;
  Options options_;
  mutable std::mutex mutex_;
  std::unordered_set<TileId> exists_;           // base tiles and every ancestor
  std::unordered_map<TileId, int64_t> versions_;
  std::unordered_map<TileId, Entry> cache_;
  std::list<TileId> lru_;  // front = most recently used
  size_t bytes_ = 0;
};

}  // namespace orthofuse
