#include "render/glfw_window.h"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <cctype>
#include <stdexcept>

namespace orthofuse {

// Static trampolines from GLFW's C callbacks to the window object (its user pointer).
struct GlfwWindow::Callbacks {
  static GlfwWindow* Self(GLFWwindow* w) { return static_cast<GlfwWindow*>(glfwGetWindowUserPointer(w)); }
  // Screen coordinates → framebuffer pixels (they differ on high-DPI screens).
  static double Scale(GLFWwindow* w) {
    int fw = 0, fh = 0, ww = 0, wh = 0;
    glfwGetFramebufferSize(w, &fw, &fh);
    glfwGetWindowSize(w, &ww, &wh);
    return ww > 0 ? static_cast<double>(fw) / ww : 1.0;
  }
  static void Cursor(GLFWwindow* w, double x, double y) {
    GlfwWindow* self = Self(w);
    const double s = Scale(w);
    if (self->dragging_) {
      self->pending_.drag_dx_px += (x - self->last_x_) * s;
      self->pending_.drag_dy_px += (y - self->last_y_) * s;
    }
    self->last_x_ = x;
    self->last_y_ = y;
    self->pending_.cursor_x_px = x * s;
    self->pending_.cursor_y_px = y * s;
  }
  static void Button(GLFWwindow* w, int button, int action, int /*mods*/) {
    if (button == GLFW_MOUSE_BUTTON_LEFT) Self(w)->dragging_ = action == GLFW_PRESS;
  }
  static void Scroll(GLFWwindow* w, double /*dx*/, double dy) { Self(w)->pending_.scroll += dy; }
  static void Key(GLFWwindow* w, int key, int /*scancode*/, int action, int /*mods*/) {
    if (action != GLFW_PRESS) return;
    GlfwWindow* self = Self(w);
    if (key == GLFW_KEY_ESCAPE || key == GLFW_KEY_Q) self->quit_ = true;
    if (key >= GLFW_KEY_A && key <= GLFW_KEY_Z) self->pending_.keys.push_back(static_cast<char>('A' + key - GLFW_KEY_A));
  }
};

GlfwWindow::GlfwWindow(const std::string& title, int width, int height) {
  if (!glfwInit()) throw std::runtime_error("GLFW could not start (no display?)");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_STENCIL_BITS, 8);
  glfwWindowHint(GLFW_DEPTH_BITS, 0);
  window_ = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
  if (window_ == nullptr) {
    glfwTerminate();
    throw std::runtime_error("GLFW could not open a GL 3.3 core window");
  }
  glfwMakeContextCurrent(window_);
  glfwSwapInterval(0);
  gl_.Load([](const char* name) { return reinterpret_cast<void*>(glfwGetProcAddress(name)); });
  glfwSetWindowUserPointer(window_, this);
  glfwSetCursorPosCallback(window_, &Callbacks::Cursor);
  glfwSetMouseButtonCallback(window_, &Callbacks::Button);
  glfwSetScrollCallback(window_, &Callbacks::Scroll);
  glfwSetKeyCallback(window_, &Callbacks::Key);
}

GlfwWindow::~GlfwWindow() {
  glfwDestroyWindow(window_);
  glfwTerminate();
}

int GlfwWindow::width() const {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  return w;
}

int GlfwWindow::height() const {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  return h;
}

void GlfwWindow::Present() { glfwSwapBuffers(window_); }

std::string GlfwWindow::Describe() const {
  return std::string("GLFW ") + glfwGetVersionString() + ": " +
         reinterpret_cast<const char*>(gl_.GetString(GL_VERSION)) + ", " +
         reinterpret_cast<const char*>(gl_.GetString(GL_RENDERER));
}

void GlfwWindow::ScreenSize(int* w, int* h) const {
  *w = *h = 0;
  GLFWmonitor* monitor = glfwGetPrimaryMonitor();
  const GLFWvidmode* mode = monitor != nullptr ? glfwGetVideoMode(monitor) : nullptr;
  if (mode != nullptr) *w = mode->width, *h = mode->height;
}

bool GlfwWindow::Poll(WindowInput* input) {
  glfwPollEvents();
  *input = pending_;
  pending_.drag_dx_px = pending_.drag_dy_px = pending_.scroll = 0;
  pending_.keys.clear();
  return !quit_ && !glfwWindowShouldClose(window_);
}

}  // namespace orthofuse
