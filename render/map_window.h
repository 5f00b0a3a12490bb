#pragma once

// The ground station's map window: a GLFW window drawing a MapScene through MapRenderer at
// the window's own pace (the render loop never waits for the pipeline or for tile files:
// a TileLoader thread reads them, coarser tiles stand in meanwhile). Mouse drag pans, the
// wheel zooms about the cursor, F follows the drone, R fits the session, S saves a
// screenshot (PNG of the window, through the renderer), Q / Escape closes.
//
//   MapScene scene(LoadSession(dir));
//   MapWindowSummary s = RunMapWindow(&scene, MapWindowOptions());
//
// Thread-safety: call from the main thread (GLFW's rule); the scene's feed may be pushed
// from other threads meanwhile.

#include <cstdint>
#include <string>

#include "render/map_renderer.h"
#include "render/map_scene.h"
#include "render/overlay_geometry.h"

namespace orthofuse {

struct WindowInput;

// The window's view after the user's input: drag pans (the map follows the cursor), the
// wheel zooms by 1.25× a step about the cursor, F follows the drone (its last keyframe at
// the centre, the wheel still zooms), R fits the session (and keeps fitting as it grows).
// Dragging leaves either mode. Pure logic, no GL: thread-compatible.
class MapViewControl {
 public:
  enum class Mode { kFit, kFollow, kFree };
  explicit MapViewControl(Mode mode = Mode::kFit) : mode_(mode) {}
  // One frame's input, for a framebuffer of w × h pixels.
  void Apply(const WindowInput& input, MapScene* scene, int w, int h);
  const MapView& view() const { return view_; }
  Mode mode() const { return mode_; }

 private:
  Mode mode_;
  MapView view_;
  bool has_view_ = false;
};

struct MapWindowOptions {
  int width_px = 1280, height_px = 800;  // window size, screen coordinates, >= 64
  OverlayFlags overlays;                 // overlays drawn
  bool follow = false;                   // start following the drone (else fit the session)
  // Automation (tests, docs, benchmarks): once every tile in view is drawn at its own level
  // (nothing missing or stood in for), draw `frames` frames more, save the window to
  // screenshot_path and close (after 300 s at most). 0 = run until the user closes it.
  int frames = 0;
  std::string screenshot_path;
  std::string screenshot_dir = ".";       // where S saves orthofuse-<n>.png
  MapRenderer::Options renderer;         // tile budget, background
};

struct MapWindowSummary {
  int64_t frames = 0;        // frames drawn
  double mean_fps = 0;       // frames / wall time (tile loading included)
  double settled_after_s = -1;  // when every tile in view was first drawn (-1: never)
  int64_t settled_frames = 0;   // frames from then on
  double settled_fps = 0;       // their rate
  double p95_frame_ms = 0;   // 95th percentile of their frame time (input + draw + present)
  int max_tiles_visible = 0; // most tiles of the drawn level in one frame
  std::string screenshot;    // path saved last ("" = none)
  std::string BriefReport() const;
};

// Opens the window and runs until it is closed (or the automation ends). Throws
// std::runtime_error when no window can be opened (no display).
MapWindowSummary RunMapWindow(MapScene* scene, const MapWindowOptions& options);

}  // namespace orthofuse
