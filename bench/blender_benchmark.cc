// The blender benchmark of issue 4: orthofuse's incremental tiled multiband blender against
// cv::detail::MultiBandBlender on the same ortho-rectified keyframe patches and weights.
// Driven by scripts/bench-blender.sh (results in docs/benchmarks.md); one mode per process
// so that each peak RSS is its own:
//
//   blender_benchmark prepare FLIGHT PATCHES [max_keyframes]  rectify every keyframe once
//   blender_benchmark orthofuse PATCHES OUT_DIR [budget_mb [nokeep]]  TiledBlender, one core
//                                                           (nokeep: keep_keyframes off)
//   blender_benchmark orthofuse-repeat PATCHES [first [n [reps]]]  min CPU per keyframe over reps
//   blender_benchmark opencv-batch PATCHES OUT_DIR            feed all once, blend once
//   blender_benchmark opencv-incremental PATCHES OUT_DIR [k,k,...]  re-blend after keyframe k
//
// Every mode prints "bench: key=value" lines; times are wall clock (steady_clock), medians.
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/core/ocl.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/stitching/detail/blenders.hpp>

#include "blender/geotiff_io.h"
#include "blender/orthorectifier.h"
#include "app/eval/raster_eval.h"
#include "blender/tile_grid.h"
#include "blender/tiled_blender.h"
#include "core/geometry/camera_io.h"
#include "core/base/config.h"
#include "core/sources/frame_source.h"
#include "core/base/input_error.h"
#include "app/eval/trajectory_eval.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int kNumBands = 5;   // orthofuse bands (B-1 Laplacian levels + the residual)
constexpr int kTilePx = 256;

double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

double Sum(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s;
}

// CPU time of this thread, ms: unlike the wall clock, it does not count the time other
// processes hold the core (this machine is shared), though cache and memory contention
// still show.
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

double PeakRssMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // Linux: KiB
}

void Say(const std::string& key, double value) { std::printf("bench: %s=%.6g\n", key.c_str(), value); }
void Say(const std::string& key, const std::string& value) {
  std::printf("bench: %s=%s\n", key.c_str(), value.c_str());
}

// ---- Patches on disk: raw, so that every mode reads the very same pixels fast. ----------

struct Patch {
  cv::Mat bgr;     // CV_8UC3, mosaic px
  cv::Mat weight;  // CV_32FC1
  cv::Point offset;
};

std::string PatchPath(const std::string& dir, int i) {
  char name[32];
  std::snprintf(name, sizeof(name), "/patch_%04d.bin", i);
  return dir + name;
}

void WritePatch(const std::string& path, const OrthoPatch& p) {
  std::ofstream out(path, std::ios::binary);
  const int32_t header[4] = {p.bgr.cols, p.bgr.rows, p.offset_px.x, p.offset_px.y};
  out.write(reinterpret_cast<const char*>(header), sizeof(header));
  const cv::Mat bgr = p.bgr.clone(), weight = p.weight.clone();  // continuous
  out.write(reinterpret_cast<const char*>(bgr.data), static_cast<std::streamsize>(bgr.total() * bgr.elemSize()));
  out.write(reinterpret_cast<const char*>(weight.data),
            static_cast<std::streamsize>(weight.total() * weight.elemSize()));
  if (!out) throw InputError(path, "write failed");
}

Patch ReadPatch(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  int32_t header[4] = {0, 0, 0, 0};
  in.read(reinterpret_cast<char*>(header), sizeof(header));
  Patch p;
  p.bgr.create(header[1], header[0], CV_8UC3);
  p.weight.create(header[1], header[0], CV_32FC1);
  p.offset = cv::Point(header[2], header[3]);
  in.read(reinterpret_cast<char*>(p.bgr.data), static_cast<std::streamsize>(p.bgr.total() * p.bgr.elemSize()));
  in.read(reinterpret_cast<char*>(p.weight.data),
          static_cast<std::streamsize>(p.weight.total() * p.weight.elemSize()));
  if (!in) throw InputError(path, "truncated patch file");
  return p;
}

// index.txt: "key value" lines written by prepare.
std::map<std::string, std::string> ReadIndex(const std::string& dir) {
  std::ifstream in(dir + "/index.txt");
  if (!in) throw InputError(dir + "/index.txt", "missing: run `blender_benchmark prepare` first");
  std::map<std::string, std::string> kv;
  std::string key, value;
  while (in >> key >> value) kv[key] = value;
  return kv;
}

// ---- prepare ----------------------------------------------------------------------------

int RunPrepare(const std::string& flight, const std::string& out_dir, int max_keyframes) {
  fs::create_directories(out_dir);
  std::map<TimestampNs, Rigid3d> poses;
  for (const TruthPoseRow& row : ReadTruthPosesCsv(flight + "/truth/poses.csv"))
    poses[row.pose.t_ns] = row.pose.world_from_cam;
  Geodetic origin;
  const ConfigNode world = ConfigNode::LoadFile(flight + "/truth/scenario.yaml").Section("world");
  world.Get("origin_lat_deg", &origin.lat_deg);
  world.Get("origin_lon_deg", &origin.lon_deg);
  world.Get("origin_alt_m", &origin.alt_m);
  const Camera camera = LoadCameraYaml(flight + "/camera.yaml");
  const GroundPlane plane;  // flat ground at the ENU origin
  const LocalEnu enu(origin);
  const UtmProjection utm = UtmProjection::ForFirstFix(origin.lat_deg, origin.lon_deg);

  // Native GSD: median height / f; the tile-grid level nearest to it (log scale).
  std::vector<double> gsd;
  const double f = 0.5 * (camera.fx() + camera.fy());
  for (const auto& [t, pose] : poses) gsd.push_back(plane.normal_in_enu.dot(pose.translation) / f);
  const double native_gsd = Quantile(gsd, 0.5);
  const TileGrid grid;
  const int level = std::max(0, static_cast<int>(std::lround(std::log2(native_gsd / grid.GsdM(0)))));
  const MapPixelGrid pixels{grid.GsdM(level)};
  const Orthorectifier ortho(camera, enu, utm, pixels, plane, OrthoOptions());
  KeyframeWeightOptions weight_options;
  weight_options.gsd_ref_m = pixels.gsd_m;

  std::unique_ptr<FrameSource> source = OpenFrameSource(flight, FrameSourceOptions());
  Frame frame;
  int n = 0, rejected = 0;
  double max_weight = 0;
  std::vector<double> rectify_ms, patch_mpx;
  while ((max_keyframes <= 0 || n < max_keyframes) && source->Next(&frame)) {
    const auto it = poses.find(frame.t_v_ns);
    if (it == poses.end()) continue;
    const auto t0 = Clock::now();
    const double height = plane.normal_in_enu.dot(it->second.translation);
    const cv::Mat source_weight =
        KeyframeWeight(frame.image.size(), camera.K(), it->second.rotation.toRotationMatrix(), height, weight_options);
    const OrthoPatch patch = ortho.Rectify(frame.image, it->second, &source_weight);
    rectify_ms.push_back(Ms(t0, Clock::now()));
    if (!patch.rejected.empty()) {
      ++rejected;
      continue;
    }
    double lo = 0, hi = 0;
    cv::minMaxLoc(patch.weight, &lo, &hi);
    max_weight = std::max(max_weight, hi);
    patch_mpx.push_back(static_cast<double>(patch.bgr.total()) * 1e-6);
    WritePatch(PatchPath(out_dir, n++), patch);
  }
  std::ofstream index(out_dir + "/index.txt");
  index << "count " << n << "\nepsg " << utm.epsg() << "\nlevel " << level << "\ngsd_m " << pixels.gsd_m
        << "\nmax_weight " << max_weight << "\ntruth " << fs::absolute(flight + "/truth/ortho.tif").string()
        << "\nframe_w " << frame.image.cols << "\nframe_h " << frame.image.rows << "\n";
  Say("keyframes", n);
  Say("rejected", rejected);
  Say("frame_size", std::to_string(frame.image.cols) + "x" + std::to_string(frame.image.rows));
  Say("native_gsd_m", native_gsd);
  Say("level", level);
  Say("mosaic_gsd_m", pixels.gsd_m);
  Say("patch_mpx_median", Quantile(patch_mpx, 0.5));
  Say("rectify_ms_median", Quantile(rectify_ms, 0.5));
  return n > 0 ? 0 : 1;
}

// ---- shared by the blend modes ------------------------------------------------------------

struct Setup {
  std::string patches, out_dir, truth;
  int count = 0, epsg = 0;
  double gsd_m = 0, max_weight = 1;
};

Setup LoadSetup(const std::string& patches, const std::string& out_dir) {
  const auto kv = ReadIndex(patches);
  Setup s;
  s.patches = patches;
  s.out_dir = out_dir;
  s.truth = kv.at("truth");
  s.count = std::stoi(kv.at("count"));
  s.epsg = std::stoi(kv.at("epsg"));
  s.gsd_m = std::stod(kv.at("gsd_m"));
  s.max_weight = std::stod(kv.at("max_weight"));
  fs::create_directories(out_dir);
  return s;
}

// Writes a BGRA mosaic whose pixel (0, 0) is global mosaic pixel `origin_px` and evaluates it.
void WriteAndEvaluate(const Setup& s, const std::string& name, const cv::Mat& bgra, cv::Point origin_px) {
  const RasterGrid grid{s.epsg, origin_px.x * s.gsd_m, -origin_px.y * s.gsd_m, s.gsd_m, bgra.cols, bgra.rows};
  const std::string path = s.out_dir + "/" + name + ".tif";
  WriteGeoTiff(path, bgra, grid);
  cv::setNumThreads(-1);  // evaluation is not timed
  MosaicEvalOptions options;
  options.tile_size_px = kTilePx;  // both rasters are aligned to the 256-px tile grid
  const MosaicEval e = EvaluateMosaic(path, s.truth, options);
  Say("mosaic", path);
  Say("mosaic_px", std::to_string(bgra.cols) + "x" + std::to_string(bgra.rows));
  Say("psnr_db", e.psnr_db);
  Say("ssim", e.ssim);
  Say("seam_score", e.seam_score);
  Say("coverage", e.coverage_fraction);
  Say("abs_shift_m", e.abs_shift_m);
  std::printf("bench: eval %s\n", e.BriefReport().c_str());
}

cv::Rect AlignOut(const cv::Rect& r, int a) {
  auto down = [a](int v) { return static_cast<int>(std::floor(static_cast<double>(v) / a)) * a; };
  const int x0 = down(r.x), y0 = down(r.y);
  const int x1 = down(r.x + r.width + a - 1), y1 = down(r.y + r.height + a - 1);
  return cv::Rect(x0, y0, x1 - x0, y1 - y0);
}

// ---- orthofuse ---------------------------------------------------------------------------

int RunOrthofuse(const Setup& s, int memory_budget_mb, bool keep_keyframes, const std::string& name) {
  cv::setNumThreads(1);
  TiledBlender::Options options;
  if (memory_budget_mb > 0) options.memory_budget_mb = memory_budget_mb;
  options.keep_keyframes = keep_keyframes;  // false: no re-blend cache (as `orthofuse map`)
  options.tile.num_bands = kNumBands;
  options.tile.tile_size_px = kTilePx;
  TiledBlender blender(options);
  std::map<TileKey, cv::Mat> mosaic;  // the up-to-date mosaic: every collapsed tile
  std::vector<double> step_ms, add_ms, cpu_ms, dirty;
  for (int i = 0; i < s.count; ++i) {
    const Patch p = ReadPatch(PatchPath(s.patches, i));  // not timed
    const double c0 = ThreadCpuMs();
    const auto t0 = Clock::now();
    blender.AddKeyframe(i, p.bgr, p.weight, p.offset);
    const auto t1 = Clock::now();
    const std::vector<TileKey> keys = blender.TakeDirtyTiles();
    for (const TileKey& key : keys) mosaic[key] = blender.CollapseTile(key.col, key.row);
    benchmark::ClobberMemory();
    step_ms.push_back(Ms(t0, Clock::now()));
    cpu_ms.push_back(ThreadCpuMs() - c0);
    add_ms.push_back(Ms(t0, t1));
    dirty.push_back(static_cast<double>(keys.size()));
  }
  const double rss = PeakRssMb();
  Say("threads", 1);
  Say("keyframes", s.count);
  Say("step_ms_median", Quantile(step_ms, 0.5));
  Say("step_ms_p90", Quantile(step_ms, 0.9));
  Say("step_ms_max", Quantile(step_ms, 1.0));
  Say("add_ms_median", Quantile(add_ms, 0.5));  // AddKeyframe alone; the rest is collapse
  Say("step_cpu_ms_median", Quantile(cpu_ms, 0.5));  // thread CPU time of the same steps
  Say("total_s", Sum(step_ms) / 1000);
  Say("dirty_tiles_median", Quantile(dirty, 0.5));
  Say("tiles", static_cast<double>(blender.num_tiles()));
  Say("peak_rss_mb", rss);
  Say("memory_budget_mb", options.memory_budget_mb);  // default 1024, as `orthofuse map` uses
  Say("keep_keyframes", keep_keyframes ? 1 : 0);
  Say("keyframes_spilled", static_cast<double>(blender.keyframe_stats().spilled));
  Say("tiles_spilled", static_cast<double>(blender.tile_stats().spilled));
  std::printf("bench: memory %s\n", blender.MemoryReport().c_str());
  // Assemble the collapsed tiles into one raster (the VRT would read the same pixels).
  int c0 = 1 << 30, r0 = 1 << 30, c1 = -(1 << 30), r1 = -(1 << 30);
  for (const auto& [key, tile] : mosaic) {
    c0 = std::min(c0, key.col), r0 = std::min(r0, key.row);
    c1 = std::max(c1, key.col), r1 = std::max(r1, key.row);
  }
  cv::Mat bgra((r1 - r0 + 1) * kTilePx, (c1 - c0 + 1) * kTilePx, CV_8UC4, cv::Scalar::all(0));
  for (const auto& [key, tile] : mosaic)
    tile.copyTo(bgra(cv::Rect((key.col - c0) * kTilePx, (key.row - r0) * kTilePx, kTilePx, kTilePx)));
  WriteAndEvaluate(s, name, bgra, cv::Point(c0 * kTilePx, r0 * kTilePx));
  return 0;
}

// ---- OpenCV ------------------------------------------------------------------------------

// OpenCV's num_bands counts Laplacian levels and adds the residual (num_bands + 1 pyramid
// levels); orthofuse's kNumBands counts all levels. Same pyramid depth (coarsest 2^(B-1)):
constexpr int kOpenCvBands = kNumBands - 1;

struct CvPatch {
  cv::Mat bgr;   // CV_8UC3
  cv::Mat mask;  // CV_8U: the orthofuse weight scaled by 255 / (max weight of the flight)
  cv::Point tl;
};

CvPatch ToCv(const Patch& p, double max_weight) {
  CvPatch c;
  c.bgr = p.bgr;
  p.weight.convertTo(c.mask, CV_8U, 255.0 / max_weight);  // MultiBandBlender: weight = mask / 255
  c.tl = p.offset;
  return c;
}

cv::Rect Union(const std::vector<CvPatch>& patches, size_t k) {
  cv::Rect r(patches[0].tl, patches[0].bgr.size());
  for (size_t i = 1; i < k; ++i) r |= cv::Rect(patches[i].tl, patches[i].bgr.size());
  return AlignOut(r, kTilePx);
}

// Up-to-date mosaic of canvas `roi` from a fresh MultiBandBlender fed by `next` until it
// returns false; BGRA (alpha = dst_mask) into *bgra when not null.
template <typename Next>
void BlendOpenCv(const cv::Rect& roi, Next next, cv::Mat* bgra, double* feed_ms = nullptr) {
  cv::detail::MultiBandBlender blender(false, kOpenCvBands, CV_32F);
  blender.prepare(roi);
  const auto f0 = Clock::now();
  CvPatch p;
  while (next(&p)) blender.feed(p.bgr, p.mask, p.tl);
  if (feed_ms) *feed_ms = Ms(f0, Clock::now());
  cv::Mat dst, dst_mask, bgr8;
  blender.blend(dst, dst_mask);
  dst.convertTo(bgr8, CV_8U);
  benchmark::DoNotOptimize(bgr8.data);
  if (bgra) {
    cv::Mat out;
    const cv::Mat channels[] = {bgr8, dst_mask};
    cv::merge(channels, 2, out);
    *bgra = out;
  }
}

void SayRoi(const cv::Rect& roi) { Say("canvas_px", std::to_string(roi.width) + "x" + std::to_string(roi.height)); }

int RunOpenCvBatch(const Setup& s) {
  cv::setNumThreads(1);
  cv::ocl::setUseOpenCL(false);
  // The canvas from the patch headers (streaming: each patch is read, fed and dropped).
  cv::Rect roi;
  for (int i = 0; i < s.count; ++i) {
    std::ifstream in(PatchPath(s.patches, i), std::ios::binary);
    int32_t h[4] = {0, 0, 0, 0};
    in.read(reinterpret_cast<char*>(h), sizeof(h));
    const cv::Rect r(h[2], h[3], h[0], h[1]);
    roi = i == 0 ? r : (roi | r);
  }
  roi = AlignOut(roi, kTilePx);
  double read_ms = 0;
  int i = 0;
  cv::Mat bgra;
  const auto t0 = Clock::now();
  BlendOpenCv(roi, [&](CvPatch* p) {
    if (i == s.count) return false;
    const auto r0 = Clock::now();
    *p = ToCv(ReadPatch(PatchPath(s.patches, i++)), s.max_weight);  // reading is not timed
    read_ms += Ms(r0, Clock::now());
    return true;
  }, &bgra);
  const double batch_ms = Ms(t0, Clock::now()) - read_ms;
  const double rss = PeakRssMb();
  Say("threads", 1);
  Say("keyframes", s.count);
  SayRoi(roi);
  Say("batch_s", batch_ms / 1000);
  Say("peak_rss_mb", rss);
  WriteAndEvaluate(s, "opencv_batch", bgra, roi.tl());
  return 0;
}

int RunOpenCvIncremental(const Setup& s, std::vector<int> ks) {
  cv::setNumThreads(1);
  cv::ocl::setUseOpenCL(false);
  std::vector<CvPatch> patches;  // a re-blend needs every patch so far: keep them all
  for (int i = 0; i < s.count; ++i) patches.push_back(ToCv(ReadPatch(PatchPath(s.patches, i)), s.max_weight));
  if (ks.empty())
    for (int k = 1; k <= s.count; ++k) ks.push_back(k);
  for (int& k : ks) k = std::min(k, s.count);
  ks.erase(std::unique(ks.begin(), ks.end()), ks.end());
  std::vector<double> step_ms;
  for (int k : ks) {
    const cv::Rect roi = Union(patches, static_cast<size_t>(k));
    int i = 0;
    double feed_ms = 0;
    const auto t0 = Clock::now();
    BlendOpenCv(roi, [&](CvPatch* p) { return i < k ? (*p = patches[i++], true) : false; }, nullptr, &feed_ms);
    step_ms.push_back(Ms(t0, Clock::now()));
    std::printf("bench: step k=%d canvas=%dx%d ms=%.1f feed_ms=%.1f\n", k, roi.width, roi.height, step_ms.back(),
                feed_ms);
    std::fflush(stdout);
  }
  // Every step 1..count: measured, or linearly interpolated in k between measured steps.
  std::vector<double> all;
  for (int k = 1; k <= s.count; ++k) {
    size_t j = 0;
    while (j + 1 < ks.size() && ks[j + 1] < k) ++j;
    if (k <= ks.front()) {
      all.push_back(step_ms.front());
    } else if (j + 1 >= ks.size()) {
      all.push_back(step_ms.back());
    } else {
      const double a = static_cast<double>(k - ks[j]) / (ks[j + 1] - ks[j]);
      all.push_back(step_ms[j] * (1 - a) + step_ms[j + 1] * a);
    }
  }
  const double rss = PeakRssMb();
  Say("threads", 1);
  Say("keyframes", s.count);
  Say("steps_measured", static_cast<double>(ks.size()));
  Say("interpolated", ks.size() < static_cast<size_t>(s.count) ? "yes" : "no");
  Say("step_ms_median", Quantile(all, 0.5));
  Say("step_ms_p90", Quantile(all, 0.9));
  Say("step_ms_last", step_ms.back());
  Say("total_s", Sum(all) / 1000);
  Say("peak_rss_mb", rss);
  return 0;
}

// ---- orthofuse-repeat: the same keyframes blended REPS times, min CPU per keyframe --------
// Keyframes FIRST..FIRST+N-1 are read into memory once; each repetition blends them into a
// fresh TiledBlender (keep_keyframes off, default budget) and collapses the dirty tiles. Per
// keyframe the least thread CPU time over the repetitions is kept: on this shared machine
// other processes only ever add to a step, so the minimum is the figure least disturbed by
// them (compare two builds with it; the first keyframe of each repetition creates all its
// tiles). The first repetition is also the process's cold start (buffers and pages touched
// for the first time); cpu_ms_median_all, the median over every step, includes it.
// BENCH_VERBOSE=1 prints every step with its page faults.
int RunOrthofuseRepeat(const std::string& patches, int first, int n, int reps) {
  cv::setNumThreads(1);
  std::vector<Patch> in;
  for (int i = first; i < first + n; ++i) in.push_back(ReadPatch(PatchPath(patches, i)));
  std::vector<double> best(in.size(), 1e30), all;
  const bool verbose = std::getenv("BENCH_VERBOSE") != nullptr;  // every step of every repetition
  for (int r = 0; r < reps; ++r) {
    TiledBlender::Options options;
    options.keep_keyframes = false;
    options.tile.num_bands = kNumBands;
    options.tile.tile_size_px = kTilePx;
    TiledBlender blender(options);
    std::map<TileKey, cv::Mat> mosaic;
    for (size_t i = 0; i < in.size(); ++i) {
      rusage ru0{}, ru1{};
      getrusage(RUSAGE_THREAD, &ru0);
      const double c0 = ThreadCpuMs();
      blender.AddKeyframe(static_cast<int64_t>(i), in[i].bgr, in[i].weight, in[i].offset);
      for (const TileKey& key : blender.TakeDirtyTiles()) mosaic[key] = blender.CollapseTile(key.col, key.row);
      benchmark::ClobberMemory();
      const double ms = ThreadCpuMs() - c0;
      best[i] = std::min(best[i], ms);
      all.push_back(ms);
      getrusage(RUSAGE_THREAD, &ru1);
      if (verbose) {
        std::printf("bench: rep %d keyframe %d cpu_ms=%.1f page_faults=%ld\n", r, first + static_cast<int>(i),
                    ms, ru1.ru_minflt - ru0.ru_minflt);
      }
    }
  }
  for (size_t i = 0; i < in.size(); ++i) {
    std::printf("bench: keyframe %d min_cpu_ms=%.1f patch=%dx%d\n", first + static_cast<int>(i), best[i],
                in[i].bgr.cols, in[i].bgr.rows);
  }
  Say("keyframes", static_cast<double>(in.size()));
  Say("reps", reps);
  Say("min_cpu_ms_median", Quantile(best, 0.5));  // per keyframe: min over the repetitions
  Say("min_cpu_ms_mean", Sum(best) / static_cast<double>(best.size()));
  Say("cpu_ms_median_all", Quantile(all, 0.5));  // over every keyframe of every repetition
  return 0;
}

std::vector<int> ParseKs(const std::string& text) {
  std::vector<int> ks;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) ks.push_back(std::stoi(item));
  std::sort(ks.begin(), ks.end());
  return ks;
}

int Main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "prepare" && argc >= 4) return RunPrepare(argv[2], argv[3], argc > 4 ? std::stoi(argv[4]) : 0);
  if (argc >= 4 && mode == "orthofuse") {
    const int budget = argc > 4 ? std::stoi(argv[4]) : 0;
    const bool keep = argc > 5 ? std::string(argv[5]) != "nokeep" : true;
    const std::string name = std::string("orthofuse") + (budget > 0 ? "_" + std::to_string(budget) : "") +
                             (keep ? "" : "_nokeep");
    return RunOrthofuse(LoadSetup(argv[2], argv[3]), budget, keep, name);
  }
  if (argc >= 3 && mode == "orthofuse-repeat") {
    return RunOrthofuseRepeat(argv[2], argc > 3 ? std::stoi(argv[3]) : 10, argc > 4 ? std::stoi(argv[4]) : 12,
                              argc > 5 ? std::stoi(argv[5]) : 3);
  }
  if (argc >= 4 && mode == "opencv-batch") return RunOpenCvBatch(LoadSetup(argv[2], argv[3]));
  if (argc >= 4 && mode == "opencv-incremental")
    return RunOpenCvIncremental(LoadSetup(argv[2], argv[3]), argc > 4 ? ParseKs(argv[4]) : std::vector<int>());
  std::fprintf(stderr,
               "usage: blender_benchmark prepare FLIGHT PATCHES [max_keyframes]\n"
               "       blender_benchmark orthofuse PATCHES OUT_DIR [memory_budget_mb [nokeep]]\n"
               "       blender_benchmark orthofuse-repeat PATCHES [first [count [reps]]]\n"
               "       blender_benchmark opencv-batch PATCHES OUT_DIR\n"
               "       blender_benchmark opencv-incremental PATCHES OUT_DIR [k1,k2,...]\n");
  return 2;
}

}  // namespace
}  // namespace orthofuse

int main(int argc, char** argv) {
  try {
    return orthofuse::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "blender_benchmark: %s\n", e.what());
    return 1;
  }
}
