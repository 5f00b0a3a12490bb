#pragma once

// Unattended renders of a session through OSMesa (no display, no user): one image of any
// bounding box at any size, and the time-lapse of the mosaic growing over the flight.
//
//   SessionData session = LoadSession(dir);
//   MapScene scene(session);
//   OfflineRenderOptions o;  o.width_px = o.height_px = 4096;
//   cv::imwrite("map.png", RenderMapImage(&scene, o));
//   RenderTimelapse(&scene, "flight.mp4", TimelapseOptions());
//
// Thread-safety: each call makes, uses and destroys its own GL context on the calling thread.

#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "render/map_renderer.h"
#include "render/map_scene.h"

namespace orthofuse {

struct OfflineRenderOptions {
  int width_px = 0, height_px = 0;  // image size; 0: from the box at the mosaic's own GSD (longest side ≤ max_side_px)
  std::optional<TileBoundsM> bbox;  // map CRS metres; unset: the whole session
  int max_side_px = 4096;           // cap for sizes derived from the box, [16, 16384]
  OverlayFlags overlays;            // overlays drawn
  MapRenderer::Options renderer;    // background, tile budget
};

// The view RenderMapImage draws for these options (size rounded to whole pixels). Throws
// InputError when the scene has no tile, std::invalid_argument for bad sizes or box.
MapView OfflineView(MapScene* scene, const OfflineRenderOptions& options);

// The session drawn off screen: CV_8UC4 BGRA (alpha = coverage × background alpha), row 0
// at the north edge. Every tile in view is loaded first. Throws std::runtime_error when
// OSMesa cannot make a context.
cv::Mat RenderMapImage(MapScene* scene, const OfflineRenderOptions& options, RenderStats* stats = nullptr);

struct TimelapseOptions {
  int width_px = 1280, height_px = 720;  // video size (rounded down to even), >= 16
  double fps = 30;                       // frames per second of the video, > 0
  // One video frame per this many keyframes (in blend order); 0: chosen so that the flight
  // lasts duration_s.
  int keyframes_per_frame = 0;
  double duration_s = 20;                // length of the growing part (when keyframes_per_frame = 0), > 0
  double hold_s = 1.5;                   // the finished mosaic stays this long at the end, >= 0
  OverlayFlags overlays;                 // overlays (the track grows with the mosaic)
  std::string ffmpeg = "ffmpeg";         // the encoder program (H.264, yuv420p, MP4)
  MapRenderer::Options renderer;
};

struct TimelapseSummary {
  int frames = 0;            // video frames written
  int keyframes = 0;         // footprints revealed over the video
  int keyframes_per_frame = 0;
  bool from_footprints = true;  // false: no footprints.geojson, tiles revealed by nearest keyframe
  double seconds = 0;        // wall time
  std::string BriefReport() const;
};

// Writes the time-lapse: frame k shows the mosaic masked to the union of the footprints with
// blend order < k · N (so the map grows as it was blended), the track up to that keyframe,
// and the overlays; the whole session stays in view. Without footprints.geojson each base
// tile appears with the keyframe nearest to its centre (keyframes.csv order). Throws
// InputError when the scene has neither footprints nor keyframes, std::runtime_error when
// the encoder fails (its exit status).
TimelapseSummary RenderTimelapse(MapScene* scene, const std::string& out_path, const TimelapseOptions& options);

}  // namespace orthofuse
