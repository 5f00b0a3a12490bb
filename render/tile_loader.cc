#include "render/tile_loader.h"

namespace orthofuse {

TileLoader::TileLoader(TileSource* source) : source_(source), worker_([this] { Run(); }) {}

TileLoader::~TileLoader() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  worker_.join();
}

void TileLoader::Want(const std::vector<TileId>& tiles) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const TileId& t : queue_) in_flight_.erase(t);
    queue_.clear();
    for (const TileId& t : tiles) {
      if (in_flight_.insert(t).second) queue_.push_back(t);
    }
  }
  wake_.notify_one();
}

std::vector<LoadedTile> TileLoader::TakeLoaded() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<LoadedTile> out;
  out.swap(loaded_);
  for (const LoadedTile& t : out) in_flight_.erase(t.tile);
  return out;
}

size_t TileLoader::Pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return in_flight_.size();
}

void TileLoader::Run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return stop_ || !queue_.empty(); });
    if (stop_) return;
    const TileId tile = queue_.front();
    queue_.pop_front();
    lock.unlock();
    LoadedTile done;
    done.tile = tile;
    done.image = source_->Get(tile, &done.version);
    lock.lock();
    loaded_.push_back(std::move(done));
  }
}

}  // namespace orthofuse
