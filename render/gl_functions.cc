#include "render/gl_functions.h"

#include <cstdio>
#include <stdexcept>

namespace orthofuse {

void GlFunctions::Load(const std::function<void*(const char*)>& get_proc) {
#define ORTHOFUSE_GL_LOAD(type, name)                                                   \
  name = reinterpret_cast<type>(get_proc("gl" #name));                                  \
  if (name == nullptr) throw std::runtime_error("the GL driver has no gl" #name);
  ORTHOFUSE_GL_FUNCTIONS(ORTHOFUSE_GL_LOAD)
#undef ORTHOFUSE_GL_LOAD
}

void CheckGl(const GlFunctions& gl, const std::string& what) {
  const GLenum error = gl.GetError();
  if (error != GL_NO_ERROR) {
    char code[16];
    std::snprintf(code, sizeof(code), "0x%04X", error);
    throw std::runtime_error(std::string("GL error ") + code + " in " + what);
  }
}

}  // namespace orthofuse
