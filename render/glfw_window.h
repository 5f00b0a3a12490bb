#pragma once

// The on-screen back end of GlContext: one GLFW window with a GL 3.3 core context, and the
// user's input since the last frame (drag, wheel, keys). Needs a display (X11/Wayland);
// GLFW 3.3 cannot start without one, which is why `orthofuse render` uses OSMesa instead.
//
//   GlfwWindow window("orthofuse view", 1280, 800);
//   MapRenderer renderer(window.gl(), options);
//   WindowInput input;
//   while (window.Poll(&input)) { ...apply input...; renderer.Draw(view); window.Present(); }
//
// Thread-safety: GLFW requires the main thread for the window and its events; the context
// is current on that thread only.

#include <memory>
#include <string>
#include <vector>

#include "render/gl_context.h"

struct GLFWwindow;

namespace orthofuse {

// What the user did since the previous Poll().
struct WindowInput {
  double drag_dx_px = 0, drag_dy_px = 0;  // left-button drag, framebuffer pixels (y down)
  double scroll = 0;                      // wheel steps (+ = away from the user: zoom in)
  double cursor_x_px = 0, cursor_y_px = 0;  // cursor position, framebuffer pixels (y down)
  std::vector<char> keys;                 // letters pressed, upper case ('F', 'R', 'S', 'Q')
};

class GlfwWindow final : public GlContext {
 public:
  // Opens the window (width × height screen coordinates) with vsync off. Throws
  // std::runtime_error when GLFW cannot start (no display) or the driver has no GL 3.3 core.
  GlfwWindow(const std::string& title, int width, int height);
  ~GlfwWindow() override;
  GlfwWindow(const GlfwWindow&) = delete;
  GlfwWindow& operator=(const GlfwWindow&) = delete;

  const GlFunctions& gl() const override { return gl_; }
  int width() const override;
  int height() const override;
  void Present() override;
  std::string Describe() const override;

  // The primary monitor's size in pixels (the largest the window can become); 0 when unknown.
  void ScreenSize(int* w, int* h) const;

  // Processes pending events without blocking; fills *input with what happened since the last
  // call. False once the user closed the window (or pressed Q / Escape).
  bool Poll(WindowInput* input);

 private:
  struct Callbacks;
  GLFWwindow* window_ = nullptr;
  GlFunctions gl_;
  WindowInput pending_;
  bool dragging_ = false;
  double last_x_ = 0, last_y_ = 0;
  bool quit_ = false;
};

}  // namespace orthofuse
