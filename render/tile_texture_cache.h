#pragma once

// The GPU side of the tile cache: one GL_TEXTURE_2D_ARRAY whose layers hold tiles
// (tile_px² RGBA8 each), a byte budget (layers = budget / tile bytes, capped by the driver's
// GL_MAX_ARRAY_TEXTURE_LAYERS) and LRU replacement, like blender's tile store. A changed tile
// is uploaded into its own layer again with glTexSubImage3D; nothing else is re-sent.
// Layers drawn in the current frame are never evicted in it (Upload returns -1 instead).
//
//   TileTextureCache cache(gl, 256 << 20, 256);
//   cache.BeginFrame();
//   int layer = cache.Find(tile, version);             // -1: not resident at that version
//   if (layer < 0) layer = cache.Upload(tile, version, bgra);
//
// Thread-safety: none; the render thread (owner of the GL context) only.

#include <cstddef>
#include <cstdint>
#include <list>
#include <unordered_map>

#include <opencv2/core.hpp>

#include "blender/tile_grid.h"
#include "render/gl_functions.h"

namespace orthofuse {

class TileTextureCache {
 public:
  // Allocates the texture array. Throws std::runtime_error on GL errors or when the budget
  // holds fewer than 16 tiles.
  TileTextureCache(const GlFunctions& gl, size_t budget_bytes, int tile_px);
  ~TileTextureCache();
  TileTextureCache(const TileTextureCache&) = delete;
  TileTextureCache& operator=(const TileTextureCache&) = delete;

  // Starts a frame: layers used from now on are protected until the next BeginFrame.
  void BeginFrame() { ++frame_; }
  // The layer holding `tile` at `version` (marked used), or -1.
  int Find(const TileId& tile, int64_t version);
  // The layer holding any version of `tile` (a stale placeholder), or -1; marks it used.
  int FindAny(const TileId& tile, int64_t* version = nullptr);
  // Uploads a premultiplied BGRA tile (CV_8UC4, tile_px²) into its layer (reused when the
  // tile is resident, else the least recently used layer not drawn in this frame); returns
  // the layer, or -1 when every layer is in use this frame.
  int Upload(const TileId& tile, int64_t version, const cv::Mat& bgra);

  unsigned texture() const { return texture_; }
  int capacity() const { return capacity_; }
  size_t resident() const { return slots_.size(); }
  int64_t uploads() const { return uploads_; }  // glTexSubImage3D calls so far

 private:
  struct Slot {
    int layer = 0;
    int64_t version = 0;
    int64_t used_frame = 0;
    std::list<TileId>::iterator lru;
  };
  int Touch(std::unordered_map<TileId, Slot>::iterator it);

  const GlFunctions& gl_;
  int tile_px_;
  int capacity_ = 0;
  unsigned texture_ = 0;
  std::unordered_map<TileId, Slot> slots_;
  std::list<TileId> lru_;  // front = most recently used
  int next_free_ = 0;      // layers [next_free_, capacity_) never used yet
  int64_t frame_ = 0;
  int64_t uploads_ = 0;
};

}  // namespace orthofuse
