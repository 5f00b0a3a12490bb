#include "render/map_renderer.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "render/gl_programs.h"

#include <glog/logging.h>

namespace orthofuse {
namespace {

// The tiles of `level` meeting the view. The box is shrunk by a thousandth of a pixel: a
// view whose edge lies on a tile edge (up to rounding) does not take in the next tile.
std::vector<TileId> VisibleTiles(const TileGrid& grid, int level, const MapView& view) {
  const double e = 1e-3 * view.m_per_px;
  return grid.TilesCovering(level, view.x_min_m() + e, view.y_min_m() + e, view.x_max_m() - e, view.y_max_m() - e);
}

}  // namespace

bool MapRenderer::Options::Check(std::string* reason) const {
  if (max_uploads_per_frame < 1) return *reason = "max_uploads_per_frame must be >= 1", false;
  if (lod_bias < -8 || lod_bias > 8) return *reason = "lod_bias must be in [-8, 8]", false;
  return true;
}

struct MapRenderer::Programs {
  explicit Programs(const GlFunctions& gl) : tiles(gl), colour(gl), text(gl) {}
  TileProgram tiles;
  ColourProgram colour;
  TextProgram text;
};

MapRenderer::MapRenderer(const GlFunctions& gl, TileSource* source, const Options& options)
    : gl_(gl), source_(source), options_(options) {
  std::string reason;
  if (!options.Check(&reason)) throw std::invalid_argument("MapRenderer: " + reason);
  const auto t0 = std::chrono::steady_clock::now();
  const size_t tile_bytes = size_t{4} * source->grid().tile_px() * source->grid().tile_px();
  const size_t budget = options.texture_layers > 0
                            ? std::min(options.texture_budget_bytes, std::max<size_t>(16, options.texture_layers) * tile_bytes)
                            : options.texture_budget_bytes;
  cache_ = std::make_unique<TileTextureCache>(gl_, budget, source->grid().tile_px());
  const auto t1 = std::chrono::steady_clock::now();
  programs_ = std::make_unique<Programs>(gl_);
  const auto t2 = std::chrono::steady_clock::now();
  VLOG(1) << "MapRenderer: " << cache_->capacity() << " texture layers in "
          << std::chrono::duration<double, std::milli>(t1 - t0).count() << " ms, programs in "
          << std::chrono::duration<double, std::milli>(t2 - t1).count() << " ms";
}

MapRenderer::~MapRenderer() = default;

int MapRenderer::LevelFor(const MapView& view) const { return LevelFor(*source_, view, options_.lod_bias); }

int MapRenderer::LevelFor(const TileSource& source, const MapView& view, int lod_bias) {
  const TileGrid& grid = source.grid();
  const int base = std::max(source.base_level(), 0);
  int level = base;
  while (level < grid.options().max_level && grid.GsdM(level + 1) <= view.m_per_px * (1 + 1e-9)) ++level;
  return std::clamp(level + lod_bias, base, grid.options().max_level);
}

int MapRenderer::TextureLayersFor(const TileSource& source, const MapView& view, int lod_bias) {
  int n = 0;
  for (const TileId& t : VisibleTiles(source.grid(), LevelFor(source, view, lod_bias), view)) n += source.Exists(t) ? 1 : 0;
  return std::max(n, 16);
}

int MapRenderer::TextureLayersForWindow(int max_w_px, int max_h_px, int lod_bias) {
  const double side_px = 128.0 * std::pow(2.0, lod_bias);
  const double across = std::ceil(max_w_px / side_px) + 1, down = std::ceil(max_h_px / side_px) + 1;
  return static_cast<int>(std::min(2.0 * across * down + 16, 65536.0));
}

MapRenderer::Instance MapRenderer::MakeInstance(const TileId& tile, const TileBoundsM& r, const MapView& view,
                                                int layer) const {
  (void)tile;
  Instance inst;
  inst.rect[0] = static_cast<float>(r.x_min_m - view.centre_x_m);
  inst.rect[1] = static_cast<float>(r.y_min_m - view.centre_y_m);
  inst.rect[2] = static_cast<float>(r.x_max_m - view.centre_x_m);
  inst.rect[3] = static_cast<float>(r.y_max_m - view.centre_y_m);
  inst.uv[0] = 0, inst.uv[1] = 0, inst.uv[2] = 1, inst.uv[3] = 1;
  inst.layer = static_cast<float>(layer);
  return inst;
}

// The nearest resident coarser tile, its part under `tile` as the UV rectangle.
bool MapRenderer::PlaceholderFor(const TileId& tile, const MapView& view, Instance* inst) {
  const TileGrid& grid = source_->grid();
  const TileBoundsM r = grid.TileBounds(tile);
  for (int up = 1; up <= 8 && tile.level + up <= grid.options().max_level; ++up) {
    const TileBoundsM c = grid.TileBounds(tile);
    const double cx = 0.5 * (c.x_min_m + c.x_max_m), cy = 0.5 * (c.y_min_m + c.y_max_m);
    const TileId a = grid.TileOf(tile.level + up, cx, cy);
    const int layer = cache_->FindAny(a);
    if (layer < 0) continue;
    const TileBoundsM ab = grid.TileBounds(a);
    const double s = ab.x_max_m - ab.x_min_m;
    *inst = MakeInstance(tile, r, view, layer);
    inst->uv[0] = static_cast<float>((r.x_min_m - ab.x_min_m) / s);
    inst->uv[2] = static_cast<float>((r.x_max_m - ab.x_min_m) / s);
    inst->uv[1] = static_cast<float>((ab.y_max_m - r.y_max_m) / s);
    inst->uv[3] = static_cast<float>((ab.y_max_m - r.y_min_m) / s);
    return true;
  }
  return false;
}

RenderStats MapRenderer::CollectTiles(const MapView& view, int level, TileLoader* loader,
                                      std::vector<Instance>* out) {
  RenderStats stats;
  stats.level = level;
  const TileGrid& grid = source_->grid();
  std::vector<TileId> tiles = VisibleTiles(grid, level, view);
  const Eigen::Vector2d centre(view.centre_x_m, view.centre_y_m);
  auto distance = [&](const TileId& t) {
    const TileBoundsM b = grid.TileBounds(t);
    return (Eigen::Vector2d(0.5 * (b.x_min_m + b.x_max_m), 0.5 * (b.y_min_m + b.y_max_m)) - centre).squaredNorm();
  };
  std::sort(tiles.begin(), tiles.end(), [&](const TileId& a, const TileId& b) { return distance(a) < distance(b); });
  std::vector<TileId> wanted;
  for (const TileId& t : tiles) {
    if (!source_->Exists(t)) continue;
    ++stats.tiles_visible;
    int layer = cache_->Find(t, source_->Version(t));
    if (layer >= 0) {
      out->push_back(MakeInstance(t, grid.TileBounds(t), view, layer));
      ++stats.tiles_exact;
      continue;
    }
    wanted.push_back(t);
    Instance inst;
    layer = cache_->FindAny(t);
    if (layer >= 0) {
      out->push_back(MakeInstance(t, grid.TileBounds(t), view, layer));
      ++stats.placeholders;
    } else if (PlaceholderFor(t, view, &inst)) {
      out->push_back(inst);
      ++stats.placeholders;
    } else {
      ++stats.missing;
    }
  }
  if (loader != nullptr) loader->Want(wanted);
  return stats;
}

RenderStats MapRenderer::Draw(const MapView& view, TileLoader* loader,
                              const std::vector<std::vector<Eigen::Vector2d>>* mask, const OverlayGeometry& overlays) {
  const cv::Scalar& bg = options_.background_bgra;
  gl_.Viewport(0, 0, view.width_px, view.height_px);
  gl_.ClearColor(bg[2] / 255.0f, bg[1] / 255.0f, bg[0] / 255.0f, bg[3] / 255.0f);
  gl_.ClearStencil(0);
  gl_.Clear(GL_COLOR_BUFFER_BIT | GL_STENCIL_BUFFER_BIT);
  gl_.Enable(GL_BLEND);
  gl_.BlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
  if (mask != nullptr) DrawMask(view, *mask);
  cache_->BeginFrame();
  const int level = LevelFor(view);
  RenderStats stats;
  std::vector<Instance> instances;
  if (loader != nullptr) {
    int uploads = 0;
    for (LoadedTile& t : loader->TakeLoaded()) {
      if (!t.image.empty() && uploads < options_.max_uploads_per_frame && cache_->Upload(t.tile, t.version, t.image) >= 0) {
        ++uploads;
      }
    }
    cache_->BeginFrame();
    stats = CollectTiles(view, level, loader, &instances);
    stats.uploads = uploads;
    DrawInstances(view, instances);
  } else {
    const TileGrid& grid = source_->grid();
    const int64_t before = cache_->uploads();
    for (const TileId& t : VisibleTiles(grid, level, view)) {
      if (!source_->Exists(t)) continue;
      ++stats.tiles_visible;
      int64_t version = source_->Version(t);
      int layer = cache_->Find(t, version);
      if (layer < 0) {
        const cv::Mat image = source_->Get(t, &version);
        if (image.empty()) { ++stats.missing; continue; }
        layer = cache_->Upload(t, version, image);
        if (layer < 0) {  // every layer holds a tile of this frame: draw them, start over
          DrawInstances(view, instances);
          instances.clear();
          cache_->BeginFrame();
          layer = cache_->Upload(t, version, image);
        }
      }
      instances.push_back(MakeInstance(t, grid.TileBounds(t), view, layer));
      ++stats.tiles_exact;
    }
    DrawInstances(view, instances);
    stats.level = level;
    stats.uploads = static_cast<int>(cache_->uploads() - before);
  }
  if (mask != nullptr) gl_.Disable(GL_STENCIL_TEST);
  DrawTriangles(view, overlays.triangles);
  DrawText(view, overlays.labels);
  CheckGl(gl_, "MapRenderer::Draw");
  return stats;
}

void MapRenderer::DrawInstances(const MapView& view, const std::vector<Instance>& instances) {
  if (instances.empty()) return;
  programs_->tiles.Draw(cache_->texture(), 0.5 * view.width_px * view.m_per_px, 0.5 * view.height_px * view.m_per_px,
                        instances.data(), instances.size(), sizeof(Instance));
}

void MapRenderer::DrawTriangles(const MapView& view, const std::vector<OverlayVertex>& vertices) {
  if (vertices.empty()) return;
  programs_->colour.Draw(view.width_px, view.height_px, vertices);
}

void MapRenderer::DrawMask(const MapView& view, const std::vector<std::vector<Eigen::Vector2d>>& mask) {
  std::vector<OverlayVertex> tris;
  for (const auto& ring : mask) {
    std::vector<Eigen::Vector2d> px;
    for (const auto& p : ring) px.push_back(view.ToScreen(p));
    for (size_t i = 2; i < px.size(); ++i) {
      for (const Eigen::Vector2d* p : {&px[0], &px[i - 1], &px[i]}) {
        tris.push_back({static_cast<float>(p->x()), static_cast<float>(p->y()), 1, 1, 1, 1});
      }
    }
  }
  gl_.Enable(GL_STENCIL_TEST);
  gl_.ColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
  gl_.StencilFunc(GL_ALWAYS, 1, 0xFF);
  gl_.StencilOp(GL_KEEP, GL_KEEP, GL_REPLACE);
  DrawTriangles(view, tris);
  gl_.ColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  gl_.StencilFunc(GL_EQUAL, 1, 0xFF);
  gl_.StencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
}

void MapRenderer::DrawText(const MapView& view, const std::vector<TextLabel>& labels) {
  if (labels.empty()) return;
  std::ostringstream key;
  key << view.width_px << 'x' << view.height_px;
  for (const TextLabel& l : labels) {
    key << '|' << l.text << '@' << std::lround(l.origin_px.x()) << ',' << std::lround(l.origin_px.y()) << ',' << l.scale;
  }
  if (key.str() != text_key_) {
    text_key_ = key.str();
    if (text_image_.cols != view.width_px || text_image_.rows != view.height_px) {
      text_image_.create(view.height_px, view.width_px, CV_8UC4);
    }
    text_image_.setTo(cv::Scalar::all(0));
    for (const TextLabel& l : labels) {
      const cv::Point at(static_cast<int>(std::lround(l.origin_px.x())), static_cast<int>(std::lround(l.origin_px.y())));
      const int halo = std::max(2, static_cast<int>(std::lround(3 * l.scale)));
      cv::putText(text_image_, l.text, at, cv::FONT_HERSHEY_SIMPLEX, l.scale, cv::Scalar(0, 0, 0, 200),
                  l.thickness + halo, cv::LINE_AA);
      cv::putText(text_image_, l.text, at, cv::FONT_HERSHEY_SIMPLEX, l.scale,
                  cv::Scalar(l.bgr[0], l.bgr[1], l.bgr[2], 255), l.thickness + (l.scale > 0.8 ? 1 : 0), cv::LINE_AA);
    }
    programs_->text.Upload(text_image_);
  }
  programs_->text.Draw();
}

}  // namespace orthofuse
