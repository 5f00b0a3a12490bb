#pragma once

// The map as the renderer shows it: the mosaic's tiles (a TileSource) and what the overlays
// draw (track, GPS fixes, footprints, status), from a session on disk and/or fed live by
// the pipeline. The feed is thread-safe and never blocks on the renderer: the pipeline's
// thread pushes, the render thread applies everything pushed so far at the start of each
// frame (Drain), so neither waits for the other.
//
//   MapScene scene(LoadSession(dir));                       // `view SESSION`
//   SessionWatcher watcher(dir, &scene, {});                  // ...picks up new tiles
//   MapScene live(dir, level, epsg);                        // `live --view`: empty at first
//   session.AddTileListener([&](const TileEvent& e) { live.OnTile(e.tile, e.bgra); });
//   live.OnKeyframe(footprint, centre);  live.OnStatus(status);   // pipeline thread
//   live.Drain();  renderer.Draw(view, &loader, nullptr, BuildOverlays(view, live.content(), ...));
//
// Thread-safety: OnTile / OnKeyframe / OnStatus from any thread; everything else on the
// render thread.

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "render/overlay_geometry.h"
#include "render/session_data.h"
#include "render/tile_source.h"

namespace orthofuse {

class MapScene {
 public:
  // A session on disk (finished or still growing: later tiles can be fed with OnTile).
  explicit MapScene(const SessionData& session, const TileSource::Options& tiles = {});
  // An empty live session: tiles will come at `level`, in map CRS `epsg`.
  MapScene(const std::string& session_dir, int level, int epsg, const TileSource::Options& tiles = {});

  // Live feed, any thread. A tile (grid level, col, row) was written: its image (BGRA or
  // BGR; empty = re-read its file). Copies nothing but the Mat header here (Drain premultiplies a copy).
  void OnTile(const TileId& tile, const cv::Mat& bgra);
  // A tile was (re)written to the session folder: it is re-read from its file when next
  // drawn (the pipeline's TileEvent, or a SessionWatcher that saw its mtime change).
  void OnTileWritten(const TileId& tile) { OnTile(tile, cv::Mat()); }
  // A keyframe was blended: its footprint (map CRS metres) and camera centre. The same
  // footprint id again (a re-blend) replaces its footprint and track point.
  void OnKeyframe(const SessionFootprint& footprint, const TrackPoint& centre);
  // The pipeline's figures for the status line.
  void OnStatus(const SessionStatus& status);
  // The session's files were read again (SessionWatcher): its track, GPS fixes, footprints
  // and status replace the scene's; `epsg` is the map CRS they were projected into.
  void OnSessionFiles(const SessionData& files, int epsg);

  // Render thread: applies what the feed pushed since the last call; true when anything
  // changed.
  bool Drain();
  TileSource& source() { return *source_; }
  const OverlayContent& content() const { return content_; }
  OverlayContent& content() { return content_; }
  // Union of the tiles known so far, map metres; false when there is none yet.
  bool Bounds(TileBoundsM* bounds) const;
  // The latest camera centre; false when no keyframe yet.
  bool DronePosition(Eigen::Vector2d* xy_m) const;

 private:
  struct Pending {
    std::vector<std::pair<TileId, cv::Mat>> tiles;
    std::vector<std::pair<SessionFootprint, TrackPoint>> keyframes;
    bool has_status = false;
    SessionStatus status;
    bool has_files = false;
    SessionData files;
    int epsg = 0;
  };
  void Grow(const TileBoundsM& b);

  std::unique_ptr<TileSource> source_;
  OverlayContent content_;
  TileBoundsM bounds_;
  bool has_bounds_ = false;
  std::map<int64_t, size_t> track_index_;  // footprint id -> its point in content_.track (live feed)
  std::mutex mutex_;  // guards pending_
  Pending pending_;
};

}  // namespace orthofuse
