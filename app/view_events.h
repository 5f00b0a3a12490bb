#pragma once

// The adapter a live front end (a window next to `run`, a `live --view`) subscribes to the
// mapping pipeline to keep a MapScene current. It lives in app/, beside the executable: it
// is the one place that knows both app/pipeline's events and render's MapScene, so render
// depends on nothing of app/ and app/pipeline on nothing of render.
//
//   MapScene scene(session_dir, level, epsg);           // empty, tiles come live
//   ViewEventForwarder forward(&scene);
//   pipeline.AddListener([&](const PipelineEvent& e) { forward(e); });
//   ... render thread: scene.Drain(); renderer.Draw(...);
//
// What it forwards:
//   TileEvent                    -> MapScene::OnTileWritten (the tile is re-read from its file)
//   FootprintEvent               -> MapScene::OnKeyframe (ENU corners and camera centre
//                                   projected into the scene's map CRS)
//   ProgressEvent, GeoreferenceEvent, TrackingEvent
//                                -> MapScene::OnStatus (frames, keyframes, fps, t_vg, state)
//   MosaicStartedEvent: the ENU origin and EPSG the footprints are projected with. Footprints
//   that come before it (none from MappingPipeline, which starts the mosaic first) wait for it.
//
// Thread-safety: called by the pipeline one event at a time (its listener contract); cheap,
// never blocks on the renderer (MapScene's feed only queues).

#include <memory>
#include <vector>

#include "app/pipeline/events.h"
#include "core/geometry/geodesy.h"
#include "render/map_scene.h"

namespace orthofuse {

class ViewEventForwarder {
 public:
  explicit ViewEventForwarder(MapScene* scene);
  void operator()(const PipelineEvent& event);

  // The status the scene was last sent (for tests and a console line).
  const SessionStatus& status() const { return status_; }
  // Footprints dropped: their corners could not be projected (EPSG unknown to the
  // projection, a point out of its range).
  int64_t footprints_dropped() const { return footprints_dropped_; }

 private:
  void Keyframe(const FootprintEvent& e);

  MapScene* scene_;
  SessionStatus status_;
  std::unique_ptr<LocalEnu> enu_;
  std::unique_ptr<MapProjection> map_;
  std::vector<FootprintEvent> waiting_;  // footprints before the mosaic's origin is known
  int64_t footprints_dropped_ = 0;
};

}  // namespace orthofuse
