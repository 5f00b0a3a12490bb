#pragma once

// The map's overlays as plain geometry in screen pixels, built on the CPU for one view and
// drawn by MapRenderer: coloured triangles (lines are thin quads, so widths work in a core
// profile) and text labels (drawn with OpenCV's Hershey fonts into a texture). Overlays:
// the flight track (keyframe centres), the GPS fixes, recent keyframe footprints and the
// current one, a coordinate grid with labels (UTM metres and a lat/lon graticule), a scale
// bar (ground metres, the UTM scale factor applied), a north arrow (true north, rotated by
// the meridian convergence) and a status line.
// Pure functions of their inputs: thread-safe.

#include <Eigen/Core>

#include <string>
#include <vector>

#include "render/map_view.h"
#include "render/session_data.h"

namespace orthofuse {

// Which overlays to draw.
struct OverlayFlags {
  bool track = true;        // keyframe track
  bool gps = true;          // GPS fixes
  bool footprints = true;   // current + recent keyframe footprints
  bool grid = true;         // UTM grid + lat/lon graticule with labels
  bool scale_bar = true;
  bool north_arrow = true;
  bool status = true;       // status line

  static OverlayFlags None();
  // "all", "none" or a comma list of track,gps,footprints,grid,scale,north,status. Throws
  // std::invalid_argument naming an unknown word.
  static OverlayFlags Parse(const std::string& list);
  bool any() const { return track || gps || footprints || grid || scale_bar || north_arrow || status; }
};

// What the overlays show (the scene's current state).
struct OverlayContent {
  int epsg = 0;                               // map CRS (UTM/UPS for the graticule and scale)
  std::vector<TrackPoint> track;              // keyframe centres, in order
  std::vector<TrackPoint> gps;                // GPS fixes
  std::vector<SessionFootprint> footprints;   // blended footprints, in blend order
  int recent_footprints = 12;                 // how many of the latest to outline (the last is "current")
  SessionStatus status;
  std::string status_extra;                   // appended to the status line (e.g. render fps)
};

struct OverlayVertex {
  float x_px, y_px;     // screen pixels (y down)
  float r, g, b, a;     // premultiplied colour, [0, 1]
};

struct TextLabel {
  std::string text;          // ASCII (Hershey fonts)
  Eigen::Vector2d origin_px; // left end of the baseline, screen pixels
  double scale = 0.5;        // cv::putText font scale
  int thickness = 1;
  Eigen::Vector3d bgr{255, 255, 255};
};

struct OverlayGeometry {
  std::vector<OverlayVertex> triangles;  // 3 vertices per triangle
  std::vector<TextLabel> labels;
};

// The overlays of `view`; `px_scale` scales widths and fonts (1 for an 800-px-high window).
OverlayGeometry BuildOverlays(const MapView& view, const OverlayContent& content, const OverlayFlags& flags,
                              double px_scale);

// The status line's text: "frames 406 (0 dropped) | keyframes 406 | 11.4 fps | t_vg 1.5001
// +/- 0.0021 s (published) | 812 MB", fields the session lacks left out.
std::string StatusText(const SessionStatus& status);

// 1, 2 or 5 times a power of ten, the smallest such ≥ value (value > 0).
double NiceStep(double value);

}  // namespace orthofuse
