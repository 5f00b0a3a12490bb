#include "render/session_watcher.h"

#include <glog/logging.h>

#include <chrono>
#include <cstdio>
#include <stdexcept>

#include "blender/geotiff_io.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

// The session files the overlays come from (stats.json also names the GPS log).
constexpr const char* kOverlayFiles[] = {"keyframes.csv", "footprints.geojson", "frames.csv", "stats.json",
                                         "sync.json"};

}  // namespace

bool SessionWatcher::Options::Check(std::string* reason) const {
  if (!(interval_s >= 0.01 && interval_s <= 3600)) {
    *reason = "interval_s must be in [0.01, 3600]";
    return false;
  }
  return true;
}

SessionWatcher::SessionWatcher(const std::string& session_dir, MapScene* scene, const Options& options,
                               bool seen_now)
    : dir_(session_dir), scene_(scene), options_(options) {
  std::string reason;
  if (!options.Check(&reason)) throw std::invalid_argument("SessionWatcher: " + reason);
  if (seen_now) {
    // What the scene was loaded from counts as seen: remember it without pushing.
    level_ = scene->source().base_level();
    epsg_ = scene->content().epsg;
    MapScene* real = scene_;
    scene_ = nullptr;  // Scan() pushes nothing while this is null
    Scan();
    scene_ = real;
  }
  if (options_.thread) worker_ = std::thread([this] { Run(); });
}

SessionWatcher::~SessionWatcher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (worker_.joinable()) worker_.join();
}

int64_t SessionWatcher::scans() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return scans_;
}

void SessionWatcher::Run() {
  std::unique_lock<std::mutex> lock(mutex_);
  const auto interval = std::chrono::duration<double>(options_.interval_s);
  while (!wake_.wait_for(lock, interval, [this] { return stop_; })) {
    lock.unlock();
    try {
      Scan();
    } catch (const std::exception& e) {  // never across the thread: retried next time
      LOG(WARNING) << dir_ << ": session not re-read: " << e.what();
    }
    lock.lock();
  }
}

bool SessionWatcher::FilesChanged() {
  bool changed = false;
  for (const char* name : kOverlayFiles) {
    std::error_code ec;
    const fs::path path = fs::path(dir_) / name;
    Stamp now;
    now.mtime = fs::last_write_time(path, ec);
    if (!ec) now.size = fs::file_size(path, ec);
    if (ec) now = Stamp();  // absent
    const auto it = files_.find(name);
    if (it == files_.end() || !(it->second == now)) changed = true;
    files_[name] = now;
  }
  return changed;
}

SessionWatcher::ScanSummary SessionWatcher::Scan() {
  ScanSummary summary;
  if (level_ < 0) ScanTiles(dir_, -1, &level_);  // a session with no tile yet
  if (level_ >= 0) {
    std::error_code ec;
    const fs::path level_dir = fs::path(dir_) / "tiles" / ("L" + std::to_string(level_));
    for (fs::directory_iterator it(level_dir, ec), end; !ec && it != end; it.increment(ec)) {
      const fs::path& path = it->path();
      if (path.extension() != ".tif") continue;
      TileId tile{level_, 0, 0};
      if (std::sscanf(path.stem().c_str(), "%d_%d", &tile.col, &tile.row) != 2) continue;
      std::error_code stat_ec;
      Stamp now;
      now.mtime = it->last_write_time(stat_ec);
      if (!stat_ec) now.size = it->file_size(stat_ec);
      if (stat_ec) continue;  // renamed away meanwhile: seen next time
      auto [slot, added] = tiles_.try_emplace(tile, now);
      if (!added && slot->second == now) continue;
      slot->second = now;
      if (epsg_ == 0) {
        try {
          RasterGrid grid;
          ReadGeoRaster(path.string(), &grid);
          epsg_ = grid.epsg;
        } catch (const InputError& e) {
          LOG(WARNING) << e.what();
        }
      }
      ++summary.tiles_changed;
      if (scene_ != nullptr) scene_->OnTileWritten(tile);
    }
  }
  // (While the constructor marks what is there as seen, scene_ is null: nothing is read.)
  if (FilesChanged() && scene_ != nullptr) {
    SessionData files;
    try {
      if (epsg_ == 0) throw InputError(dir_, "no tile yet to project the track into");
      ReadSessionOverlays(dir_, epsg_, options_.read_gps, &files);
      summary.files_changed = true;
      scene_->OnSessionFiles(files, epsg_);
    } catch (const InputError& e) {
      VLOG(1) << "session files not read yet (retried): " << e.what();
      files_.clear();  // look again next time
    }
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++scans_;
  }
  return summary;
}

}  // namespace orthofuse
