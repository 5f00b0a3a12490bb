#include "render/map_scene.h"

#include <algorithm>

namespace orthofuse {

MapScene::MapScene(const SessionData& session, const TileSource::Options& tiles)
    : source_(std::make_unique<TileSource>(session.dir, session.level, session.tiles, session.grid, tiles)) {
  content_.epsg = session.epsg;
  content_.track = session.keyframes;
  content_.gps = session.gps_fixes;
  content_.footprints = session.footprints;
  content_.status = session.status;
  if (!session.tiles.empty()) {
    bounds_ = session.bounds;
    has_bounds_ = true;
  }
}

MapScene::MapScene(const std::string& session_dir, int level, int epsg, const TileSource::Options& tiles)
    : source_(std::make_unique<TileSource>(session_dir, level, std::vector<TileId>{}, TileGrid(), tiles)) {
  content_.epsg = epsg;
}

void MapScene::OnTile(const TileId& tile, const cv::Mat& bgra) {
  std::lock_guard<std::mutex> lock(mutex_);
  pending_.tiles.emplace_back(tile, bgra);
}

void MapScene::OnKeyframe(const SessionFootprint& footprint, const TrackPoint& centre) {
  std::lock_guard<std::mutex> lock(mutex_);
  pending_.keyframes.emplace_back(footprint, centre);
}

void MapScene::OnStatus(const SessionStatus& status) {
  std::lock_guard<std::mutex> lock(mutex_);
  pending_.has_status = true;
  pending_.status = status;
}

void MapScene::OnSessionFiles(const SessionData& files, int epsg) {
  std::lock_guard<std::mutex> lock(mutex_);
  pending_.has_files = true;
  pending_.files.keyframes = files.keyframes;
  pending_.files.gps_fixes = files.gps_fixes;
  pending_.files.footprints = files.footprints;
  pending_.files.status = files.status;
  pending_.epsg = epsg;
}

void MapScene::Grow(const TileBoundsM& b) {
  if (!has_bounds_) {
    bounds_ = b;
    has_bounds_ = true;
    return;
  }
  bounds_.x_min_m = std::min(bounds_.x_min_m, b.x_min_m);
  bounds_.y_min_m = std::min(bounds_.y_min_m, b.y_min_m);
  bounds_.x_max_m = std::max(bounds_.x_max_m, b.x_max_m);
  bounds_.y_max_m = std::max(bounds_.y_max_m, b.y_max_m);
}

bool MapScene::Drain() {
  Pending p;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    std::swap(p, pending_);
  }
  if (p.has_files) {
    content_.epsg = p.epsg;
    content_.track = std::move(p.files.keyframes);
    track_index_.clear();
    content_.gps = std::move(p.files.gps_fixes);
    content_.footprints = std::move(p.files.footprints);
    content_.status = p.files.status;
  }
  for (const auto& [tile, bgra] : p.tiles) {
    source_->Update(tile, bgra);
    if (tile.level == source_->base_level()) Grow(source_->grid().TileBounds(tile));
  }
  for (auto& [footprint, centre] : p.keyframes) {
    // A keyframe blended again (a re-blend after a loop closure or a new georeference): its
    // footprint moves to the end (the latest blended) and its track point is corrected.
    const auto known = track_index_.find(footprint.id);
    if (known != track_index_.end()) {
      auto& fps = content_.footprints;
      fps.erase(std::remove_if(fps.begin(), fps.end(), [&](const SessionFootprint& f) { return f.id == footprint.id; }),
                fps.end());
      if (known->second < content_.track.size()) content_.track[known->second] = centre;
    } else {
      track_index_[footprint.id] = content_.track.size();
      content_.track.push_back(centre);
    }
    if (footprint.ring_m.size() >= 3) content_.footprints.push_back(std::move(footprint));
  }
  if (p.has_status) content_.status = p.status;
  return !p.tiles.empty() || !p.keyframes.empty() || p.has_status || p.has_files;
}

bool MapScene::Bounds(TileBoundsM* bounds) const {
  if (has_bounds_) *bounds = bounds_;
  return has_bounds_;
}

bool MapScene::DronePosition(Eigen::Vector2d* xy_m) const {
  if (content_.track.empty()) return false;
  *xy_m = content_.track.back().xy_m;
  return true;
}

}  // namespace orthofuse
