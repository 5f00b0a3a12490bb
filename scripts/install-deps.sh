#!/usr/bin/env bash
# Installs orthofuse's build and run dependencies from Debian 12 packages.
# Idempotent: asks dpkg what is already there and calls apt-get only for what is missing,
# so a second run takes well under a second.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config
  libeigen3-dev            # Eigen 3.4: Rigid3/Sim3, geometry
  libopencv-dev            # OpenCV 4.6: images, features, video (FFmpeg backend)
  libceres-dev             # Ceres 2.1: bundle adjustment, time-sync optimiser
  libgoogle-glog-dev       # glog: logging (Ceres already brings it)
  libgeographiclib-dev     # GeographicLib 2.1: ENU, UTM/UPS
  libgdal-dev gdal-bin     # GDAL 3.6: GeoTIFF/VRT/COG writers, gdalinfo for checks
  libexiv2-dev             # exiv2: EXIF GPS, DateTimeOriginal and DJI XMP from photos
  libtinyxml2-dev          # tinyxml2: GPX tracks (with line numbers for errors)
  libyaml-cpp-dev          # yaml-cpp: configuration
  libcli11-dev             # CLI11: the orthofuse command line
  libglfw3-dev             # GLFW 3.3: ground-station window
  libosmesa6-dev           # OSMesa: headless off-screen rendering
  libgtest-dev libgmock-dev  # GoogleTest
  libbenchmark-dev         # Google Benchmark
  ffmpeg                   # ffprobe/ffmpeg: video checks and MP4 output in tools
  libavformat-dev libavcodec-dev libavutil-dev  # libav*: telemetry tracks inside MP4/MOV, live streams
  nlohmann-json3-dev       # JSON: every JSON file orthofuse writes or reads
  libsqlite3-dev           # SQLite (WAL): the session journal
  libgps-dev               # libgps: gpsd as a live telemetry source
  libcpp-httplib-dev       # cpp-httplib: `orthofuse serve` (loopback HTTP)
  libjs-leaflet libjs-chart.js  # the map viewer and the report's charts (copied beside them, offline)
  # Test-only tools: tests that need them skip with a message where they are absent.
  xvfb xauth               # a display for the GLFW window test
  chromium                 # headless screenshots of the report and the viewer
  slurm-wlm munge          # a one-node Slurm cluster on localhost for scripts/slurm/test-slurm.sh
)

missing=()
for p in "${PACKAGES[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ $status == "install ok installed" ]] || missing+=("$p")
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${#missing[@]} missing package(s): ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
