# The GL renderer: one scene, two back ends (GLFW window, OSMesa off-screen): the map
# renderer of `orthofuse render` / `view`, and the off-screen context check that
# `orthofuse info --system` reports. Depends on nothing of app/.
orthofuse_add_library(
  NAME orthofuse_render
  SRCS
    gl_backends.cc
    gl_context.cc
    gl_functions.cc
    gl_programs.cc
    glfw_window.cc
    map_renderer.cc
    map_scene.cc
    map_window.cc
    offline_render.cc
    osmesa_context.cc
    overlay_geometry.cc
    session_data.cc
    session_watcher.cc
    tile_loader.cc
    tile_source.cc
    tile_texture_cache.cc
  PUBLIC_LINK
    orthofuse_blender
  # session_data reads the session's GPS log (gps_sync's readers).
  PRIVATE_LINK
    orthofuse_gps_sync
    PkgConfig::OSMESA
    glfw
    nlohmann_json::nlohmann_json
)
orthofuse_add_test(NAME render/gl_backends SRCS gl_backends_test.cc LINK orthofuse_render)
# The map renderer: fidelity against GDAL's resample of mosaic.vrt (off screen, no display),
# tile caches, overlays, time-lapse.
orthofuse_add_test(NAME render/map_renderer SRCS map_renderer_test.cc LINK orthofuse_render GDAL::GDAL)
orthofuse_add_test(NAME render/tile_cache SRCS tile_cache_test.cc LINK orthofuse_render)
orthofuse_add_test(NAME render/overlays SRCS overlay_geometry_test.cc LINK orthofuse_render)
orthofuse_add_test(NAME render/session_watcher SRCS session_watcher_test.cc LINK orthofuse_render)
# The window needs a display: render/map_window_xvfb runs it under xvfb-run where Debian's
# xvfb is installed; render/map_window runs it on $DISPLAY, or skips the window test with a
# message where there is none.
orthofuse_add_test(NAME render/map_window SRCS map_window_test.cc LINK orthofuse_render)
find_program(ORTHOFUSE_XVFB_RUN xvfb-run)
if(ORTHOFUSE_XVFB_RUN)
  add_test(NAME render/map_window_xvfb COMMAND ${ORTHOFUSE_XVFB_RUN} -a -s "-screen 0 1280x1024x24"
           $<TARGET_FILE:render_map_window>)
  set_tests_properties(render/map_window_xvfb PROPERTIES TIMEOUT 300
    ENVIRONMENT "ORTHOFUSE_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
elseif(ORTHOFUSE_BUILD_TESTS)
  add_test(NAME render/map_window_xvfb COMMAND ${CMAKE_COMMAND} -E echo
           "render/map_window_xvfb skipped: no xvfb-run (scripts/install-deps.sh installs xvfb and xauth)")
  set_tests_properties(render/map_window_xvfb PROPERTIES SKIP_REGULAR_EXPRESSION "skipped: no xvfb-run")
endif()
