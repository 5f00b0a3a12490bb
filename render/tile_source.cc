#include "render/tile_source.h"

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include <stdexcept>

#include "blender/geotiff_io.h"
#include "core/base/input_error.h"

namespace orthofuse {

// Colour × alpha in place (CV_8UC4). The blender's tiles carry colour under alpha 0 (its
// multiband pyramid spreads it past the coverage), which premultiplied blending would add.
static void Premultiply(cv::Mat* bgra) {
  for (int r = 0; r < bgra->rows; ++r) {
    cv::Vec4b* p = bgra->ptr<cv::Vec4b>(r);
    for (int c = 0; c < bgra->cols; ++c) {
      const int a = p[c][3];
      if (a == 255) continue;
      for (int k = 0; k < 3; ++k) p[c][k] = static_cast<uchar>((p[c][k] * a + 127) / 255);
    }
  }
}

// Coarsest level a tile's ancestors are tracked to (the grid's own limit).
static int TopLevel(const TileGrid& grid) { return grid.options().max_level; }

bool TileSource::Options::Check(std::string* reason) const {
  if (budget_bytes < size_t{256} * 256 * 4) {
    *reason = "budget_bytes must hold at least one 256-px tile (262144 bytes)";
    return false;
  }
  return true;
}

TileSource::TileSource(const std::string& session_dir, int base_level, const std::vector<TileId>& tiles,
                       const TileGrid& grid, const Options& options)
    : session_dir_(session_dir), base_level_(base_level), grid_(grid), options_(options) {
  std::string reason;
  if (!options.Check(&reason)) throw std::invalid_argument("TileSource: " + reason);
  for (const TileId& t : tiles) {
    if (t.level == base_level_) MarkExists(t);
  }
}

void TileSource::MarkExists(const TileId& tile) {
  for (TileId t = tile; t.level <= TopLevel(grid_); t = Parent(t)) {
    if (!exists_.insert(t).second) break;  // its ancestors are in already
  }
}

bool TileSource::Exists(const TileId& tile) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return exists_.count(tile) > 0;
}

int64_t TileSource::VersionLocked(const TileId& tile) const {
  const auto it = versions_.find(tile);
  return it == versions_.end() ? 0 : it->second;
}

int64_t TileSource::Version(const TileId& tile) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return VersionLocked(tile);
}

size_t TileSource::bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return bytes_;
}

cv::Mat TileSource::Get(const TileId& tile, int64_t* version) {
  int64_t want = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    want = VersionLocked(tile);
    if (version != nullptr) *version = want;
    if (tile.level < base_level_ || exists_.count(tile) == 0) return cv::Mat();
    const auto it = cache_.find(tile);
    if (it != cache_.end() && it->second.version == want) {
      lru_.splice(lru_.begin(), lru_, it->second.lru);
      return it->second.image;
    }
  }
  cv::Mat image = tile.level == base_level_ ? ReadBase(tile) : Build(tile);
  if (!image.empty()) {
    std::lock_guard<std::mutex> lock(mutex_);
    Put(tile, image, want);
  }
  return image;
}

cv::Mat TileSource::ReadBase(const TileId& tile) const {
  const std::string path = session_dir_ + "/tiles/L" + std::to_string(tile.level) + "/" +
                           std::to_string(tile.col) + "_" + std::to_string(tile.row) + ".tif";
  try {
    RasterGrid grid;
    cv::Mat image = ReadGeoRaster(path, &grid);
    if (image.type() == CV_8UC3) cv::cvtColor(image, image, cv::COLOR_BGR2BGRA);
    Premultiply(&image);
    const int px = grid_.tile_px();
    if (image.cols != px || image.rows != px) cv::resize(image, image, cv::Size(px, px), 0, 0, cv::INTER_AREA);
    return image;
  } catch (const InputError& e) {
    LOG(WARNING) << "tile not drawn: " << e.what();
    return cv::Mat();
  }
}

cv::Mat TileSource::Build(const TileId& tile) {
  const int px = grid_.tile_px();
  const int half = px / 2;
  cv::Mat out(px, px, CV_8UC4, cv::Scalar::all(0));
  bool any = false;
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      const TileId child{tile.level - 1, 2 * tile.col + dx, 2 * tile.row + dy};
      const cv::Mat image = Get(child);
      if (image.empty()) continue;
      // Grid rows run north, image rows south: the northern child (dy = 1) is the top half.
      cv::Mat quarter = out(cv::Rect(dx * half, (1 - dy) * half, half, half));
      cv::resize(image, quarter, quarter.size(), 0, 0, cv::INTER_AREA);
      any = true;
    }
  }
  return any ? out : cv::Mat();
}

void TileSource::Put(const TileId& tile, const cv::Mat& image, int64_t version) {
  auto it = cache_.find(tile);
  if (it != cache_.end()) {
    bytes_ -= it->second.image.total() * it->second.image.elemSize();
    lru_.erase(it->second.lru);
    cache_.erase(it);
  }
  lru_.push_front(tile);
  cache_[tile] = Entry{image, version, lru_.begin()};
  bytes_ += image.total() * image.elemSize();
  while (bytes_ > options_.budget_bytes && lru_.size() > 1) {
    const TileId victim = lru_.back();
    const auto v = cache_.find(victim);
    bytes_ -= v->second.image.total() * v->second.image.elemSize();
    cache_.erase(v);
    lru_.pop_back();
  }
}

void TileSource::Update(const TileId& tile, const cv::Mat& bgra) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (base_level_ < 0) base_level_ = tile.level;
  if (tile.level != base_level_) return;
  MarkExists(tile);
  for (TileId t = tile; t.level <= TopLevel(grid_); t = Parent(t)) ++versions_[t];
  if (!bgra.empty()) {
    cv::Mat image;
    if (bgra.type() == CV_8UC3) {
      cv::cvtColor(bgra, image, cv::COLOR_BGR2BGRA);
    } else {
      image = bgra.clone();  // the caller's tile stays as it is
      Premultiply(&image);
    }
    Put(tile, image, VersionLocked(tile));
  }
}

}  // namespace orthofuse
