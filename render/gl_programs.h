#pragma once

// The three GLSL 3.30 core programs of the map renderer, each with its vertex array and
// buffer: instanced tile quads from a texture array, coloured triangles in screen pixels
// (overlays, the time-lapse mask), and a full-screen text layer. Internal to render/.
// Thread-safety: none; the render thread only.

#include <cstddef>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "render/gl_functions.h"
#include "render/overlay_geometry.h"

namespace orthofuse {

// A linked program; throws std::runtime_error with the compiler's log on failure.
class GlProgram {
 public:
  GlProgram(const GlFunctions& gl, const char* vertex_src, const char* fragment_src, const std::string& name);
  ~GlProgram();
  GlProgram(const GlProgram&) = delete;
  GlProgram& operator=(const GlProgram&) = delete;
  unsigned id() const { return id_; }
  int Uniform(const char* name) const;

 protected:
  const GlFunctions& gl_;
  unsigned id_ = 0;
  unsigned vao_ = 0, vbo_ = 0;
};

// Tile quads: per instance rect (x0,y0,x1,y1 metres from the view centre), uv rect, layer.
class TileProgram : public GlProgram {
 public:
  explicit TileProgram(const GlFunctions& gl);
  // `instances`: `count` records of `stride` bytes (4 floats rect, 4 floats uv, 1 float layer).
  void Draw(unsigned texture_array, double half_width_m, double half_height_m, const void* instances,
            size_t count, size_t stride);
};

// Triangles in screen pixels with premultiplied colours.
class ColourProgram : public GlProgram {
 public:
  explicit ColourProgram(const GlFunctions& gl);
  void Draw(int width_px, int height_px, const std::vector<OverlayVertex>& vertices);
};

// A full-viewport premultiplied BGRA image (the text layer), row 0 at the top.
class TextProgram : public GlProgram {
 public:
  explicit TextProgram(const GlFunctions& gl);
  ~TextProgram();
  void Upload(const cv::Mat& bgra);
  void Draw();

 private:
  unsigned texture_ = 0;
  int width_ = 0, height_ = 0;
};

}  // namespace orthofuse
