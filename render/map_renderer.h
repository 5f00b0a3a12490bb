#pragma once

// The one GL code path of the map (GL 3.3 core, no fixed-function call): draws a MapView of
// the mosaic from a TileSource through a TileTextureCache (one instanced draw of every
// visible tile), optionally masked to the union of some footprints (the time-lapse: a
// stencil pass), then the overlays (coloured triangles, and a text layer drawn with OpenCV's
// Hershey fonts into a texture). The same calls serve the window and the off-screen context.
//
// Level of detail: the view is drawn from the coarsest level whose GSD is at most the view's
// metres per pixel (never magnified more than 2× nor minified more than 2×), the mosaic's own
// level when zoomed in further. In a window (a TileLoader given) missing tiles are asked for
// and drawn meanwhile from the nearest resident coarser tile (or an older version of the
// same tile), and at most max_uploads_per_frame tiles are uploaded per frame, so a frame
// never waits for a file; off screen (no loader) every tile is loaded before it is drawn.
//
//   auto ctx = MakeOffscreenContext(2048, 2048);
//   MapRenderer renderer(ctx->gl(), &source, {});
//   renderer.Draw(MapView::Fit(session.bounds, 2048, 2048), nullptr, nullptr, overlays);
//   cv::imwrite("map.png", ctx->ReadPixels());
//
// Thread-safety: none; the render thread, with the context current, only.

#include <Eigen/Core>

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "render/gl_functions.h"
#include "render/map_view.h"
#include "render/overlay_geometry.h"
#include "render/tile_loader.h"
#include "render/tile_source.h"
#include "render/tile_texture_cache.h"

namespace orthofuse {

// What one Draw did.
struct RenderStats {
  int level = 0;          // tile level drawn
  int tiles_visible = 0;  // tiles with data meeting the view at that level
  int tiles_exact = 0;    // drawn at their current version
  int placeholders = 0;   // drawn from an older version or a coarser tile
  int missing = 0;        // not drawn at all yet
  int uploads = 0;        // tiles uploaded to the GPU in this frame
};

class MapRenderer {
 public:
  struct Options {
    cv::Scalar background_bgra{40, 40, 40, 255};  // clear colour, 8-bit BGRA (premultiplied)
    size_t texture_budget_bytes = size_t{512} << 20;  // GPU tile cache, bytes (>= 16 tiles)
    // Layers of the GPU tile cache, allocated up front (llvmpipe: ~5 ms per layer on a busy
    // machine); 0 = as many as texture_budget_bytes holds. Callers size it to what they
    // draw: TextureLayersFor().
    int texture_layers = 0;
    int max_uploads_per_frame = 48;  // window mode: tile uploads per frame, >= 1
    int lod_bias = 0;  // added to the chosen level (< 0: finer tiles, more of them), [-8, 8]
    bool Check(std::string* reason) const;
  };

  // Compiles the programs and allocates the tile texture array in the current context.
  // Throws std::runtime_error on a GL error (naming the shader and its log).
  MapRenderer(const GlFunctions& gl, TileSource* source, const Options& options);
  ~MapRenderer();
  MapRenderer(const MapRenderer&) = delete;
  MapRenderer& operator=(const MapRenderer&) = delete;

  // Draws `view` into the current framebuffer (view.width_px × view.height_px). `loader`:
  // window mode (see above); nullptr: load every tile first. `mask`: rings in map metres
  // whose union is the only part of the mosaic drawn (nullptr = all of it). `overlays` in
  // screen pixels of this view.
  RenderStats Draw(const MapView& view, TileLoader* loader,
                   const std::vector<std::vector<Eigen::Vector2d>>* mask, const OverlayGeometry& overlays);

  // The tile level Draw uses for `view`.
  int LevelFor(const MapView& view) const;
  static int LevelFor(const TileSource& source, const MapView& view, int lod_bias);
  // Texture layers worth allocating: off screen, the tiles with data in `view` (each drawn
  // once); for a window of up to max_w × max_h pixels, twice the most tiles a view of it
  // can show at `lod_bias` (each tile covers at least 128·2^lod_bias pixels a side), so the
  // previous screenful stays resident while the next loads.
  static int TextureLayersFor(const TileSource& source, const MapView& view, int lod_bias);
  static int TextureLayersForWindow(int max_w_px, int max_h_px, int lod_bias);
  const TileTextureCache& cache() const { return *cache_; }

 private:
  struct Instance {
    float rect[4];  // x0, y0, x1, y1: map metres relative to the view centre
    float uv[4];    // u0, v0, u1, v1 in the layer (v = 0 at the north edge)
    float layer;
  };
  struct Programs;
  // Fills `out` with the instances of the visible tiles at `level`.
  RenderStats CollectTiles(const MapView& view, int level, TileLoader* loader, std::vector<Instance>* out);
  bool PlaceholderFor(const TileId& tile, const MapView& view, Instance* inst);
  Instance MakeInstance(const TileId& tile, const TileBoundsM& rect, const MapView& view, int layer) const;
  void DrawInstances(const MapView& view, const std::vector<Instance>& instances);
  void DrawTriangles(const MapView& view, const std::vector<OverlayVertex>& vertices);
  void DrawMask(const MapView& view, const std::vector<std::vector<Eigen::Vector2d>>& mask);
  void DrawText(const MapView& view, const std::vector<TextLabel>& labels);

  const GlFunctions& gl_;
  TileSource* source_;
  Options options_;
  std::unique_ptr<TileTextureCache> cache_;
  std::unique_ptr<Programs> programs_;
  cv::Mat text_image_;      // BGRA text layer, premultiplied
  std::string text_key_;    // labels the layer holds now (re-drawn only when they change)
};

}  // namespace orthofuse
