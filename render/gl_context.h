#pragma once

// Where the map renderer draws: a GL 3.3 core context behind a small interface, so the
// scene has one GL code path whatever made the context. Two back ends today:
//   MakeOffscreenContext(w, h)  OSMesa (software, no display needed): `orthofuse render`
//   GlfwWindow (glfw_window.h)  an on-screen window: `orthofuse view`, `live --view`
// Mesa is dropping OSMesa from newer releases; an EGL surfaceless back end (EGL_MESA_
// platform_surfaceless + an FBO) would be a third implementation of this interface.
//
//   std::unique_ptr<GlContext> ctx = MakeOffscreenContext(1024, 768);
//   MapRenderer renderer(ctx->gl(), options);      // GL objects of that context
//   renderer.Draw(view); cv::Mat image = ctx->ReadPixels();
//
// Thread-safety: a context belongs to the thread that created it (made current there);
// every call, and every GL object made with it, stays on that thread.

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "render/gl_functions.h"

namespace orthofuse {

class GlContext {
 public:
  virtual ~GlContext() = default;

  // The entry points of this context (loaded at construction).
  virtual const GlFunctions& gl() const = 0;
  // The drawable's size, pixels (a window's framebuffer may differ from its screen size).
  virtual int width() const = 0;
  virtual int height() const = 0;
  // Presents the frame (a window swaps buffers; off-screen: glFinish).
  virtual void Present() = 0;
  // "OSMesa: 4.5 (Core Profile) Mesa 22.3.6, llvmpipe (...)".
  virtual std::string Describe() const = 0;

  // The drawable's current pixels as CV_8UC4 BGRA, row 0 at the top (as shown). Reads the
  // back buffer, so call it after drawing and before Present().
  cv::Mat ReadPixels() const;
};

// An off-screen OSMesa context of width × height pixels (RGBA, 8-bit stencil, no depth),
// GL 3.3 core profile, made current on the calling thread. Throws std::runtime_error when
// OSMesa cannot make it (sizes must be in [1, 16384]).
std::unique_ptr<GlContext> MakeOffscreenContext(int width, int height);

}  // namespace orthofuse
