#include "render/gl_programs.h"

#include <stdexcept>

namespace orthofuse {
namespace {

constexpr const char* kTileVs = R"(#version 330 core
layout(location = 0) in vec4 a_rect;
layout(location = 1) in vec4 a_uv;
layout(location = 2) in float a_layer;
uniform vec2 u_half_extent;
out vec3 v_uv;
void main() {
  vec2 c = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1));
  vec2 p = mix(a_rect.xy, a_rect.zw, c);
  v_uv = vec3(mix(a_uv.x, a_uv.z, c.x), mix(a_uv.w, a_uv.y, c.y), a_layer);
  gl_Position = vec4(p / u_half_extent, 0.0, 1.0);
})";
constexpr const char* kTileFs = R"(#version 330 core
uniform sampler2DArray u_tiles;
in vec3 v_uv;
out vec4 o_colour;
void main() { o_colour = texture(u_tiles, v_uv); })";

constexpr const char* kColourVs = R"(#version 330 core
layout(location = 0) in vec2 a_px;
layout(location = 1) in vec4 a_colour;
uniform vec2 u_size;
out vec4 v_colour;
void main() {
  v_colour = a_colour;
  gl_Position = vec4(2.0 * a_px.x / u_size.x - 1.0, 1.0 - 2.0 * a_px.y / u_size.y, 0.0, 1.0);
})";
constexpr const char* kColourFs = R"(#version 330 core
in vec4 v_colour;
out vec4 o_colour;
void main() { o_colour = v_colour; })";

constexpr const char* kTextVs = R"(#version 330 core
out vec2 v_uv;
void main() {
  vec2 c = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1));
  v_uv = vec2(c.x, 1.0 - c.y);
  gl_Position = vec4(2.0 * c - 1.0, 0.0, 1.0);
})";
constexpr const char* kTextFs = R"(#version 330 core
uniform sampler2D u_text;
in vec2 v_uv;
out vec4 o_colour;
void main() { o_colour = texture(u_text, v_uv); })";

unsigned Compile(const GlFunctions& gl, GLenum type, const char* src, const std::string& name) {
  const unsigned shader = gl.CreateShader(type);
  gl.ShaderSource(shader, 1, &src, nullptr);
  gl.CompileShader(shader);
  GLint ok = 0;
  gl.GetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048] = {0};
    gl.GetShaderInfoLog(shader, sizeof(log), nullptr, log);
    gl.DeleteShader(shader);
    throw std::runtime_error("GL shader " + name + " does not compile: " + log);
  }
  return shader;
}

}  // namespace

GlProgram::GlProgram(const GlFunctions& gl, const char* vertex_src, const char* fragment_src, const std::string& name)
    : gl_(gl) {
  const unsigned vs = Compile(gl, GL_VERTEX_SHADER, vertex_src, name + " (vertex)");
  const unsigned fs = Compile(gl, GL_FRAGMENT_SHADER, fragment_src, name + " (fragment)");
  id_ = gl.CreateProgram();
  gl.AttachShader(id_, vs);
  gl.AttachShader(id_, fs);
  gl.LinkProgram(id_);
  gl.DeleteShader(vs);
  gl.DeleteShader(fs);
  GLint ok = 0;
  gl.GetProgramiv(id_, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048] = {0};
    gl.GetProgramInfoLog(id_, sizeof(log), nullptr, log);
    throw std::runtime_error("GL program " + name + " does not link: " + log);
  }
  gl.GenVertexArrays(1, &vao_);
  gl.GenBuffers(1, &vbo_);
}

GlProgram::~GlProgram() {
  gl_.DeleteBuffers(1, &vbo_);
  gl_.DeleteVertexArrays(1, &vao_);
  gl_.DeleteProgram(id_);
}

int GlProgram::Uniform(const char* name) const { return gl_.GetUniformLocation(id_, name); }

TileProgram::TileProgram(const GlFunctions& gl) : GlProgram(gl, kTileVs, kTileFs, "tiles") {}

void TileProgram::Draw(unsigned texture_array, double half_width_m, double half_height_m, const void* instances,
                       size_t count, size_t stride) {
  gl_.UseProgram(id_);
  gl_.ActiveTexture(GL_TEXTURE0);
  gl_.BindTexture(GL_TEXTURE_2D_ARRAY, texture_array);
  gl_.Uniform1i(Uniform("u_tiles"), 0);
  gl_.Uniform2f(Uniform("u_half_extent"), static_cast<float>(half_width_m), static_cast<float>(half_height_m));
  gl_.BindVertexArray(vao_);
  gl_.BindBuffer(GL_ARRAY_BUFFER, vbo_);
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(count * stride), instances, GL_STREAM_DRAW);
  const GLsizei s = static_cast<GLsizei>(stride);
  gl_.EnableVertexAttribArray(0);
  gl_.VertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, s, reinterpret_cast<const void*>(0));
  gl_.VertexAttribDivisor(0, 1);
  gl_.EnableVertexAttribArray(1);
  gl_.VertexAttribPointer(1, 4, GL_FLOAT, GL_FALSE, s, reinterpret_cast<const void*>(4 * sizeof(float)));
  gl_.VertexAttribDivisor(1, 1);
  gl_.EnableVertexAttribArray(2);
  gl_.VertexAttribPointer(2, 1, GL_FLOAT, GL_FALSE, s, reinterpret_cast<const void*>(8 * sizeof(float)));
  gl_.VertexAttribDivisor(2, 1);
  gl_.DrawArraysInstanced(GL_TRIANGLE_STRIP, 0, 4, static_cast<GLsizei>(count));
}

ColourProgram::ColourProgram(const GlFunctions& gl) : GlProgram(gl, kColourVs, kColourFs, "overlay colours") {}

void ColourProgram::Draw(int width_px, int height_px, const std::vector<OverlayVertex>& vertices) {
  gl_.UseProgram(id_);
  gl_.Uniform2f(Uniform("u_size"), static_cast<float>(width_px), static_cast<float>(height_px));
  gl_.BindVertexArray(vao_);
  gl_.BindBuffer(GL_ARRAY_BUFFER, vbo_);
  gl_.BufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(OverlayVertex)),
                 vertices.data(), GL_STREAM_DRAW);
  const GLsizei s = sizeof(OverlayVertex);
  gl_.EnableVertexAttribArray(0);
  gl_.VertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, s, reinterpret_cast<const void*>(0));
  gl_.EnableVertexAttribArray(1);
  gl_.VertexAttribPointer(1, 4, GL_FLOAT, GL_FALSE, s, reinterpret_cast<const void*>(2 * sizeof(float)));
  gl_.DrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(vertices.size()));
}

TextProgram::TextProgram(const GlFunctions& gl) : GlProgram(gl, kTextVs, kTextFs, "text layer") {
  gl_.GenTextures(1, &texture_);
}

TextProgram::~TextProgram() { gl_.DeleteTextures(1, &texture_); }

void TextProgram::Upload(const cv::Mat& bgra) {
  gl_.BindTexture(GL_TEXTURE_2D, texture_);
  gl_.PixelStorei(GL_UNPACK_ALIGNMENT, 4);
  if (bgra.cols != width_ || bgra.rows != height_) {
    width_ = bgra.cols, height_ = bgra.rows;
    gl_.TexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, width_, height_, 0, GL_BGRA, GL_UNSIGNED_BYTE, bgra.data);
    gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl_.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  } else {
    gl_.TexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, width_, height_, GL_BGRA, GL_UNSIGNED_BYTE, bgra.data);
  }
}

void TextProgram::Draw() {
  gl_.UseProgram(id_);
  gl_.ActiveTexture(GL_TEXTURE0);
  gl_.BindTexture(GL_TEXTURE_2D, texture_);
  gl_.Uniform1i(Uniform("u_text"), 0);
  gl_.BindVertexArray(vao_);
  gl_.DrawArrays(GL_TRIANGLE_STRIP, 0, 4);
}

}  // namespace orthofuse
