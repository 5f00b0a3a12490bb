// `orthofuse render` and `orthofuse view`: the map renderer's two back ends from the CLI.
#include "app/render_command.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"
#include "render/map_scene.h"
#include "render/map_window.h"
#include "render/offline_render.h"
#include "render/session_data.h"
#include "render/session_watcher.h"

namespace orthofuse {
namespace {

std::vector<double> Numbers(const std::string& text, size_t count, const std::string& what) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string cell;
  while (std::getline(ss, cell, ',')) {
    try {
      size_t used = 0;
      out.push_back(std::stod(cell, &used));
      if (used != cell.size()) throw std::invalid_argument(cell);
    } catch (const std::exception&) {
      throw std::invalid_argument(what + ": '" + cell + "' is not a number");
    }
  }
  if (out.size() != count) throw std::invalid_argument(what + ": expected " + std::to_string(count) + " numbers, got '" + text + "'");
  return out;
}

void ParseSize(const std::string& text, int* w, int* h, const std::string& what) {
  if (std::sscanf(text.c_str(), "%dx%d", w, h) != 2 || *w < 16 || *h < 16 || *w > 16384 || *h > 16384) {
    throw std::invalid_argument(what + ": expected WxH with sides in 16..16384, got '" + text + "'");
  }
}

// The box of --bbox or --bbox-wgs84 in the session's map CRS (the latter: the projected
// corners' bounding box).
std::optional<TileBoundsM> ParseBox(const RenderArgs& args, int epsg) {
  if (!args.bbox.empty()) {
    const auto v = Numbers(args.bbox, 4, "--bbox");
    return TileBoundsM{v[0], v[1], v[2], v[3]};
  }
  if (args.bbox_wgs84.empty()) return std::nullopt;
  const auto v = Numbers(args.bbox_wgs84, 4, "--bbox-wgs84");
  const auto map = MapProjectionFromEpsg(epsg);
  TileBoundsM b{1e300, 1e300, -1e300, -1e300};
  for (double lon : {v[0], v[2]}) {
    for (double lat : {v[1], v[3]}) {
      const Eigen::Vector2d p = map->Forward(lat, lon);
      b.x_min_m = std::min(b.x_min_m, p.x()), b.x_max_m = std::max(b.x_max_m, p.x());
      b.y_min_m = std::min(b.y_min_m, p.y()), b.y_max_m = std::max(b.y_max_m, p.y());
    }
  }
  return b;
}

cv::Scalar ParseBackground(const std::string& text) {
  const auto v = Numbers(text, 4, "--background");
  for (double c : v) {
    if (c < 0 || c > 255) throw std::invalid_argument("--background: values must be in 0..255");
  }
  // Premultiplied, as the renderer blends.
  return cv::Scalar(v[0] * v[3] / 255, v[1] * v[3] / 255, v[2] * v[3] / 255, v[3]);
}

void WritePng(const std::string& path, const cv::Mat& bgra, bool opaque) {
  cv::Mat out = bgra;
  if (opaque) cv::cvtColor(bgra, out, cv::COLOR_BGRA2BGR);
  if (!cv::imwrite(path, out)) throw InputError(path, "cannot write the PNG");
}

}  // namespace

static int RunRenderUnguarded(const RenderArgs& args) {
  if (args.out.empty() && args.timelapse.empty()) throw std::invalid_argument("render: give --out PNG and/or --timelapse MP4");
  const SessionData session = LoadSession(args.session_dir);
  MapScene scene(session);
  OfflineRenderOptions o;
  o.overlays = OverlayFlags::Parse(args.overlays);
  o.renderer.background_bgra = ParseBackground(args.background);
  o.bbox = ParseBox(args, session.epsg);
  if (!args.size.empty()) ParseSize(args.size, &o.width_px, &o.height_px, "--size");
  if (!args.out.empty()) {
    RenderStats stats;
    const cv::Mat image = RenderMapImage(&scene, o, &stats);
    const auto t0 = std::chrono::steady_clock::now();
    WritePng(args.out, image, o.renderer.background_bgra[3] >= 255);
    VLOG(1) << "PNG written in " << std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()
            << " ms";
    std::cout << "render: " << args.out << " (" << image.cols << "x" << image.rows << ", level " << stats.level << ", "
              << stats.tiles_exact << " tiles)\n";
  }
  if (!args.timelapse.empty()) {
    TimelapseOptions t;
    ParseSize(args.timelapse_size, &t.width_px, &t.height_px, "--timelapse-size");
    t.keyframes_per_frame = args.keyframes_per_frame;
    t.duration_s = args.duration_s;
    t.fps = args.fps;
    t.overlays = o.overlays;
    t.renderer = o.renderer;
    const TimelapseSummary s = RenderTimelapse(&scene, args.timelapse, t);
    std::cout << "timelapse: " << args.timelapse << " (" << s.BriefReport() << ")\n";
  }
  return 0;
}

static int RunViewUnguarded(const ViewArgs& args) {
  // A run may be writing the folder now (even before its first tile): the watcher keeps the
  // window current with it.
  int level = -1;
  ScanTiles(args.session_dir, -1, &level);
  std::unique_ptr<MapScene> scene = level >= 0 ? std::make_unique<MapScene>(LoadSession(args.session_dir))
                                               : std::make_unique<MapScene>(args.session_dir, -1, 0);
  if (level < 0) std::cout << "view: " << args.session_dir << " has no tile yet; waiting for the run\n";
  SessionWatcher watcher(args.session_dir, scene.get(), SessionWatcher::Options(), /*seen_now=*/level >= 0);
  MapWindowOptions o;
  ParseSize(args.size, &o.width_px, &o.height_px, "--size");
  o.overlays = OverlayFlags::Parse(args.overlays);
  o.frames = args.frames;
  o.screenshot_path = args.screenshot;
  o.follow = args.follow;
  o.renderer.lod_bias = args.lod_bias;
  if (!args.screenshot.empty() && args.frames <= 0) o.frames = 30;
  const MapWindowSummary s = RunMapWindow(scene.get(), o);
  std::cout << "view: " << s.BriefReport() << (s.screenshot.empty() ? "" : ", screenshot " + s.screenshot) << "\n";
  return 0;
}

// A bad argument is bad input: one line, exit status 2 (the CLI's InputError path).
int RunRender(const RenderArgs& args) {
  try {
    return RunRenderUnguarded(args);
  } catch (const std::invalid_argument& e) {
    throw InputError("render", e.what());
  }
}

int RunView(const ViewArgs& args) {
  try {
    return RunViewUnguarded(args);
  } catch (const std::invalid_argument& e) {
    throw InputError("view", e.what());
  }
}

}  // namespace orthofuse
