#pragma once

// The OpenGL 3.3 core entry points the map renderer uses, as a table of function pointers
// loaded from the current context's own GetProcAddress (OSMesa, GLFW/GLX, later EGL), so
// both back ends share one GL code path and no GL symbol is resolved at link time (libGL
// and libOSMesa both export gl*; which one a direct call reached would depend on the link
// order). GL's own naming stays inside render/.

#include <GL/glcorearb.h>

#include <functional>
#include <string>

namespace orthofuse {

#define ORTHOFUSE_GL_FUNCTIONS(X)                                  \
  X(PFNGLGETSTRINGPROC, GetString)                                 \
  X(PFNGLGETERRORPROC, GetError)                                   \
  X(PFNGLGETINTEGERVPROC, GetIntegerv)                             \
  X(PFNGLVIEWPORTPROC, Viewport)                                   \
  X(PFNGLCLEARCOLORPROC, ClearColor)                               \
  X(PFNGLCLEARSTENCILPROC, ClearStencil)                           \
  X(PFNGLCLEARPROC, Clear)                                         \
  X(PFNGLENABLEPROC, Enable)                                       \
  X(PFNGLDISABLEPROC, Disable)                                     \
  X(PFNGLBLENDFUNCPROC, BlendFunc)                                 \
  X(PFNGLSTENCILFUNCPROC, StencilFunc)                             \
  X(PFNGLSTENCILOPPROC, StencilOp)                                 \
  X(PFNGLCOLORMASKPROC, ColorMask)                                 \
  X(PFNGLPIXELSTOREIPROC, PixelStorei)                             \
  X(PFNGLREADPIXELSPROC, ReadPixels)                               \
  X(PFNGLREADBUFFERPROC, ReadBuffer)                               \
  X(PFNGLFINISHPROC, Finish)                                       \
  X(PFNGLGENTEXTURESPROC, GenTextures)                             \
  X(PFNGLDELETETEXTURESPROC, DeleteTextures)                       \
  X(PFNGLBINDTEXTUREPROC, BindTexture)                             \
  X(PFNGLACTIVETEXTUREPROC, ActiveTexture)                         \
  X(PFNGLTEXPARAMETERIPROC, TexParameteri)                         \
  X(PFNGLTEXIMAGE2DPROC, TexImage2D)                               \
  X(PFNGLTEXSUBIMAGE2DPROC, TexSubImage2D)                         \
  X(PFNGLTEXIMAGE3DPROC, TexImage3D)                               \
  X(PFNGLTEXSUBIMAGE3DPROC, TexSubImage3D)                         \
  X(PFNGLGENBUFFERSPROC, GenBuffers)                               \
  X(PFNGLDELETEBUFFERSPROC, DeleteBuffers)                         \
  X(PFNGLBINDBUFFERPROC, BindBuffer)                               \
  X(PFNGLBUFFERDATAPROC, BufferData)                               \
  X(PFNGLGENVERTEXARRAYSPROC, GenVertexArrays)                     \
  X(PFNGLDELETEVERTEXARRAYSPROC, DeleteVertexArrays)               \
  X(PFNGLBINDVERTEXARRAYPROC, BindVertexArray)                     \
  X(PFNGLENABLEVERTEXATTRIBARRAYPROC, EnableVertexAttribArray)     \
  X(PFNGLVERTEXATTRIBPOINTERPROC, VertexAttribPointer)             \
  X(PFNGLVERTEXATTRIBDIVISORPROC, VertexAttribDivisor)             \
  X(PFNGLDRAWARRAYSPROC, DrawArrays)                               \
  X(PFNGLDRAWARRAYSINSTANCEDPROC, DrawArraysInstanced)             \
  X(PFNGLCREATESHADERPROC, CreateShader)                           \
  X(PFNGLSHADERSOURCEPROC, ShaderSource)                           \
  X(PFNGLCOMPILESHADERPROC, CompileShader)                         \
  X(PFNGLGETSHADERIVPROC, GetShaderiv)                             \
  X(PFNGLGETSHADERINFOLOGPROC, GetShaderInfoLog)                   \
  X(PFNGLDELETESHADERPROC, DeleteShader)                           \
  X(PFNGLCREATEPROGRAMPROC, CreateProgram)                         \
  X(PFNGLATTACHSHADERPROC, AttachShader)                           \
  X(PFNGLBINDATTRIBLOCATIONPROC, BindAttribLocation)               \
  X(PFNGLLINKPROGRAMPROC, LinkProgram)                             \
  X(PFNGLGETPROGRAMIVPROC, GetProgramiv)                           \
  X(PFNGLGETPROGRAMINFOLOGPROC, GetProgramInfoLog)                 \
  X(PFNGLDELETEPROGRAMPROC, DeleteProgram)                         \
  X(PFNGLUSEPROGRAMPROC, UseProgram)                               \
  X(PFNGLGETUNIFORMLOCATIONPROC, GetUniformLocation)               \
  X(PFNGLUNIFORM1IPROC, Uniform1i)                                 \
  X(PFNGLUNIFORM1FPROC, Uniform1f)                                 \
  X(PFNGLUNIFORM2FPROC, Uniform2f)                                 \
  X(PFNGLUNIFORM4FPROC, Uniform4f)

// One context's GL entry points. Load() once with the context current; the table is then
// valid for that context (and, in practice, any context of the same driver). Not
// thread-safe to load; calls go to whatever context is current on the calling thread.
struct GlFunctions {
#define ORTHOFUSE_GL_FIELD(type, name) type name = nullptr;
  ORTHOFUSE_GL_FUNCTIONS(ORTHOFUSE_GL_FIELD)
#undef ORTHOFUSE_GL_FIELD

  // Fills every pointer through `get_proc` ("glDrawArrays" → address). Throws
  // std::runtime_error naming the first entry point the driver does not give.
  void Load(const std::function<void*(const char*)>& get_proc);
};

// Throws std::runtime_error naming `what` and the GL error code when glGetError reports one.
void CheckGl(const GlFunctions& gl, const std::string& what);

}  // namespace orthofuse
