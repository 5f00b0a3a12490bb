# One GL scene and two backends (GLFW window, OSMesa off-screen), wave 2. For now: the
# off-screen context check that `orthofuse info --system` reports.
orthofuse_add_library(
  NAME orthofuse_render
  SRCS
    gl_backends.cc
    ground_view.cc
    height_field.cc
    procedural_ground.cc
  PUBLIC_LINK
    orthofuse_blender
  PRIVATE_LINK
    PkgConfig::OSMESA
    glfw
)

orthofuse_add_test(NAME render/procedural_ground SRCS procedural_ground_test.cc LINK orthofuse_render)
orthofuse_add_test(NAME render/gl_backends SRCS gl_backends_test.cc LINK orthofuse_render)
orthofuse_add_test(NAME render/ground_view SRCS ground_view_test.cc LINK orthofuse_render)
orthofuse_add_test(NAME render/height_field SRCS height_field_test.cc LINK orthofuse_render)
