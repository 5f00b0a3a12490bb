// Survey memory benchmark of issue 4: a lawnmower survey over a large area fed through the
// real back end (MosaicSession: rectify, gain, blend, spill, GeoTIFF tiles + mosaic.vrt) under
// a memory budget, reporting what bounds memory. Driven by scripts/bench-survey.sh (figures in
// docs/benchmarks.md, "Survey memory"); peak RSS comes from /usr/bin/time -v around it.
//
//   survey_benchmark OUT_DIR [--width-m 3000] [--height-m 3000] [--overlap 0.65]
//                    [--budget-mb 1024] [--reblend] [--max-keyframes N]
//
// Keyframes are made cheaply, without a world raster of the whole area (3 km at 0.1 m would
// be 2.7 GB): a nadir pinhole camera (1920x1080, f = 1400 px) 140 m above flat ground sees
// exactly 0.1 m/px, so its image is a crop of a ground texture at 0.1 m/px; one 2048x2048
// procedural texture (render/procedural_ground.h, 205 m, 12 MB) is repeated periodically over the
// survey and each image is cut from it with wrap-around (a few ms per keyframe).
//
// Prints "survey: key=value" lines; the last ones are the totals.
#include <malloc.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "blender/mosaic_session.h"
#include "blender/tile_grid.h"
#include "core/geometry/camera.h"
#include "core/geometry/flight_path.h"
#include "core/geometry/height_grid.h"
#include "core/base/input_error.h"
#include "core/geometry/rigid3.h"
#include "core/geometry/geodesy.h"
#include "app/sim/procedural_ground.h"

namespace orthofuse {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kWidthPx = 1920, kHeightPx = 1080;
constexpr double kFocalPx = 1400.0, kAltitudeM = 140.0;  // 0.1 m/px at nadir
constexpr double kGsdM = kAltitudeM / kFocalPx;
constexpr int kTexturePx = 2048;

double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// Resident set now and its high-water mark, MiB (/proc/self/status).
void Rss(double* now_mb, double* peak_mb) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) *now_mb = std::stod(line.substr(6)) / 1024.0;
    if (line.rfind("VmHWM:", 0) == 0) *peak_mb = std::stod(line.substr(6)) / 1024.0;
  }
}

// glibc heap: bytes in use / free in the heap (arena + mmapped chunks), MiB.
std::string HeapReport() {
  const struct mallinfo2 m = mallinfo2();
  char buf[160];
  std::snprintf(buf, sizeof(buf), "heap_in_use_mb=%.0f heap_free_mb=%.0f mmapped_mb=%.0f",
                (m.uordblks + m.hblkhd) / 1048576.0, m.fordblks / 1048576.0, m.hblkhd / 1048576.0);
  return buf;
}

// The camera's image at ground position (east, north) of its top-left pixel's centre, in
// texture px: a crop of the periodic texture (row = southwards).
void CutImage(const cv::Mat& texture, int col0, int row0, cv::Mat* image) {
  const int w = texture.cols, h = texture.rows;
  auto mod = [](int v, int m) { return ((v % m) + m) % m; };
  image->create(kHeightPx, kWidthPx, CV_8UC3);
  for (int v = 0; v < kHeightPx; ++v) {
    const uchar* src = texture.ptr<uchar>(mod(row0 + v, h));
    uchar* dst = image->ptr<uchar>(v);
    int x = 0, c = mod(col0, w);
    while (x < kWidthPx) {
      const int n = std::min(kWidthPx - x, w - c);
      std::memcpy(dst + 3 * x, src + 3 * c, 3 * static_cast<size_t>(n));
      x += n;
      c = 0;
    }
  }
}

struct Args {
  std::string out_dir;
  double width_m = 3000, height_m = 3000, overlap = 0.65;
  int budget_mb = 1024, max_keyframes = 0;
  bool reblend = false;
};

Args ParseArgs(int argc, char** argv) {
  if (argc < 2) throw InputError("survey_benchmark", "usage: survey_benchmark OUT_DIR [--width-m M] "
                                 "[--height-m M] [--overlap F] [--budget-mb N] [--reblend] [--max-keyframes N]");
  Args a;
  a.out_dir = argv[1];
  for (int i = 2; i < argc; ++i) {
    const std::string k = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw InputError("survey_benchmark", k + " needs a value");
      return argv[++i];
    };
    if (k == "--width-m") a.width_m = std::stod(next());
    else if (k == "--height-m") a.height_m = std::stod(next());
    else if (k == "--overlap") a.overlap = std::stod(next());
    else if (k == "--budget-mb") a.budget_mb = std::stoi(next());
    else if (k == "--max-keyframes") a.max_keyframes = std::stoi(next());
    else if (k == "--reblend") a.reblend = true;
    else throw InputError("survey_benchmark", "unknown option " + k);
  }
  if (!(a.overlap >= 0 && a.overlap < 0.95)) throw InputError("survey_benchmark", "--overlap must be in [0, 0.95)");
  return a;
}

int Main(int argc, char** argv) {
  const Args args = ParseArgs(argc, argv);
  const auto start = Clock::now();
  ProceduralGroundOptions texture_options;
  texture_options.width_px = texture_options.height_px = kTexturePx;
  texture_options.gsd_m = kGsdM;
  const cv::Mat texture = MakeProceduralGround(texture_options);
  std::printf("survey: texture_s=%.1f\n", Ms(start, Clock::now()) / 1000);

  const Camera camera = Camera::Pinhole(kWidthPx, kHeightPx, kFocalPx, kFocalPx, (kWidthPx - 1) / 2.0,
                                        (kHeightPx - 1) / 2.0);
  const Geodetic origin{47.0, 8.0, 400.0};  // lat, lon, ellipsoidal height
  const LocalEnu enu(origin);
  const int epsg = UtmProjection::ForFirstFix(origin.lat_deg, origin.lon_deg).epsg();
  const TileGrid grid;
  MosaicSession::Options options;
  options.level = grid.LevelForGsd(kGsdM);
  options.memory_budget_mb = args.budget_mb;
  options.enable_reblend = args.reblend;
  MosaicSession session(args.out_dir, camera, enu, epsg, grid, HeightGrid(GroundPlane()), options);

  // Lawnmower: lines northwards/southwards, the image's long side across the track.
  const double footprint_x = kWidthPx * kGsdM, footprint_y = kHeightPx * kGsdM;
  const double step_along = footprint_y * (1 - args.overlap), step_across = footprint_x * (1 - args.overlap);
  const int lines = std::max(1, static_cast<int>(std::ceil((args.width_m - footprint_x) / step_across)) + 1);
  const int per_line = std::max(1, static_cast<int>(std::ceil((args.height_m - footprint_y) / step_along)) + 1);
  std::printf("survey: area_m=%.0fx%.0f\nsurvey: overlap=%.2f\nsurvey: lines=%d\nsurvey: keyframes_per_line=%d\n",
              args.width_m, args.height_m, args.overlap, lines, per_line);
  std::printf("survey: budget_mb=%d\nsurvey: reblend=%d\nsurvey: level=%d\n", args.budget_mb, args.reblend ? 1 : 0,
              options.level);
  std::fflush(stdout);
  // world_R_cam: camera x → east, y → south, z → down.
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  const Eigen::Quaterniond rotation(r);
  cv::Mat image;
  int64_t id = 0;
  double rss_now = 0, rss_peak = 0, worst_rss_after_warmup = 0;
  std::vector<double> step_ms;
  // Stations on the project's lawnmower: lanes northwards, then southwards, eastwards apart.
  LawnmowerPattern pattern;
  pattern.start = Eigen::Vector2d(-args.width_m / 2 + footprint_x / 2, -args.height_m / 2 + footprint_y / 2);
  pattern.heading_deg = 0;
  pattern.lane_length_m = (per_line - 1) * step_along;
  pattern.lane_spacing_m = step_across;
  pattern.lanes = lines;
  const std::vector<Eigen::Vector2d> corners = LawnmowerCorners(pattern);
  for (int line = 0; line < lines; ++line) {
    for (int k = 0; k < per_line; ++k) {
      if (args.max_keyframes > 0 && id >= args.max_keyframes) break;
      const double f = per_line > 1 ? static_cast<double>(k) / (per_line - 1) : 0.0;
      const Eigen::Vector2d station = corners[2 * line] + f * (corners[2 * line + 1] - corners[2 * line]);
      const double east = station.x(), north = station.y();
      // Texture px of the top-left pixel: east + (u - cx)·gsd, north - (v - cy)·gsd.
      const int col0 = static_cast<int>(std::lround((east - camera.cx() * kGsdM) / kGsdM));
      const int row0 = static_cast<int>(std::lround((-north - camera.cy() * kGsdM) / kGsdM));
      CutImage(texture, col0, row0, &image);
      const auto t0 = Clock::now();
      const KeyframeReport report =
          session.AddKeyframe(id, image, Rigid3d(rotation, Eigen::Vector3d(east, north, kAltitudeM)));
      step_ms.push_back(Ms(t0, Clock::now()));
      if (report.status != KeyframeReport::Status::kBlended) {
        std::fprintf(stderr, "survey: keyframe %lld not blended: %s\n", static_cast<long long>(id),
                     report.reason.c_str());
      }
      ++id;
      Rss(&rss_now, &rss_peak);
      if (id % 50 == 0) {
        const SpillStats& t = session.blender().tile_stats();
        std::printf("survey: progress keyframe=%lld s=%.0f rss_mb=%.0f hwm_mb=%.0f tiles=%zu resident_tiles_mb=%.0f "
                    "spilled=%lld restored=%lld %s\n",
                    static_cast<long long>(id), Ms(start, Clock::now()) / 1000, rss_now, rss_peak,
                    session.blender().num_tiles(), t.resident_bytes / 1048576.0, static_cast<long long>(t.spilled),
                    static_cast<long long>(t.restored), HeapReport().c_str());
        std::fflush(stdout);
      }
      if (id > 100) worst_rss_after_warmup = std::max(worst_rss_after_warmup, rss_now);
    }
  }
  const auto f0 = Clock::now();
  session.Flush();
  const double flush_ms = Ms(f0, Clock::now());
  Rss(&rss_now, &rss_peak);
  std::sort(step_ms.begin(), step_ms.end());
  const SpillStats& t = session.blender().tile_stats();
  const SpillStats& kf = session.blender().keyframe_stats();
  std::printf("survey: keyframes=%lld\n", static_cast<long long>(id));
  std::printf("survey: keyframe_ms_median=%.1f\n", step_ms.empty() ? 0 : step_ms[step_ms.size() / 2]);
  std::printf("survey: tiles=%zu\n", session.blender().num_tiles());
  std::printf("survey: tile_writes=%lld\n", static_cast<long long>(session.summary().tile_writes));
  std::printf("survey: tiles_spilled=%lld\nsurvey: tiles_restored=%lld\n", static_cast<long long>(t.spilled),
              static_cast<long long>(t.restored));
  std::printf("survey: spill_written_mb=%.0f\nsurvey: spill_read_mb=%.0f\n",
              (t.bytes_written + kf.bytes_written + session.source_stats().bytes_written) / 1048576.0,
              (t.bytes_read + kf.bytes_read + session.source_stats().bytes_read) / 1048576.0);
  std::printf("survey: peak_tile_resident_mb=%.1f\nsurvey: peak_keyframe_resident_mb=%.1f\n",
              t.peak_resident_bytes / 1048576.0, kf.peak_resident_bytes / 1048576.0);
  std::printf("survey: rss_end_mb=%.0f\nsurvey: vm_hwm_mb=%.0f\nsurvey: max_rss_after_100_keyframes_mb=%.0f\n",
              rss_now, rss_peak, worst_rss_after_warmup);
  std::printf("survey: %s\n", HeapReport().c_str());
  malloc_trim(0);
  Rss(&rss_now, &rss_peak);
  std::printf("survey: rss_after_malloc_trim_mb=%.0f\n", rss_now);
  std::printf("survey: flush_s=%.1f\nsurvey: wall_s=%.1f\n", flush_ms / 1000, Ms(start, Clock::now()) / 1000);
  std::printf("survey: summary %s\n", session.summary().BriefReport().c_str());
  std::printf("survey: memory %s\n", session.blender().MemoryReport().c_str());
  std::fflush(stdout);
  return 0;
}

}  // namespace
}  // namespace orthofuse

int main(int argc, char** argv) {
  try {
    return orthofuse::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "survey_benchmark: %s\n", e.what());
    return 1;
  }
}
