#include "render/offline_render.h"

#include <glog/logging.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "core/base/input_error.h"
#include "render/gl_context.h"

namespace orthofuse {
namespace {

// A footprint ring with the blend order it appears at.
struct Reveal {
  int order = 0;
  double t_s = std::numeric_limits<double>::quiet_NaN();
  std::vector<Eigen::Vector2d> ring_m;
};

std::vector<Reveal> RevealOrder(MapScene* scene) {
  const OverlayContent& c = scene->content();
  std::vector<Reveal> out;
  for (const SessionFootprint& f : c.footprints) out.push_back({f.order, f.t_v_s, f.ring_m});
  if (!out.empty() || c.track.empty()) return out;
  // No footprints: each base tile appears with its nearest keyframe.
  const TileSource& source = scene->source();
  TileBoundsM b;
  if (!scene->Bounds(&b)) return out;
  const TileGrid& grid = source.grid();
  for (const TileId& t : grid.TilesCovering(source.base_level(), b.x_min_m, b.y_min_m, b.x_max_m, b.y_max_m)) {
    if (!source.Exists(t)) continue;
    const TileBoundsM r = grid.TileBounds(t);
    const Eigen::Vector2d centre(0.5 * (r.x_min_m + r.x_max_m), 0.5 * (r.y_min_m + r.y_max_m));
    int best = 0;
    for (size_t k = 1; k < c.track.size(); ++k) {
      if ((c.track[k].xy_m - centre).squaredNorm() < (c.track[best].xy_m - centre).squaredNorm()) best = static_cast<int>(k);
    }
    out.push_back({best, c.track[best].t_s,
                   {{r.x_min_m, r.y_min_m}, {r.x_max_m, r.y_min_m}, {r.x_max_m, r.y_max_m}, {r.x_min_m, r.y_max_m}}});
  }
  std::stable_sort(out.begin(), out.end(), [](const Reveal& a, const Reveal& x) { return a.order < x.order; });
  return out;
}

}  // namespace

MapView OfflineView(MapScene* scene, const OfflineRenderOptions& o) {
  TileBoundsM box;
  if (!scene->Bounds(&box)) throw InputError("session", "no mosaic tile to render");
  if (o.bbox) box = *o.bbox;
  if (!(box.x_max_m > box.x_min_m && box.y_max_m > box.y_min_m)) {
    throw std::invalid_argument("the bounding box is empty (need x_min < x_max, y_min < y_max)");
  }
  int w = o.width_px, h = o.height_px;
  if (w <= 0 || h <= 0) {
    const double gsd = scene->source().grid().GsdM(std::max(scene->source().base_level(), 0));
    double sx = (box.x_max_m - box.x_min_m) / gsd, sy = (box.y_max_m - box.y_min_m) / gsd;
    const double shrink = std::max(1.0, std::max(sx, sy) / std::clamp(o.max_side_px, 16, 16384));
    if (w <= 0 && h <= 0) {
      w = static_cast<int>(std::lround(sx / shrink)), h = static_cast<int>(std::lround(sy / shrink));
    } else if (w <= 0) {
      w = static_cast<int>(std::lround(h * sx / sy));
    } else {
      h = static_cast<int>(std::lround(w * sy / sx));
    }
  }
  if (w < 1 || h < 1 || w > 16384 || h > 16384) {
    throw std::invalid_argument("image size " + std::to_string(w) + "x" + std::to_string(h) + " is outside 1..16384");
  }
  return o.bbox ? MapView::Box(box, w, h) : MapView::Fit(box, w, h, 0.0);
}

cv::Mat RenderMapImage(MapScene* scene, const OfflineRenderOptions& options, RenderStats* stats) {
  using Clock = std::chrono::steady_clock;
  const auto ms = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  const Clock::time_point t0 = Clock::now();
  const MapView view = OfflineView(scene, options);
  std::unique_ptr<GlContext> ctx = MakeOffscreenContext(view.width_px, view.height_px);
  VLOG(1) << ctx->Describe();
  MapRenderer::Options ro = options.renderer;
  if (ro.texture_layers <= 0) ro.texture_layers = MapRenderer::TextureLayersFor(scene->source(), view, ro.lod_bias);
  MapRenderer renderer(ctx->gl(), &scene->source(), ro);
  const Clock::time_point t1 = Clock::now();
  const double px_scale = std::max(1.0, std::min(view.width_px, view.height_px) / 800.0);
  const OverlayGeometry overlays = BuildOverlays(view, scene->content(), options.overlays, px_scale);
  const RenderStats s = renderer.Draw(view, nullptr, nullptr, overlays);
  ctx->gl().Finish();
  const Clock::time_point t2 = Clock::now();
  if (stats != nullptr) *stats = s;
  cv::Mat image = ctx->ReadPixels();
  ctx->Present();
  VLOG(1) << "render " << view.width_px << "x" << view.height_px << ": context + programs " << ms(t0, t1)
          << " ms, tiles + draw " << ms(t1, t2) << " ms, read back " << ms(t2, Clock::now()) << " ms";
  return image;
}

std::string TimelapseSummary::BriefReport() const {
  char buf[200];
  std::snprintf(buf, sizeof(buf), "%d frames, %d keyframes (%d per frame, %s), %.1f s", frames, keyframes,
                keyframes_per_frame, from_footprints ? "footprints" : "tiles by nearest keyframe", seconds);
  return buf;
}

TimelapseSummary RenderTimelapse(MapScene* scene, const std::string& out_path, const TimelapseOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  TimelapseSummary summary;
  summary.from_footprints = !scene->content().footprints.empty();
  const std::vector<Reveal> reveal = RevealOrder(scene);
  if (reveal.empty()) throw InputError(out_path, "the session has no footprints.geojson and no keyframes.csv to grow the mosaic from");
  if (!(o.fps > 0) || !(o.duration_s > 0) || o.hold_s < 0) throw std::invalid_argument("timelapse: fps, duration_s must be > 0, hold_s >= 0");
  const int w = std::max(16, o.width_px) & ~1, h = std::max(16, o.height_px) & ~1;
  // Without footprints the last keyframes may reveal no tile of their own: they still count.
  const int orders = std::max(reveal.back().order + 1,
                              summary.from_footprints ? 0 : static_cast<int>(scene->content().track.size()));
  const int per_frame = o.keyframes_per_frame > 0 ? o.keyframes_per_frame
                                                  : std::max(1, static_cast<int>(std::ceil(orders / (o.duration_s * o.fps))));
  OfflineRenderOptions view_options;
  view_options.width_px = w, view_options.height_px = h;
  const MapView view = OfflineView(scene, view_options);
  std::unique_ptr<GlContext> ctx = MakeOffscreenContext(w, h);
  MapRenderer::Options ro = o.renderer;
  if (ro.texture_layers <= 0) ro.texture_layers = MapRenderer::TextureLayersFor(scene->source(), view, ro.lod_bias);
  MapRenderer renderer(ctx->gl(), &scene->source(), ro);

  const std::string command = o.ffmpeg + " -y -loglevel error -f rawvideo -pix_fmt bgra -s " + std::to_string(w) + "x" +
                              std::to_string(h) + " -r " + std::to_string(o.fps) +
                              " -i - -c:v libx264 -preset veryfast -crf 23 -pix_fmt yuv420p -movflags +faststart '" +
                              out_path + "'";
  // An encoder that dies (missing, bad path, disk full) closes the pipe: the next write must
  // fail with EPIPE rather than kill the process with SIGPIPE. Restored before returning.
  struct sigaction ignore = {}, previous = {};
  ignore.sa_handler = SIG_IGN;
  sigaction(SIGPIPE, &ignore, &previous);
  struct RestoreSigpipe {
    struct sigaction* previous;
    ~RestoreSigpipe() { sigaction(SIGPIPE, previous, nullptr); }
  } restore{&previous};
  FILE* pipe = popen(command.c_str(), "w");
  if (pipe == nullptr) throw std::runtime_error("cannot start the encoder: " + command);
  const OverlayContent all = scene->content();
  const int steps = (orders + per_frame - 1) / per_frame;
  const int hold = static_cast<int>(std::lround(o.hold_s * o.fps));
  const double px_scale = std::max(1.0, std::min(w, h) / 800.0);
  std::vector<std::vector<Eigen::Vector2d>> mask;
  size_t next = 0;
  bool write_ok = true;
  try {
    for (int k = 1; k <= steps + hold && write_ok; ++k) {
      const int limit = std::min(k, steps) * per_frame;  // orders < limit are shown
      while (next < reveal.size() && reveal[next].order < limit) mask.push_back(reveal[next++].ring_m);
      OverlayContent c = all;
      const double t_now = next > 0 ? reveal[next - 1].t_s : std::numeric_limits<double>::quiet_NaN();
      c.footprints.clear();
      for (const SessionFootprint& f : all.footprints) if (f.order < limit) c.footprints.push_back(f);
      c.track.clear();
      for (size_t i = 0; i < all.track.size(); ++i) {
        // Up to the last keyframe revealed; the whole track once the map is finished.
        const bool by_index = k > steps || !std::isfinite(t_now);
        const bool shown = by_index ? static_cast<int>(i * orders / all.track.size()) < limit
                                    : all.track[i].t_s <= t_now + 1e-6;
        if (shown) c.track.push_back(all.track[i]);
      }
      if (k <= steps) c.gps.clear();  // the GPS fixes appear with the finished map
      c.status.keyframes = std::min(limit, orders);
      renderer.Draw(view, nullptr, &mask, BuildOverlays(view, c, o.overlays, px_scale));
      const cv::Mat frame = ctx->ReadPixels();
      write_ok = std::fwrite(frame.data, 1, frame.total() * 4, pipe) == frame.total() * 4;
      ++summary.frames;
    }
  } catch (...) {
    pclose(pipe);  // the encoder is not left running
    throw;
  }
  const int status = pclose(pipe);
  if (!write_ok || status != 0) {
    throw std::runtime_error("the encoder failed (exit status " + std::to_string(status) + "): " + command);
  }
  summary.keyframes = orders;
  summary.keyframes_per_frame = per_frame;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace orthofuse
