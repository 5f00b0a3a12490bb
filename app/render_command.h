#pragma once

#include <string>

namespace orthofuse {

// `orthofuse render SESSION --out map.png [--size WxH] [--bbox x0,y0,x1,y1 | --bbox-wgs84
// lon0,lat0,lon1,lat1] [--overlays LIST]` and `--timelapse flight.mp4`: the session drawn
// off screen through OSMesa (no display needed). Prints what it wrote; returns the exit
// code. Throws InputError for a folder that is not a session, std::invalid_argument for bad
// arguments (named).
struct RenderArgs {
  std::string session_dir;
  std::string out;               // PNG path ("" = none; then --timelapse is needed)
  std::string size;              // "WxH"; "" = the box at the mosaic's GSD (longest side ≤ 4096)
  std::string bbox;              // "x_min,y_min,x_max,y_max", map CRS metres ("" = the session)
  std::string bbox_wgs84;        // "lon_min,lat_min,lon_max,lat_max", degrees
  std::string overlays = "all";  // all, none, or a list: track,gps,footprints,grid,scale,north,status
  std::string background = "40,40,40,255";  // B,G,R,A (A < 255: a transparent PNG)
  std::string timelapse;         // MP4 path ("" = none)
  std::string timelapse_size = "1280x720";
  int keyframes_per_frame = 0;   // 0 = from --duration
  double duration_s = 20;        // growing part of the time-lapse, seconds
  double fps = 30;
};
int RunRender(const RenderArgs& args);

// `orthofuse view SESSION`: the session in a window (GLFW; needs a display). Drag pans, the
// wheel zooms, F follows the drone, R fits the session, S saves a screenshot, Q closes.
// --frames N --screenshot out.png: save after N frames (once every tile is drawn) and exit.
struct ViewArgs {
  std::string session_dir;
  std::string size = "1280x800";
  std::string overlays = "all";
  std::string screenshot;  // automation: PNG written after `frames` frames
  int frames = 0;          // 0 = until the window is closed
  bool follow = false;     // start following the drone
  int lod_bias = 0;        // tile level offset, [-8, 8] (< 0: finer tiles, more of them; benchmarks)
};
int RunView(const ViewArgs& args);

}  // namespace orthofuse
