# The GL renderer: one scene, two back ends (GLFW window, OSMesa off-screen). For now the
# off-screen context check that `orthofuse info --system` reports.
orthofuse_add_library(
  NAME orthofuse_render
  SRCS gl_backends.cc
  PUBLIC_LINK orthofuse_blender
  PRIVATE_LINK PkgConfig::OSMESA glfw
)
orthofuse_add_test(NAME render/gl_backends SRCS gl_backends_test.cc LINK orthofuse_render)
