# Rigid3/Sim3, camera models and their YAML, geodesy (ENU, UTM/UPS), the lattice, the ground
# model (plane, height grid).
orthofuse_add_library(
  NAME orthofuse_geometry
  SRCS camera.cc camera_io.cc flight_path.cc geodesy.cc ground_plane.cc height_grid.cc lattice.cc rigid3.cc sim3.cc
  PUBLIC_LINK orthofuse_base ${OpenCV_LIBS} GeographicLib::GeographicLib
)
target_compile_definitions(orthofuse_geometry PRIVATE ORTHOFUSE_SOURCE_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
orthofuse_add_test(NAME core/geometry/rigid3 SRCS rigid3_test.cc LINK orthofuse_geometry)
orthofuse_add_test(NAME core/geometry/sim3 SRCS sim3_test.cc LINK orthofuse_geometry)
orthofuse_add_test(NAME core/geometry/camera SRCS camera_test.cc LINK orthofuse_geometry)
orthofuse_add_test(NAME core/geometry/camera_io SRCS camera_io_test.cc LINK orthofuse_geometry)
orthofuse_add_test(NAME core/geometry/geodesy SRCS geodesy_test.cc LINK orthofuse_geometry)
orthofuse_add_test(NAME core/geometry/ground_plane SRCS ground_plane_test.cc LINK orthofuse_geometry)
orthofuse_add_test(NAME core/geometry/height_grid SRCS height_grid_test.cc LINK orthofuse_geometry)
orthofuse_add_test(NAME core/geometry/flight_path SRCS flight_path_test.cc LINK orthofuse_geometry)
