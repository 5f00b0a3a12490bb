#pragma once

// Private to blender: what region_merge.cc and region_merge_plan.cc share (the merger's state,
// the plan file's JSON, the region folder's lock).

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <cerrno>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "blender/region_merge.h"
#include "core/base/io_error.h"

namespace orthofuse {
namespace region_merge_internal {

std::string ReadText(const std::string& path);
void WriteTextAtomic(const std::string& path, const std::string& text);
nlohmann::json SimToJson(const Similarity2d& s);
Similarity2d SimFromJson(const nlohmann::json& j);
nlohmann::json SessionToJson(const RegionSession& s);
RegionSession SessionFromJson(const nlohmann::json& j);
std::set<TileId> RegionTilesOf(const SessionMosaic& s, const Similarity2d& sim, const TileGrid& grid, int level);
std::vector<TileId> Common(const std::set<TileId>& a, const std::set<TileId>& b);

// An exclusive flock(2) for the object's lifetime (works across hosts on NFSv4 / Lustre).
class FileLock {
 public:
  explicit FileLock(const std::string& path) {
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT, 0644);
    if (fd_ < 0) throw IoError(path, "cannot open the lock file", errno);
    if (::flock(fd_, LOCK_EX) != 0) {
      const int error_number = errno;
      ::close(fd_);
      throw IoError(path, "cannot lock the file", error_number);
    }
  }
  ~FileLock() {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace region_merge_internal

struct RegionMerger::Impl {
  RegionMergeOptions options;
  std::vector<std::string> given;
  std::vector<std::unique_ptr<SessionMosaic>> mosaics;  // parallel to plan.sessions
  RegionPlan plan;
  bool planned = false;
  std::vector<std::set<TileId>> region_tiles;  // per session, through its correction
  std::vector<TileId> tiles;
  bool tiles_done = false;
  std::unique_ptr<RegionTileCache> cache;

  // Window apron around a tile, px: 2^(B+2) (128 for 5 bands), about the reach of the
  // coarsest band's pyrDown + pyrUp, so that neighbouring tiles' windows agree at their edge.
  int Apron() const { return plan.num_bands <= 1 ? 0 : 1 << (plan.num_bands + 2); }
};

}  // namespace orthofuse
