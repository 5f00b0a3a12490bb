#include "app/pipeline/input_summary.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "core/geometry/camera_io.h"
#include "core/sources/image_metadata.h"
#include "core/base/median.h"
#include "core/sources/npu_dataset.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_log.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string Format(const char* fmt, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof(buf), fmt, a, b, c, d);
  return buf;
}

// "lat a .. b, lon c .. d (W x H m), UTM zone 49N (EPSG:32649)" for a set of positions.
std::string BoundsText(const std::vector<LatLon>& points) {
  if (points.empty()) return "none";
  double lat0 = 90, lat1 = -90, lon0 = 180, lon1 = -180;
  for (const LatLon& p : points) {
    lat0 = std::min(lat0, p.lat_deg), lat1 = std::max(lat1, p.lat_deg);
    lon0 = std::min(lon0, p.lon_deg), lon1 = std::max(lon1, p.lon_deg);
  }
  std::string text = Format("lat %.6f .. %.6f, lon %.6f .. %.6f", lat0, lat1, lon0, lon1);
  try {
    const UtmProjection utm = UtmProjection::ForFirstFix(points.front().lat_deg, points.front().lon_deg);
    Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18), en;
    for (const LatLon& p : points) {
      if (utm.TryForward(p, &en)) lo = lo.cwiseMin(en), hi = hi.cwiseMax(en);
    }
    text += Format(" (%.1f x %.1f m), ", hi.x() - lo.x(), hi.y() - lo.y()) + utm.Name();
  } catch (const std::exception&) {
    text += " (outside UTM/UPS)";
  }
  return text;
}

GpsSummary SummariseGps(const std::string& path, const GpsReaderOptions& options) {
  GpsSummary g;
  g.path = path;
  try {
    g.log = ReadGpsLog(path, options);
  } catch (const InputError& e) {
    g.error = e.what();
    return g;
  }
  std::vector<LatLon> points;
  std::vector<double> hacc, vacc;
  double alt0 = 1e18, alt1 = -1e18;
  for (const GpsFix& f : g.log.fixes) {
    points.push_back({f.lat_deg, f.lon_deg});
    alt0 = std::min(alt0, f.alt_m), alt1 = std::max(alt1, f.alt_m);
    if (f.hacc_m) hacc.push_back(*f.hacc_m);
    if (f.vacc_m) vacc.push_back(*f.vacc_m);
  }
  const AltitudeReference ref = g.log.fixes.front().alt_ref;
  g.altitude_text = std::string(ToString(ref)) + Format(", %.2f .. %.2f m", alt0, alt1);
  g.accuracy_text = hacc.empty() ? "not reported"
                                 : Format("reported, median horizontal %.2f m", Median(hacc)) +
                                       (vacc.empty() ? "" : Format(", vertical %.2f m", Median(vacc)));
  g.bounds_text = BoundsText(points);
  return g;
}

std::string CameraText(const Camera& c, const std::string& source) {
  std::string text = std::string(ToString(c.model())) + Format(" %.0fx%.0f, fx %.2f fy %.2f", c.width(), c.height(), c.fx(), c.fy()) +
                     Format(", cx %.2f cy %.2f", c.cx(), c.cy());
  if (!c.distortion().empty()) {
    text += ", distortion [";
    for (size_t i = 0; i < c.distortion().size(); ++i) text += (i ? " " : "") + Format("%g", c.distortion()[i]);
    text += "]";
  }
  return text + " (" + source + ")";
}

std::string TrajectoryText(const std::string& folder, InputReport* report) {
  InputReport cfg_report;
  cfg_report.file = folder + "/config.cfg";
  const NpuConfig cfg = ReadNpuConfig(cfg_report.file, &cfg_report);
  report->file = cfg.trajectory_file;
  const std::vector<TimedPose> poses = ReadNpuTrajectory(cfg.trajectory_file, report);
  if (poses.empty()) return "none";
  double length = 0;
  for (size_t i = 1; i < poses.size(); ++i)
    length += (poses[i].world_from_cam.translation - poses[i - 1].world_from_cam.translation).norm();
  const LocalEnu enu(Geodetic{cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m});
  std::vector<LatLon> points;
  double z0 = 1e18, z1 = -1e18;
  for (const TimedPose& p : poses) {
    const Geodetic g = enu.Reverse(p.world_from_cam.translation);
    points.push_back({g.lat_deg, g.lon_deg});
    z0 = std::min(z0, p.world_from_cam.translation.z()), z1 = std::max(z1, p.world_from_cam.translation.z());
  }
  return std::to_string(poses.size()) + " poses" +
         Format(", %.1f s, path %.0f m, height %.1f .. %.1f m above the ENU origin", NsToSeconds(poses.back().t_ns - poses.front().t_ns), length, z0, z1) +
         Format("\n                origin lat %.6f lon %.6f alt %.2f m; bounds ", cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m) +
         BoundsText(points) +
         (cfg.has_plane ? Format("\n                ground plane at ENU (%.2f, %.2f, %.2f)", cfg.plane.translation.x(), cfg.plane.translation.y(), cfg.plane.translation.z()) : "");
}

// GPS logs lying in a folder: every file whose format is recognised (not frames.csv).
std::vector<std::string> GpsLogsIn(const std::string& folder) {
  std::vector<std::string> logs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    if (!entry.is_regular_file()) continue;
    const std::string name = entry.path().filename().string();
    if (name == "frames.csv" || name == "trajectory.txt") continue;
    const auto format = DetectGpsLogFormat(entry.path().string());
    if (format && *format != GpsLogFormat::kExif) logs.push_back(entry.path().string());
  }
  std::sort(logs.begin(), logs.end());
  return logs;
}

std::string FirstJpeg(const std::string& folder) {
  std::vector<std::string> jpegs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(folder, ec))
    if (entry.is_regular_file() && IsJpegPath(entry.path().string())) jpegs.push_back(entry.path().string());
  std::sort(jpegs.begin(), jpegs.end());
  return jpegs.empty() ? "" : jpegs.front();
}

}  // namespace

std::optional<Camera> CameraForPhoto(const std::string& photo_path, std::string* source) {
  const ImageMetadata md = ReadImageMetadata(photo_path);
  const std::string model = Lower(md.Text("Exif.Image.Model").value_or(""));
  const int w = md.width_px, h = md.height_px;
  std::error_code ec;
  std::optional<Camera> scaled;
  if (!model.empty() && w > 0 && h > 0 && fs::is_directory(CameraProfileDir(), ec)) {
    std::vector<fs::path> profiles;
    for (const auto& e : fs::directory_iterator(CameraProfileDir(), ec)) profiles.push_back(e.path());
    std::sort(profiles.begin(), profiles.end());
    for (const fs::path& p : profiles) {
      if (p.extension() != ".yaml" || Lower(p.stem().string()).find(model) == std::string::npos) continue;
      const Camera c = LoadCameraYaml(p.string());
      if (c.width() == w && c.height() == h) {
        *source = "profile " + p.filename().string() + " for EXIF model " + model;
        return c;
      }
      if (!scaled && std::abs(static_cast<double>(c.width()) / c.height() - static_cast<double>(w) / h) < 1e-3) {
        scaled = c.Scaled(w, h);
        *source = "profile " + p.filename().string() + " scaled to " + std::to_string(w) + "x" + std::to_string(h);
      }
    }
  }
  if (scaled) return scaled;
  const std::optional<double> f35 = md.Number("Exif.Photo.FocalLengthIn35mmFilm");
  if (f35 && *f35 > 0 && w > 0 && h > 0) {
    // The 35 mm equivalent refers to the 43.27 mm diagonal of a 36 x 24 mm frame.
    const double f = *f35 * std::hypot(w, h) / 43.2666;
    *source = "EXIF 35 mm-equivalent focal length " + Format("%.0f mm (nominal pinhole)", *f35);
    return Camera::Pinhole(w, h, f, f, (w - 1) / 2.0, (h - 1) / 2.0);
  }
  return std::nullopt;
}

InputSummary SummariseInput(const std::string& path, const std::string& camera_profile,
                            const AppConfig& config) {
  InputSummary s;
  std::error_code ec;
  const bool folder = fs::is_directory(path, ec);
  const std::optional<GpsLogFormat> gps_format =
      folder ? std::optional<GpsLogFormat>() : DetectGpsLogFormat(path);
  const bool one_photo = gps_format.value_or(GpsLogFormat::kCsv) == GpsLogFormat::kExif;
  if (gps_format && !one_photo) {
    s.kind = std::string("GPS log (") + ToString(*gps_format) + ")";
    s.gps.push_back(SummariseGps(path, config.gps));
  } else if (one_photo) {
    s.kind = "photo";
    s.gps.push_back(SummariseGps(path, config.gps));
  } else {
    std::unique_ptr<FrameSource> source = OpenFrameSource(path, config.frames);
    s.frames = source->Info();
    s.frame_report = source->Report();
    const FrameSourceKind k = s.frames->kind;
    const std::vector<std::string> logs = folder ? GpsLogsIn(path) : std::vector<std::string>{};
    const bool flight = folder && (fs::exists(fs::path(path) / "camera.yaml", ec) || !logs.empty());
    s.kind = k == FrameSourceKind::kNpuDataset ? "NPU Drone-Map dataset"
             : k == FrameSourceKind::kPhotoFolder ? "photo folder"
             : flight ? std::string("flight folder (") + ToString(k) + ")"
             : k == FrameSourceKind::kVideo ? "video file" : ToString(k);
    for (const std::string& log : logs) s.gps.push_back(SummariseGps(log, config.gps));
    if (k == FrameSourceKind::kPhotoFolder) s.gps.push_back(SummariseGps(path, config.gps));
    if (k == FrameSourceKind::kNpuDataset) {
      InputReport traj_report;
      s.trajectory_text = TrajectoryText(path, &traj_report);
      for (const InputIssue& issue : traj_report.issues) s.frame_report.issues.push_back(issue);
      s.frame_report.records_skipped += traj_report.records_skipped;
    }
  }
  // The camera: --camera, else what the input says.
  std::string source;
  if (!camera_profile.empty()) {
    const std::string file = ResolveCameraProfile(camera_profile);
    s.camera = LoadCameraYaml(file);
    source = "--camera " + file;
  } else if (folder && fs::exists(fs::path(path) / "camera.yaml", ec)) {
    s.camera = LoadCameraYaml((fs::path(path) / "camera.yaml").string());
    source = "camera.yaml";
  } else if (s.frames && s.frames->kind == FrameSourceKind::kNpuDataset) {
    InputReport r;
    r.file = path + "/config.cfg";
    const NpuConfig cfg = ReadNpuConfig(r.file, &r);
    s.camera = Camera::Pinhole(cfg.width, cfg.height, cfg.fx, cfg.fy, cfg.cx, cfg.cy);
    source = "config.cfg";
  } else if (s.frames && s.frames->kind == FrameSourceKind::kPhotoFolder) {
    s.camera = CameraForPhoto(FirstJpeg(path), &source);
  } else if (one_photo) {
    s.camera = CameraForPhoto(path, &source);
  }
  s.camera_text = s.camera ? CameraText(*s.camera, source)
                           : "none known (give one with --camera PROFILE; profiles in " + CameraProfileDir() + ")";
  return s;
}

}  // namespace orthofuse
