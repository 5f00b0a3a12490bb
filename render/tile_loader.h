#pragma once

// A background thread that fetches tile images from a TileSource (GeoTIFF decode, 2×2
// averaging of coarse levels) for the render thread, which never waits for it: each frame
// the render thread says which tiles it wants (Want) and takes what has arrived (TakeLoaded),
// drawing coarser tiles as placeholders meanwhile.
//
//   TileLoader loader(&source);
//   loader.Want(missing);                     // replaces the previous wish list
//   for (auto& t : loader.TakeLoaded()) cache.Upload(t.tile, t.version, t.image);
//
// Thread-safety: Want / TakeLoaded / Pending from any thread; one worker thread owned by the
// object, stopped and joined by the destructor.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <thread>
#include <unordered_set>
#include <vector>

#include <opencv2/core.hpp>

#include "render/tile_source.h"

namespace orthofuse {

struct LoadedTile {
  TileId tile;
  int64_t version = 0;
  cv::Mat image;  // empty when the tile has no data
};

class TileLoader {
 public:
  // The number of loaded tiles waiting to be taken is bounded by the wish list (each wished
  // tile is loaded once), so memory stays at most one screenful of tiles.
  explicit TileLoader(TileSource* source);
  ~TileLoader();
  TileLoader(const TileLoader&) = delete;
  TileLoader& operator=(const TileLoader&) = delete;

  // The tiles the render thread needs now, most important first; replaces the previous list
  // (tiles no longer wanted are not loaded). Tiles being loaded or waiting are not repeated.
  void Want(const std::vector<TileId>& tiles);
  // Tiles loaded since the last call.
  std::vector<LoadedTile> TakeLoaded();
  // Tiles wished for and not yet taken (0 when the loader is idle and everything was taken).
  size_t Pending() const;

 private:
  void Run();

  TileSource* source_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<TileId> queue_;
  std::unordered_set<TileId> in_flight_;  // queued, loading or loaded and not taken
  std::vector<LoadedTile> loaded_;
  bool stop_ = false;
  std::thread worker_;
};

}  // namespace orthofuse
