// `orthofuse run` on a photo folder: align (self-calibrating), select, blend (see photo_run.h).
#include "app/photo_run.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "app/pair_shift.h"
#include "app/session_files.h"
#include "blender/mosaic_session.h"
#include "blender/tile_grid.h"
#include "core/bounded_queue.h"
#include "core/camera_io.h"
#include "core/exif_camera.h"
#include "core/frame_source.h"
#include "core/ground_plane.h"
#include "core/height_grid.h"
#include "core/image_metadata.h"
#include "core/median.h"
#include "core/photo_aligner.h"
#include "core/photo_selection.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

// Peak resident set (VmHWM), MiB; 0 where /proc is not there.
double PeakRssMb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return 0;
}

// One photo of the folder as the aligner got it.
struct PhotoEntry {
  int64_t index = 0;  // frame index in the source
  std::string name;
  TimestampNs t_ns = 0;
};

// The start camera: --camera / camera.yaml / a profile as the summary found it; when it came
// from one photo's EXIF, from the EXIF of a photo of the folder's most common size instead
// (the first photo may be a smaller one).
Camera StartCamera(const std::string& folder, const InputSummary& summary, std::string* rule) {
  *rule = summary.camera_rule;
  if (summary.camera_rule.rfind("EXIF", 0) != 0) return *summary.camera;
  std::map<std::pair<int, int>, std::string> first_of_size;
  std::map<std::pair<int, int>, int> count;
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(folder)) {
    if (e.is_regular_file() && IsJpegPath(e.path().string())) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  for (const std::string& f : files) {
    try {
      const ImageMetadata md = ReadImageMetadata(f);
      const std::pair<int, int> size{md.width_px, md.height_px};
      if (!count[size]++) first_of_size[size] = f;
    } catch (const InputError&) {
    }
  }
  const auto most = std::max_element(count.begin(), count.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
  if (most == count.end() || (most->first.first == summary.camera->width() && most->first.second == summary.camera->height()))
    return *summary.camera;
  const ExifCamera c = CameraFromExif(ReadImageMetadata(first_of_size[most->first]));
  *rule = c.rule + " (" + fs::path(first_of_size[most->first]).filename().string() + ", the folder's most common size)";
  return c.camera;
}

// The fix of a photo: by file name (the photos' EXIF), else, for a separate log, the
// nearest in time within 1 s.
const GpsFix* FixFor(const GpsLog& log, const std::map<std::string, const GpsFix*>& by_name, const Frame& frame) {
  const auto it = by_name.find(fs::path(frame.name).filename().string());
  if (it != by_name.end()) return it->second;
  if (!by_name.empty()) return nullptr;  // the photos' own fixes: this one has none
  const GpsFix* best = nullptr;
  for (const GpsFix& f : log.fixes) {
    const double dt = std::abs(NsToSeconds(f.t_g_ns - frame.t_v_ns));
    if (dt <= 1.0 && (best == nullptr || dt < std::abs(NsToSeconds(best->t_g_ns - frame.t_v_ns)))) best = &f;
  }
  return best;
}

// First pass: every photo's features into the aligner.
std::vector<PhotoEntry> AddPhotos(const RunArgs& args, const AppConfig& config, const GpsLog& log, const LocalEnu& enu,
                                  PhotoAligner* aligner, std::vector<PhotoPrior>* priors, int* read) {
  std::map<std::string, const GpsFix*> by_name;
  for (const GpsFix& f : log.fixes) {
    if (!f.source_name.empty()) by_name[fs::path(f.source_name).filename().string()] = &f;
  }
  std::unique_ptr<FrameSource> source = OpenFrameSource(args.input, config.frames);
  const int64_t total = source->Info().frame_count;
  std::vector<PhotoEntry> entries;
  Frame frame;
  while ((args.max_frames < 0 || *read < args.max_frames) && source->Next(&frame)) {
    ++*read;
    const GpsFix* fix = FixFor(log, by_name, frame);
    const std::string name = fs::path(frame.name).filename().string();
    PhotoPrior prior;
    prior.id = static_cast<int64_t>(entries.size());
    prior.name = name;
    prior.t_s = NsToSeconds(frame.t_v_ns);
    if (fix == nullptr || !std::isfinite(fix->lat_deg) || !std::isfinite(fix->lon_deg)) {
      std::printf("run: %s: no GPS fix for this photo; it is placed by the images alone\n", name.c_str());
      prior.has_fix = false;
    } else {
      prior.position = enu.Forward(Geodetic{fix->lat_deg, fix->lon_deg, std::isfinite(fix->alt_m) ? fix->alt_m : 0.0});
      prior.sigma_h_m = fix->hacc_m.value_or(config.sync.default_hacc_m);
      prior.sigma_v_m = fix->vacc_m.value_or(config.sync.default_vacc_m);
      if (fix->gimbal_ypr_deg) prior.world_from_cam_rotation = EnuFromCameraDjiGimbal(*fix->gimbal_ypr_deg);
    }
    if (!aligner->AddPhoto(frame.image, prior)) {
      std::printf("run: %s: %dx%d, not the camera's aspect ratio; skipped\n", name.c_str(), frame.image.cols, frame.image.rows);
      continue;
    }
    priors->push_back(prior);
    entries.push_back(PhotoEntry{frame.index, name, frame.t_v_ns});
    if (*read % 20 == 0) {
      std::printf("run: features of photo %d/%lld\n", *read, static_cast<long long>(total));
      std::fflush(stdout);
    }
  }
  return entries;
}

// The ground model from the aligned points of the photos to blend: a robust plane and the
// height grid over it.
HeightGrid GroundFrom(const PhotoAlignment& a, const PhotoSelection& sel) {
  std::vector<Eigen::Vector3d> points;
  for (size_t i = 0; i < a.photos.size(); ++i) {
    if (sel.choices[i].blend && a.photos[i].aligned) points.insert(points.end(), a.points[i].begin(), a.points[i].end());
  }
  GroundPlane plane;
  plane.point_in_enu = Eigen::Vector3d(0, 0, sel.ground_z_m);
  PlaneFitOptions plane_options;
  plane_options.inlier_threshold_m = 2.0;
  PlaneFitSummary plane_summary;
  FitGroundPlane(points, plane_options, &plane, &plane_summary);
  HeightGridOptions grid_options;
  grid_options.cell_m = 10.0;
  HeightGrid ground(plane, grid_options);
  ground.AddPoints(points);
  return ground;
}

void WritePhotosCsv(const std::string& path, const PhotoAlignment& a, const PhotoSelection& sel) {
  std::ofstream out(path);
  out << "name,id,aligned,group,in_mosaic,reason,gps_de_m,gps_dn_m,gps_du_m,gps_weight,height_m,off_nadir_deg\n";
  char buf[256];
  for (size_t i = 0; i < a.photos.size(); ++i) {
    const AlignedPhoto& p = a.photos[i];
    const PhotoChoice& c = sel.choices[i];
    std::snprintf(buf, sizeof(buf), ",%lld,%d,%d,%d,", static_cast<long long>(p.id), p.aligned ? 1 : 0, p.group,
                  c.blend ? 1 : 0);
    out << c.name << buf << '"' << c.reason << '"';
    std::snprintf(buf, sizeof(buf), ",%.3f,%.3f,%.3f,%.3f,%.2f,%.2f\n", p.gps_residual_m.x(), p.gps_residual_m.y(),
                  p.gps_residual_m.z(), p.gps_weight, c.height_m, c.off_nadir_deg);
    out << buf;
  }
  if (!out) throw InputError(path, "write failed");
}

// sync.json of a photo session: the photos carry their own fixes (t_vg known, 0), and the
// figures of the alignment (the same keys as the SLAM path's where they mean the same).
void WritePhotoSyncJson(const std::string& path, const PhotoAlignment& a, const PhotoSelection& sel,
                        const PhotoRunStats& st, double shift_p90_px, int shift_pairs) {
  std::ofstream out(path);
  char buf[2048];
  std::snprintf(buf, sizeof(buf),
                "{\n  \"source\": \"photos\",\n  \"t_vg_s\": 0,\n  \"t_vg_sigma_s\": 0,\n  \"t_vg_known\": true,\n"
                "  \"photos\": %d,\n  \"photos_aligned\": %d,\n  \"photos_in_mosaic\": %d,\n  \"groups\": %d,\n"
                "  \"without_fix\": %d,\n  \"gps_outliers\": %d,\n  \"residual_rms_m\": %.4f,\n"
                "  \"residual_inlier_rms_m\": %.4f,\n  \"reprojection_rms_px\": %.4f,\n"
                "  \"survey_height_m\": %.3f,\n  \"neighbour_shift_median_px\": %.3f,\n"
                "  \"neighbour_shift_p90_px\": %.3f,\n  \"neighbour_shift_pairs\": %d,\n",
                a.summary.photos, a.summary.photos_aligned, st.photos_in_mosaic, a.summary.groups, a.summary.without_fix,
                a.summary.gps_outliers, a.summary.prior_rms_m, a.summary.prior_inlier_rms_m, a.summary.final_rms_photo_px,
                sel.survey_height_m, st.median_neighbour_shift_px, shift_p90_px, shift_pairs);
  out << buf << "  \"left_out\": {";
  bool first = true;
  for (const auto& [why, count] : sel.left_out) {
    out << (first ? "" : ", ") << '"' << why << "\": " << count;
    first = false;
  }
  std::snprintf(buf, sizeof(buf),
                "},\n  \"camera\": \"%s\",\n  \"align_s\": %.2f,\n  \"blend_s\": %.2f,\n  \"total_s\": %.2f,\n"
                "  \"peak_rss_mb\": %.0f\n}\n",
                a.summary.calibration.c_str(), st.align_s, st.blend_s, st.total_s, st.peak_rss_mb);
  out << buf;
  if (!out) throw InputError(path, "write failed");
}

}  // namespace

namespace {

// Second pass: the photos to blend, decoded (and resized to the mosaic camera's size) on a
// second thread, two ahead, while this one blends. Returns the photos blended.
int BlendPhotos(const RunArgs& args, const AppConfig& config, const std::vector<PhotoEntry>& entries,
                const PhotoAlignment& a, const PhotoSelection& sel, MosaicSession* session, const Camera& camera,
                std::vector<double>* shifts_px) {
  std::map<int64_t, size_t> by_index;
  for (size_t i = 0; i < entries.size(); ++i) {
    if (sel.choices[i].blend) by_index[entries[i].index] = i;
  }
  // Capacity 2: one photo being blended, two decoded ahead (~7 MB each at 1800 x 1350).
  BoundedQueue<std::pair<size_t, cv::Mat>> queue(2);
  std::string reader_error;
  std::thread reader([&] {
    try {
      std::unique_ptr<FrameSource> source = OpenFrameSource(args.input, config.frames);
      Frame frame;
      size_t left = by_index.size();
      while (left > 0 && source->Next(&frame)) {
        const auto it = by_index.find(frame.index);
        if (it == by_index.end()) continue;
        cv::Mat image = frame.image;
        if (image.cols != camera.width() || image.rows != camera.height()) {
          cv::resize(frame.image, image, cv::Size(camera.width(), camera.height()), 0, 0, cv::INTER_LINEAR);
        }
        --left;
        if (!queue.Push({it->second, image.clone()})) break;
      }
    } catch (const std::exception& e) {
      reader_error = e.what();
    }
    queue.Close();
  });
  OrthoPatch previous;
  int blended = 0;
  while (std::optional<std::pair<size_t, cv::Mat>> job = queue.Pop()) {
    const size_t i = job->first;
    const KeyframeReport r = session->AddKeyframe(a.photos[i].id, job->second, a.photos[i].world_from_cam);
    if (r.status != KeyframeReport::Status::kBlended) {
      std::printf("run: %s: not blended: %s\n", entries[i].name.c_str(), r.reason.c_str());
      continue;
    }
    ++blended;
    double shift = 0;
    if (args.check_alignment && !previous.bgr.empty() && PairShift(previous, r.patch, &shift)) shifts_px->push_back(shift);
    if (args.check_alignment) previous = r.patch;
    if (blended % 25 == 0) {
      std::printf("run: %d/%zu photos blended, %zu tiles\n", blended, by_index.size(), session->num_tiles());
      std::fflush(stdout);
    }
  }
  reader.join();
  if (!reader_error.empty()) throw InputError(args.input, "reading the photos again: " + reader_error);
  session->Flush();
  return blended;
}

}  // namespace

int RunPhotoFolder(const RunArgs& args, const AppConfig& config, const InputSummary& summary, const GpsLog& log,
                   const LocalEnu& enu, int epsg, PhotoRunStats* stats) {
  const auto t0 = Clock::now();
  PhotoRunStats local;
  PhotoRunStats& st = stats ? *stats : local;
  const Camera start = StartCamera(args.input, summary, &st.camera_rule);
  std::printf("run: start camera %dx%d, f %.1f px: %s\n", start.width(), start.height(), start.fx(), st.camera_rule.c_str());
  PhotoAlignerOptions options;
  PhotoAligner aligner(start, options);
  std::vector<PhotoPrior> priors;
  const std::vector<PhotoEntry> entries = AddPhotos(args, config, log, enu, &aligner, &priors, &st.photos_read);
  std::printf("run: aligning %d photos\n", aligner.num_photos());
  std::fflush(stdout);
  const PhotoAlignment a = aligner.Solve();
  std::printf("run: photos: %s\n", a.summary.BriefReport().c_str());
  const PhotoSelection sel = SelectPhotos(a, priors, PhotoSelectionOptions());
  std::printf("run: %s\n", sel.BriefReport().c_str());
  for (const PhotoChoice& c : sel.choices) {
    if (!c.blend) std::printf("run:   %s left out: %s\n", c.name.c_str(), c.reason.c_str());
  }
  st.align_s = Seconds(t0);
  st.photos_aligned = a.summary.photos_aligned;
  st.left_out = sel.left_out;
  st.reprojection_rms_px = a.summary.final_rms_photo_px;
  st.gps_residual_rms_m = a.summary.prior_rms_m;
  st.gps_inlier_rms_m = a.summary.prior_inlier_rms_m;

  // The mosaic camera: the calibrated one at the most common photo size.
  std::map<std::pair<int, int>, int> sizes;
  for (const AlignedPhoto& p : a.photos) ++sizes[{p.width, p.height}];
  const auto common = std::max_element(sizes.begin(), sizes.end(), [](const auto& x, const auto& y) { return x.second < y.second; });
  const Camera camera = common == sizes.end() ? a.camera : a.camera.Scaled(common->first.first, common->first.second);
  WriteCameraYaml(camera, args.out_dir + "/camera.yaml");
  st.camera_text = camera.name() + ": " + a.summary.calibration;

  const HeightGrid ground = GroundFrom(a, sel);
  std::vector<double> gsd;
  for (size_t i = 0; i < a.photos.size(); ++i) {
    if (sel.choices[i].blend) gsd.push_back(ground.fallback().DistanceTo(a.photos[i].world_from_cam.translation) / camera.fx());
  }
  const TileGrid grid;
  MosaicSession::Options so;
  st.gsd_m = args.gsd_m > 0 ? args.gsd_m : (gsd.empty() ? 0.1 : Median(gsd));
  so.level = st.level = grid.LevelForGsd(st.gsd_m);
  so.num_bands = config.blender.num_bands;
  so.memory_budget_mb = config.blender.memory_budget_mb;
  so.gain.enabled = config.blender.gain_compensation;
  so.ortho.max_view_angle_deg = config.blender.max_view_angle_deg;
  so.enable_reblend = false;  // the poses are final: nothing of a photo is kept once blended
  MosaicSession session(args.out_dir, camera, enu, epsg, grid, ground, so);
  std::printf("run: ground %s; mosaic level %d (%.3f m/px), EPSG:%d\n", ground.BriefReport().c_str(), so.level,
              grid.GsdM(so.level), epsg);
  std::fflush(stdout);
  const auto t_blend = Clock::now();
  std::vector<double> shifts;
  st.photos_in_mosaic = BlendPhotos(args, config, entries, a, sel, &session, camera, &shifts);
  st.blend_s = Seconds(t_blend);

  // keyframes.csv: every photo with a pose worth a row (aligned, or blended from its metadata).
  std::vector<std::pair<TimestampNs, Rigid3d>> rows;
  for (size_t i = 0; i < entries.size(); ++i) {
    if (a.photos[i].aligned || sel.choices[i].blend) rows.push_back({entries[i].t_ns, a.photos[i].world_from_cam});
  }
  WriteKeyframesCsv(args.out_dir + "/keyframes.csv", rows, enu);
  WritePhotosCsv(args.out_dir + "/photos.csv", a, sel);
  st.total_s = Seconds(t0);
  st.peak_rss_mb = PeakRssMb();
  double p90 = -1, worst = -1;
  if (!shifts.empty()) {
    std::vector<double> sorted = shifts;
    std::sort(sorted.begin(), sorted.end());
    st.median_neighbour_shift_px = sorted[sorted.size() / 2];
    p90 = sorted[sorted.size() * 9 / 10];
    worst = sorted.back();
    std::printf("run: neighbouring photos line up to median %.2f px, p90 %.2f px, max %.2f px over %zu pairs\n",
                st.median_neighbour_shift_px, p90, worst, shifts.size());
  }
  WritePhotoSyncJson(args.out_dir + "/sync.json", a, sel, st, p90, static_cast<int>(shifts.size()));
  std::printf("run: mosaic: %s\n", session.summary().BriefReport().c_str());
  std::printf("run: %d photos in %.1f s (%.2f s per photo: align %.1f s, blend %.1f s), %d in the mosaic, peak RSS %.0f MB\n",
              st.photos_read, st.total_s, st.total_s / std::max(1, st.photos_read), st.align_s, st.blend_s,
              st.photos_in_mosaic, st.peak_rss_mb);
  std::printf("run: session in %s (mosaic.vrt, tiles/, keyframes.csv, camera.yaml, photos.csv)\n", args.out_dir.c_str());
  return st.photos_in_mosaic > 0 ? 0 : 1;
}

}  // namespace orthofuse
