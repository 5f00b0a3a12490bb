# All third-party libraries, from Debian 12 packages (scripts/install-deps.sh).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d features2d stitching)
find_package(Ceres 2.1 REQUIRED)
find_package(glog REQUIRED)
# Debian ships only a Find module for GeographicLib, outside the default module path.
list(APPEND CMAKE_MODULE_PATH /usr/share/cmake/geographiclib)
find_package(GeographicLib REQUIRED)
find_package(GDAL 3.6 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(exiv2 REQUIRED)
find_package(glfw3 3.3 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
pkg_check_modules(TINYXML2 REQUIRED IMPORTED_TARGET tinyxml2)
# cpp-httplib: Debian builds it as a shared library (libcpp-httplib.so) with OpenSSL/zlib/brotli.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# gpsd's client library (libgps-dev): the gpsd:// telemetry source (gps_sync/telemetry_gpsd.cc).
pkg_check_modules(LIBGPS REQUIRED IMPORTED_TARGET libgps)
find_package(Threads REQUIRED)

# GeographicLib's Find module gives variables only; wrap them in a target.
if(NOT TARGET GeographicLib::GeographicLib)
  add_library(GeographicLib::GeographicLib INTERFACE IMPORTED)
  set_target_properties(GeographicLib::GeographicLib PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${GeographicLib_INCLUDE_DIRS}"
    INTERFACE_LINK_LIBRARIES "${GeographicLib_LIBRARIES}")
endif()

# FFmpeg's libraries (Debian: libavformat-dev, libavcodec-dev, libavutil-dev), for the
# telemetry tracks inside videos (gps_sync/video_telemetry) and the container metadata of
# recorded videos (core/video_source: rotation, field order).
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil)
