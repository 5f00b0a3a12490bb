#pragma once

// Keeps a MapScene current with a session folder that is still growing (a run writing it
// now, possibly on another machine): every `interval_s` it lists tiles/L<level>/ and the
// session's other files, and pushes into the scene what changed since the last look — a
// tile whose mtime or size changed (or that is new) as MapScene::OnTileWritten, and the
// track / footprints / status again when keyframes.csv, footprints.geojson, frames.csv,
// stats.json or sync.json changed. The tile writer renames finished files into place, so
// a file seen is never half written.
// It polls file times rather than using inotify because a session is often watched over a
// network share (NFS/SMB), where inotify does not see writes made by other machines. A
// listing of 14 000 tiles costs ~10 ms of one core, on the watcher's own thread.
// When the pipeline runs in the same process, feed the scene from its TileEvents instead
// (OnTileWritten); both can run together (a tile pushed twice is read once).
//
//   MapScene scene(LoadSession(dir));
//   SessionWatcher watcher(dir, &scene, {});   // thread started; scans now and every 1 s
//   ... render loop: scene.Drain(); draw ...
//
// Thread-safety: Scan() from one thread at a time; the constructor starts a thread calling
// it unless options.thread is false; the destructor stops and joins it (at once).

#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>

#include "render/map_scene.h"

namespace orthofuse {

class SessionWatcher {
 public:
  struct Options {
    double interval_s = 1.0;  // time between two scans, seconds, in [0.01, 3600]
    bool thread = true;       // false: no thread; the owner calls Scan()
    bool read_gps = true;     // re-read the GPS log stats.json names
    bool Check(std::string* reason) const;
  };
  struct ScanSummary {
    int tiles_changed = 0;   // new or rewritten tiles pushed
    bool files_changed = false;  // track/footprints/status pushed
  };

  // The tiles and files already in `scene` count as seen when `seen_now` (a scene loaded
  // from this folder just before); otherwise the first scan pushes them all. Throws
  // std::invalid_argument for bad options.
  SessionWatcher(const std::string& session_dir, MapScene* scene, const Options& options, bool seen_now = true);
  ~SessionWatcher();
  SessionWatcher(const SessionWatcher&) = delete;
  SessionWatcher& operator=(const SessionWatcher&) = delete;

  // Looks once and pushes what changed. Files that cannot be read yet (a partial CSV line)
  // are logged (VLOG) and retried at the next scan.
  ScanSummary Scan();
  // Scans done so far (thread-safe).
  int64_t scans() const;

 private:
  struct Stamp {
    std::filesystem::file_time_type mtime;
    uintmax_t size = 0;
    bool operator==(const Stamp& o) const { return mtime == o.mtime && size == o.size; }
  };
  bool FilesChanged();
  void Run();

  std::string dir_;
  MapScene* scene_;
  Options options_;
  int level_ = -1;
  int epsg_ = 0;
  std::unordered_map<TileId, Stamp> tiles_;
  std::unordered_map<std::string, Stamp> files_;
  mutable std::mutex mutex_;  // guards stop_, scans_
  std::condition_variable wake_;
  bool stop_ = false;
  int64_t scans_ = 0;
  std::thread worker_;
};

}  // namespace orthofuse
