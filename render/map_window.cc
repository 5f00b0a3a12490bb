#include "render/map_window.h"

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <vector>

#include "render/glfw_window.h"
#include "render/tile_loader.h"

namespace orthofuse {
namespace {

using Clock = std::chrono::steady_clock;

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}

}  // namespace

void MapViewControl::Apply(const WindowInput& in, MapScene* scene, int w, int h) {
  for (char key : in.keys) {
    if (key == 'F') mode_ = Mode::kFollow;
    if (key == 'R') mode_ = Mode::kFit;
  }
  TileBoundsM bounds;
  const bool have = scene->Bounds(&bounds);
  if (!has_view_ && have) {
    view_ = MapView::Fit(bounds, w, h);
    has_view_ = true;
  }
  view_.width_px = w, view_.height_px = h;
  if (in.drag_dx_px != 0 || in.drag_dy_px != 0) {  // the map moves with the cursor
    mode_ = Mode::kFree;
    view_.centre_x_m -= in.drag_dx_px * view_.m_per_px;
    view_.centre_y_m += in.drag_dy_px * view_.m_per_px;
  }
  if (in.scroll != 0) {  // the map point under the cursor stays there (following: the drone stays centred)
    if (mode_ == Mode::kFit) mode_ = Mode::kFree;
    const Eigen::Vector2d cursor(in.cursor_x_px, in.cursor_y_px);
    const Eigen::Vector2d anchor = view_.ToMap(cursor);
    view_.m_per_px = std::clamp(view_.m_per_px * std::pow(1.25, -in.scroll), 1e-3, 1e5);
    const Eigen::Vector2d moved = view_.ToMap(cursor);
    if (mode_ != Mode::kFollow) {
      view_.centre_x_m += anchor.x() - moved.x();
      view_.centre_y_m += anchor.y() - moved.y();
    }
  }
  Eigen::Vector2d drone;
  if (mode_ == Mode::kFit && have) view_ = MapView::Fit(bounds, w, h);
  if (mode_ == Mode::kFollow && scene->DronePosition(&drone)) view_.centre_x_m = drone.x(), view_.centre_y_m = drone.y();
}

std::string MapWindowSummary::BriefReport() const {
  char buf[256];
  std::snprintf(buf, sizeof(buf),
                "%lld frames, %.1f fps mean; every tile drawn after %.1f s, then %lld frames at %.1f fps, p95 frame "
                "%.1f ms; up to %d tiles on screen",
                static_cast<long long>(frames), mean_fps, settled_after_s, static_cast<long long>(settled_frames),
                settled_fps, p95_frame_ms, max_tiles_visible);
  return buf;
}

MapWindowSummary RunMapWindow(MapScene* scene, const MapWindowOptions& options) {
  GlfwWindow window("orthofuse", std::max(64, options.width_px), std::max(64, options.height_px));
  LOG(INFO) << window.Describe();
  MapRenderer::Options ro = options.renderer;
  if (ro.texture_layers <= 0) {
    int screen_w = 0, screen_h = 0;
    window.ScreenSize(&screen_w, &screen_h);
    ro.texture_layers = MapRenderer::TextureLayersForWindow(std::max(screen_w, window.width()),
                                                           std::max(screen_h, window.height()), ro.lod_bias);
  }
  MapRenderer renderer(window.gl(), &scene->source(), ro);
  TileLoader loader(&scene->source());
  MapViewControl control(options.follow ? MapViewControl::Mode::kFollow : MapViewControl::Mode::kFit);
  MapWindowSummary summary;
  std::vector<double> frame_ms;
  std::deque<Clock::time_point> recent;  // frame ends of the last second, for the fps shown
  Clock::time_point shown_at;            // when the status line's figures were last set
  double shown_m_per_px = 0;
  const Clock::time_point start = Clock::now();
  int screenshots = 0;
  int64_t settled_from = -1;     // first frame with every tile drawn at its own level
  Clock::time_point settled_at;
  WindowInput input;
  while (window.Poll(&input)) {
    const Clock::time_point t0 = Clock::now();
    scene->Drain();
    control.Apply(input, scene, window.width(), window.height());
    OverlayContent& content = scene->content();
    // The figures of the status line change twice a second at most: the text layer is
    // re-drawn and re-uploaded only when its text changes.
    if (t0 - shown_at > std::chrono::milliseconds(500) || control.view().m_per_px != shown_m_per_px) {
      char extra[96];
      std::snprintf(extra, sizeof(extra), "view %zu fps, %.3g m/px", recent.size(), control.view().m_per_px);
      content.status_extra = extra;
      shown_at = t0;
      shown_m_per_px = control.view().m_per_px;
    }
    const double px_scale = std::max(1.0, window.height() / 800.0);
    const RenderStats stats = renderer.Draw(control.view(), &loader, nullptr,
                                            BuildOverlays(control.view(), content, options.overlays, px_scale));
    summary.max_tiles_visible = std::max(summary.max_tiles_visible, stats.tiles_visible);
    ++summary.frames;
    const bool settled = stats.missing == 0 && stats.placeholders == 0 && loader.Pending() == 0;
    if (settled && settled_from < 0) settled_from = summary.frames - 1, settled_at = t0;
    const int64_t settled_frames = settled_from < 0 ? 0 : summary.frames - settled_from;
    const bool automated_end = options.frames > 0 &&
                               (settled_frames >= options.frames || Clock::now() - start > std::chrono::seconds(300));
    std::string shot;
    if (std::count(input.keys.begin(), input.keys.end(), 'S') > 0) {
      shot = options.screenshot_dir + "/orthofuse-" + std::to_string(++screenshots) + ".png";
    }
    if (automated_end && !options.screenshot_path.empty()) shot = options.screenshot_path;
    if (!shot.empty()) {
      cv::Mat bgr;  // the window's alpha channel means nothing on screen
      cv::cvtColor(window.ReadPixels(), bgr, cv::COLOR_BGRA2BGR);
      if (cv::imwrite(shot, bgr)) summary.screenshot = shot;
      LOG(INFO) << "screenshot " << shot;
    }
    window.Present();
    const Clock::time_point t1 = Clock::now();
    if (settled_from >= 0) frame_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    recent.push_back(t1);
    while (!recent.empty() && t1 - recent.front() > std::chrono::seconds(1)) recent.pop_front();
    if (automated_end) break;
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - start).count();
  summary.mean_fps = wall_s > 0 ? summary.frames / wall_s : 0;
  const double settled_s = std::chrono::duration<double>(Clock::now() - settled_at).count();
  summary.settled_frames = settled_from < 0 ? 0 : summary.frames - settled_from;
  summary.settled_fps = settled_from >= 0 && settled_s > 0 ? summary.settled_frames / settled_s : 0;
  summary.settled_after_s = settled_from < 0 ? -1 : std::chrono::duration<double>(settled_at - start).count();
  summary.p95_frame_ms = Percentile(frame_ms, 0.95);
  return summary;
}

}  // namespace orthofuse
