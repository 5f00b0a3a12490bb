// The OSMesa back end of GlContext. glcorearb.h (through gl_context.h) comes before
// osmesa.h, whose GL/gl.h would otherwise hide glcorearb's GL 1.x function-pointer types.
#include "render/gl_context.h"

#include <GL/osmesa.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace orthofuse {
namespace {

class OsmesaContext final : public GlContext {
 public:
  OsmesaContext(int width, int height) : width_(width), height_(height) {
    if (width < 1 || height < 1 || width > 16384 || height > 16384) {
      throw std::runtime_error("off-screen size " + std::to_string(width) + "x" +
                               std::to_string(height) + " is outside 1..16384");
    }
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 0,
                           OSMESA_STENCIL_BITS, 8, OSMESA_PROFILE, OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
    context_ = OSMesaCreateContextAttribs(attribs, nullptr);
    if (context_ == nullptr) throw std::runtime_error("OSMesa could not create a GL 3.3 core context");
    buffer_.resize(static_cast<size_t>(width) * height * 4);
    if (!OSMesaMakeCurrent(context_, buffer_.data(), GL_UNSIGNED_BYTE, width, height)) {
      OSMesaDestroyContext(context_);
      throw std::runtime_error("OSMesaMakeCurrent failed for " + std::to_string(width) + "x" +
                               std::to_string(height));
    }
    // Row 0 of the buffer is the top row, as glReadPixels is asked for below.
    gl_.Load([](const char* name) { return reinterpret_cast<void*>(OSMesaGetProcAddress(name)); });
  }
  ~OsmesaContext() override { OSMesaDestroyContext(context_); }

  const GlFunctions& gl() const override { return gl_; }
  int width() const override { return width_; }
  int height() const override { return height_; }
  void Present() override { gl_.Finish(); }
  std::string Describe() const override {
    return std::string("OSMesa: ") + reinterpret_cast<const char*>(gl_.GetString(GL_VERSION)) + ", " +
           reinterpret_cast<const char*>(gl_.GetString(GL_RENDERER));
  }

 private:
  int width_, height_;
  OSMesaContext context_ = nullptr;
  std::vector<unsigned char> buffer_;
  GlFunctions gl_;
};

}  // namespace

std::unique_ptr<GlContext> MakeOffscreenContext(int width, int height) {
  return std::make_unique<OsmesaContext>(width, height);
}

}  // namespace orthofuse
