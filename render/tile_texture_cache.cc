#include "render/tile_texture_cache.h"

#include <algorithm>
#include <stdexcept>

namespace orthofuse {

TileTextureCache::TileTextureCache(const GlFunctions& gl, size_t budget_bytes, int tile_px)
    : gl_(gl), tile_px_(tile_px) {
  GLint max_layers = 0;
  gl_.GetIntegerv(GL_MAX_ARRAY_TEXTURE_LAYERS, &max_layers);
  const size_t tile_bytes = static_cast<size_t>(tile_px) * tile_px * 4;
  capacity_ = static_cast<int>(std::min<size_t>(budget_bytes / tile_bytes, static_cast<size_t>(max_layers)));
  if (capacity_ < 16) {
    throw std::runtime_error("tile texture budget of " + std::to_string(budget_bytes >> 20) +
                             " MiB holds fewer than 16 tiles");
  }
  gl_.GenTextures(1, &texture_);
  gl_.BindTexture(GL_TEXTURE_2D_ARRAY, texture_);
  gl_.TexImage3D(GL_TEXTURE_2D_ARRAY, 0, GL_RGBA8, tile_px, tile_px, capacity_, 0, GL_BGRA,
                 GL_UNSIGNED_BYTE, nullptr);
  gl_.TexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  gl_.TexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  gl_.TexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  gl_.TexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  CheckGl(gl_, "allocating the tile texture array (" + std::to_string(capacity_) + " layers)");
}

TileTextureCache::~TileTextureCache() { gl_.DeleteTextures(1, &texture_); }

int TileTextureCache::Touch(std::unordered_map<TileId, Slot>::iterator it) {
  lru_.splice(lru_.begin(), lru_, it->second.lru);
  it->second.used_frame = frame_;
  return it->second.layer;
}

int TileTextureCache::Find(const TileId& tile, int64_t version) {
  const auto it = slots_.find(tile);
  if (it == slots_.end() || it->second.version != version) return -1;
  return Touch(it);
}

int TileTextureCache::FindAny(const TileId& tile, int64_t* version) {
  const auto it = slots_.find(tile);
  if (it == slots_.end()) return -1;
  if (version != nullptr) *version = it->second.version;
  return Touch(it);
}

int TileTextureCache::Upload(const TileId& tile, int64_t version, const cv::Mat& bgra) {
  if (bgra.type() != CV_8UC4 || bgra.cols != tile_px_ || bgra.rows != tile_px_) {
    throw std::invalid_argument("TileTextureCache::Upload: tile " + tile.ToString() + " is not CV_8UC4 " +
                                std::to_string(tile_px_) + " px");
  }
  auto it = slots_.find(tile);
  if (it == slots_.end()) {
    int layer = -1;
    if (next_free_ < capacity_) {
      layer = next_free_++;
    } else {
      const TileId victim = lru_.back();
      const auto v = slots_.find(victim);
      if (v->second.used_frame == frame_) return -1;  // all layers are on screen
      layer = v->second.layer;
      slots_.erase(v);
      lru_.pop_back();
    }
    lru_.push_front(tile);
    it = slots_.emplace(tile, Slot{layer, version, frame_, lru_.begin()}).first;
  }
  it->second.version = version;
  Touch(it);
  gl_.BindTexture(GL_TEXTURE_2D_ARRAY, texture_);
  gl_.PixelStorei(GL_UNPACK_ALIGNMENT, 4);
  gl_.PixelStorei(GL_UNPACK_ROW_LENGTH, static_cast<GLint>(bgra.step[0] / 4));
  gl_.TexSubImage3D(GL_TEXTURE_2D_ARRAY, 0, 0, 0, it->second.layer, tile_px_, tile_px_, 1, GL_BGRA,
                    GL_UNSIGNED_BYTE, bgra.data);
  gl_.PixelStorei(GL_UNPACK_ROW_LENGTH, 0);
  ++uploads_;
  return it->second.layer;
}

}  // namespace orthofuse
