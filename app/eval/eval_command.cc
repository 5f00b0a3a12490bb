// `orthofuse eval`: mosaic and trajectory metrics of a session against simulated truth.
#include "app/eval/eval_command.h"

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <algorithm>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>

#include "app/eval/plot.h"
#include "app/eval/raster_eval.h"
#include "core/base/config.h"
#include "core/base/input_error.h"
#include "app/eval/trajectory_eval.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_log.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

bool IsFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

// Where everything is; "" for an optional input that is absent.
struct EvalInputs {
  fs::path truth_dir;  // the truth/ folder
  fs::path ortho, poses, scenario;
  fs::path mosaic, keyframes, sync;
  fs::path out_dir;
};

EvalInputs ResolveInputs(const EvalArgs& a) {
  EvalInputs in;
  std::error_code ec;
  const fs::path given(a.truth_dir);
  if (!fs::is_directory(given, ec)) throw InputError(a.truth_dir, "truth folder not found");
  in.truth_dir = fs::is_directory(given / "truth", ec) ? given / "truth" : given;
  in.ortho = in.truth_dir / "ortho.tif";
  in.poses = in.truth_dir / "poses.csv";
  in.scenario = in.truth_dir / "scenario.yaml";
  if (!IsFile(in.ortho)) {
    throw InputError(in.truth_dir.string(), "truth folder has no ortho.tif (expected " +
                                                in.ortho.string() + ")");
  }
  const fs::path result(a.result_dir);
  if (!fs::is_directory(result, ec)) throw InputError(a.result_dir, "result folder not found");
  if (!a.mosaic.empty()) {
    in.mosaic = a.mosaic;
    if (!IsFile(in.mosaic)) throw InputError(a.mosaic, "mosaic not found");
  } else if (IsFile(result / "mosaic.tif")) {
    in.mosaic = result / "mosaic.tif";
  } else if (IsFile(result / "mosaic.vrt")) {
    in.mosaic = result / "mosaic.vrt";
  }
  if (IsFile(result / "keyframes.csv")) in.keyframes = result / "keyframes.csv";
  if (IsFile(result / "sync.json")) in.sync = result / "sync.json";
  if (in.mosaic.empty() && in.keyframes.empty()) {
    throw InputError(a.result_dir, "nothing to evaluate: no mosaic.tif, mosaic.vrt or keyframes.csv");
  }
  if (!in.keyframes.empty() && !IsFile(in.poses)) {
    throw InputError(in.truth_dir.string(), "truth folder has no poses.csv, needed for keyframes.csv");
  }
  in.out_dir = a.out_dir.empty() ? result : fs::path(a.out_dir);
  fs::create_directories(in.out_dir, ec);
  if (!fs::is_directory(in.out_dir, ec)) throw InputError(in.out_dir.string(), "cannot create the output folder");
  return in;
}

// eval.json as nested objects in insertion order, written by nlohmann-json (escaping, and
// non-finite numbers as null).
class JsonWriter {
 public:
  void Open(const std::string& key = "") {
    if (stack_.empty()) { stack_.push_back(&root_); return; }
    nlohmann::ordered_json& child = (*stack_.back())[key];
    child = nlohmann::ordered_json::object();
    stack_.push_back(&child);
  }
  void Close() { stack_.pop_back(); }
  void Num(const std::string& key, double v) {
    (*stack_.back())[key] = std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json();
  }
  void Int(const std::string& key, int64_t v) { (*stack_.back())[key] = v; }
  void Bool(const std::string& key, bool v) { (*stack_.back())[key] = v; }
  void Str(const std::string& key, const std::string& v) { (*stack_.back())[key] = v; }
  // Invalid UTF-8 in a string (a path) is replaced, not thrown.
  std::string Text() const {
    return root_.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
  }

 private:
  nlohmann::ordered_json root_ = nlohmann::ordered_json::object();
  std::vector<nlohmann::ordered_json*> stack_;
};

struct SyncEval {
  double estimate_s = NAN, truth_s = NAN, sigma_s = NAN;
  // The offset error a perfect map would give with this GPS log (see OffsetFloor).
  double floor_error_s = NAN, floor_sigma_s = NAN;
  int floor_fixes = 0;
};

// The world origin of scenario.yaml, for converting keyframes to the truth ENU.
Geodetic ReadWorldOrigin(const fs::path& scenario) {
  if (!IsFile(scenario)) {
    throw InputError(scenario.string(), "missing: the world origin is needed to evaluate keyframes");
  }
  const ConfigNode root = ConfigNode::LoadFile(scenario.string());
  const ConfigNode world = root.Section("world");
  Geodetic g;
  for (const char* key : {"origin_lat_deg", "origin_lon_deg", "origin_alt_m"}) {
    if (!world.Has(key)) world.Fail(key, "missing (needed to convert keyframes to ENU)");
  }
  world.Get("origin_lat_deg", &g.lat_deg);
  world.Get("origin_lon_deg", &g.lon_deg);
  world.Get("origin_alt_m", &g.alt_m);
  return g;
}

SyncEval ReadSync(const EvalInputs& in) {
  SyncEval s;
  if (in.sync.empty()) return s;
  const ConfigNode sync = ConfigNode::LoadFile(in.sync.string());  // JSON is YAML
  if (!sync.Has("t_vg_s")) sync.Fail("t_vg_s", "missing (the estimated time offset)");
  sync.Get("t_vg_s", &s.estimate_s);
  sync.Get("t_vg_sigma_s", &s.sigma_s);
  if (IsFile(in.scenario)) {
    // The offset on the flight folder's own video clock (differs from gps.t_vg_s for MP4
    // flights, whose clock is the PTS from 0), else the configured one.
    const ConfigNode root = ConfigNode::LoadFile(in.scenario.string());
    root.Section("gps").Get("t_vg_s", &s.truth_s);
    root.Section("truth").Get("t_vg_flight_clock_s", &s.truth_s);
  }
  return s;
}

// The floor of the offset error: the least-squares offset from the flight's gps.csv against
// the *true* trajectory, as if the map were perfect. Each fix i gives
//   p_gps,i - p_true(t_g,i - t_vg) = -v_true,i * e + t + noise   (horizontal),
// solved for the error e and a translation t, weighted by 1 / hacc^2 (2 m when the log has
// none); fixes more than 10 m off (outliers) and within 0.5 s of the truth's ends are left
// out. Whatever estimator pairs this log with a map cannot, on average, do better: the
// noise of this very log moves it by e. Leaves `s` as it is without gps.csv or a truth offset
// (s->truth_s, from ReadSync).
void OffsetFloor(const EvalInputs& in, const std::vector<TimedPose>& truth, SyncEval* s) {
  const fs::path gps = in.truth_dir.parent_path() / "gps.csv";
  const double t_vg = s->truth_s;
  if (!IsFile(gps) || !std::isfinite(t_vg) || truth.size() < 2) return;
  const LocalEnu enu(ReadWorldOrigin(in.scenario));
  const TimestampNs margin = SecondsToNs(0.5), half_step = SecondsToNs(0.05);
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  int n = 0;
  for (const GpsFix& f : ReadGpsLog(gps.string(), GpsReaderOptions()).fixes) {
    const TimestampNs t = f.t_g_ns - SecondsToNs(t_vg);
    if (t < truth.front().t_ns + margin || t > truth.back().t_ns - margin) continue;
    Rigid3d at, before, after;
    if (!InterpolateTruth(truth, t, 1.0, &at) || !InterpolateTruth(truth, t - half_step, 1.0, &before) ||
        !InterpolateTruth(truth, t + half_step, 1.0, &after)) {
      continue;
    }
    const Eigen::Vector2d z = (enu.Forward(Geodetic{f.lat_deg, f.lon_deg, std::isfinite(f.alt_m) ? f.alt_m : 0.0}) -
                               at.translation).head<2>();
    if (z.norm() > 10.0) continue;
    const Eigen::Vector2d v = (after.translation - before.translation).head<2>() / NsToSeconds(2 * half_step);
    const double w = 1.0 / std::pow(f.hacc_m.value_or(2.0), 2);
    for (int axis = 0; axis < 2; ++axis) {
      const Eigen::Vector3d row(-v[axis], axis == 0 ? 1.0 : 0.0, axis == 1 ? 1.0 : 0.0);
      normal += w * row * row.transpose();
      rhs += w * row * z[axis];
    }
    ++n;
  }
  if (n < 10 || std::abs(normal.determinant()) < 1e-12) return;
  const Eigen::Matrix3d cov = normal.inverse();
  s->floor_error_s = (cov * rhs)[0];
  s->floor_sigma_s = std::sqrt(cov(0, 0));
  s->floor_fixes = n;
}

TrajectoryEval EvaluateKeyframes(const EvalInputs& in, const std::vector<TimedPose>& truth) {
  const LocalEnu enu(ReadWorldOrigin(in.scenario));
  std::vector<TimedPose> estimate;
  for (const KeyframeRow& k : ReadKeyframesCsv(in.keyframes.string())) {
    const Eigen::Vector3d p = enu.Forward(Geodetic{k.lat_deg, k.lon_deg, k.alt_m});
    estimate.push_back({k.t_v_ns, Rigid3d(k.world_from_cam_rotation, p)});
  }
  TrajectoryEval e = EvaluateTrajectory(truth, estimate, TrajectoryEvalOptions());
  if (e.keyframes_matched == 0) {
    LOG(WARNING) << in.keyframes << ": no keyframe time falls inside truth/poses.csv's span";
  }
  return e;
}

// The errors outside and inside the simulated GPS log's dropouts (issue 6: "survives a 60 s
// outage ... with the same targets outside the outage").
struct OutageEval {
  std::vector<std::pair<TimestampNs, TimestampNs>> spans_ns;  // truth clock (poses.csv)
  TimestampNs first_frame_ns = 0;                              // the truth's first pose
  bool has_keyframes = false, has_mosaic = false;
  ErrorStats keyframes_outside, keyframes_inside;    // 3-D position error, metres
  ErrorStats horizontal_outside, horizontal_inside;  // metres
  // Per valid patch |global + local shift| (the terms of abs_rmse_m), metres; a patch is
  // "inside" when the truth camera that passed nearest above its centre flew in a dropout.
  ErrorStats mosaic_outside, mosaic_inside;
  std::string mosaic_note;  // why the mosaic was not split, "" when it was

  bool Inside(TimestampNs t) const {
    for (const auto& [a, b] : spans_ns)
      if (t >= a && t < b) return true;
    return false;
  }
};

// gps.dropouts of the scenario (seconds since the log start, which is gps.lead_s before the
// first frame: docs/simulator.md) as spans of the truth clock; empty without dropouts.
std::vector<std::pair<TimestampNs, TimestampNs>> ReadGpsDropouts(const ConfigNode& gps,
                                                                 TimestampNs first_frame_ns) {
  std::vector<std::pair<TimestampNs, TimestampNs>> spans;
  std::vector<double> dropouts;
  double lead_s = 0.0;
  if (gps.Has("dropouts")) gps.Get("dropouts", &dropouts);
  if (dropouts.empty()) return spans;
  if (dropouts.size() % 2 != 0) gps.Fail("dropouts", "needs start, end pairs");
  if (!gps.Has("lead_s")) gps.Fail("lead_s", "missing (needed to place the dropouts on the video clock)");
  gps.Get("lead_s", &lead_s);
  for (size_t i = 0; i + 1 < dropouts.size(); i += 2) {
    spans.emplace_back(first_frame_ns + SecondsToNs(dropouts[i] - lead_s),
                       first_frame_ns + SecondsToNs(dropouts[i + 1] - lead_s));
  }
  return spans;
}

OutageEval EvaluateOutages(const EvalInputs& in, const std::vector<TruthPoseRow>& truth,
                           const std::optional<MosaicEval>& mosaic,
                           const std::optional<TrajectoryEval>& trajectory) {
  OutageEval o;
  if (truth.empty() || !IsFile(in.scenario)) return o;
  const ConfigNode root = ConfigNode::LoadFile(in.scenario.string());
  o.first_frame_ns = truth.front().pose.t_ns;
  o.spans_ns = ReadGpsDropouts(root.Section("gps"), o.first_frame_ns);
  if (o.spans_ns.empty()) return o;
  if (trajectory) {
    std::vector<double> out3, in3, out_h, in_h;
    for (const KeyframeError& k : trajectory->per_keyframe) {
      const bool inside = o.Inside(k.t_v_ns);
      (inside ? in3 : out3).push_back(k.position_error_m.norm());
      (inside ? in_h : out_h).push_back(k.position_error_m.head<2>().norm());
    }
    o.has_keyframes = true;
    o.keyframes_outside = ErrorStats::Of(out3);
    o.keyframes_inside = ErrorStats::Of(in3);
    o.horizontal_outside = ErrorStats::Of(out_h);
    o.horizontal_inside = ErrorStats::Of(in_h);
  }
  if (!mosaic) return o;
  // The truth cameras on the ortho's grid (the simulator writes it in truth.map_epsg).
  int epsg = 0;
  if (root.Has("truth")) root.Section("truth").Get("map_epsg", &epsg);
  if (epsg == 0) {
    o.mosaic_note = "no truth.map_epsg in " + in.scenario.string() + ": mosaic not split";
    return o;
  }
  const UtmProjection utm = UtmProjection::FromEpsg(epsg);
  const std::array<double, 6>& gt = mosaic->truth_geotransform;
  std::vector<Eigen::Vector2d> cameras;
  std::vector<bool> camera_inside;
  for (const TruthPoseRow& r : truth) {
    Eigen::Vector2d en;
    if (!utm.TryForward(LatLon{r.lat_deg, r.lon_deg}, &en)) continue;
    cameras.push_back(en);
    camera_inside.push_back(o.Inside(r.pose.t_ns));
  }
  std::vector<double> out_m, in_m;
  for (const PatchShift& p : mosaic->patches) {
    if (!p.valid || cameras.empty()) continue;
    const double cx = p.rect_px.x + 0.5 * p.rect_px.width, cy = p.rect_px.y + 0.5 * p.rect_px.height;
    const Eigen::Vector2d c(gt[0] + cx * gt[1] + cy * gt[2], gt[3] + cx * gt[4] + cy * gt[5]);
    size_t nearest = 0;
    for (size_t i = 1; i < cameras.size(); ++i)
      if ((cameras[i] - c).squaredNorm() < (cameras[nearest] - c).squaredNorm()) nearest = i;
    const cv::Point2d a = mosaic->abs_shift_px + p.shift_px;
    (camera_inside[nearest] ? in_m : out_m).push_back(std::hypot(a.x, a.y) * mosaic->gsd_m);
  }
  o.has_mosaic = true;
  o.mosaic_outside = ErrorStats::Of(out_m);
  o.mosaic_inside = ErrorStats::Of(in_m);
  return o;
}

void WriteMosaicJson(const MosaicEval& m, JsonWriter* j) {
  j->Open("mosaic");
  j->Int("width_px", m.width_px);
  j->Int("height_px", m.height_px);
  j->Num("gsd_m", m.gsd_m);
  j->Num("footprint_area_m2", m.footprint_area_m2);
  j->Num("covered_area_m2", m.covered_area_m2);
  j->Num("coverage_fraction", m.coverage_fraction);
  j->Num("outside_footprint_area_m2", m.outside_footprint_area_m2);
  j->Num("abs_shift_x_px", m.abs_shift_px.x);
  j->Num("abs_shift_y_px", m.abs_shift_px.y);
  j->Num("abs_shift_east_m", m.abs_shift_east_m);
  j->Num("abs_shift_north_m", m.abs_shift_north_m);
  j->Num("abs_shift_m", m.abs_shift_m);
  j->Num("abs_shift_response_fraction", m.abs_shift_response);
  j->Int("local_patches_count", static_cast<int64_t>(m.patches.size()));
  j->Int("local_patches_valid_count", m.patches_valid);
  j->Num("local_rmse_px", m.local_rmse_px);
  j->Num("local_max_px", m.local_max_px);
  j->Num("local_rmse_m", m.local_rmse_m);
  j->Num("local_max_m", m.local_max_m);
  j->Num("abs_rmse_m", m.abs_rmse_m);
  j->Num("psnr_db", m.psnr_db);
  j->Num("ssim_index", m.ssim);
  j->Num("seam_score_ratio", m.seam_score);
  j->Int("seam_pixels_count", m.seam_pixels);
  j->Num("eval_time_s", m.seconds);
  j->Close();
}

void WriteStats(const std::string& prefix, const std::string& unit, const ErrorStats& s,
                JsonWriter* j) {
  j->Num(prefix + "_rmse_" + unit, s.rmse);
  j->Num(prefix + "_mean_" + unit, s.mean);
  j->Num(prefix + "_median_" + unit, s.median);
  j->Num(prefix + "_max_" + unit, s.max);
}

void WriteRpe(const std::string& prefix, const RpeStats& r, JsonWriter* j) {
  j->Str(prefix + "_delta", r.delta);
  j->Int(prefix + "_pairs_count", r.pairs);
  j->Num(prefix + "_translation_rmse_m", r.translation_rmse_m);
  j->Num(prefix + "_translation_rmse_pct", r.translation_rmse_pct);
  j->Num(prefix + "_rotation_rmse_deg", r.rotation_rmse_deg);
}

void WriteTrajectoryJson(const TrajectoryEval& t, JsonWriter* j) {
  j->Open("trajectory");
  j->Int("keyframes_count", t.keyframes_total);
  j->Int("keyframes_matched_count", t.keyframes_matched);
  j->Num("truth_path_length_m", t.truth_path_length_m);
  WriteStats("abs_position", "m", t.position_error_m, j);
  WriteStats("abs_horizontal", "m", t.horizontal_error_m, j);
  WriteStats("abs_vertical", "m", t.vertical_error_m, j);
  WriteStats("abs_rotation", "deg", t.rotation_error_deg, j);
  j->Bool("ate_valid", t.ate_valid);
  j->Num("ate_rmse_m", t.ate_valid ? t.ate_rmse_m : NAN);
  j->Num("ate_se3_rmse_m", t.ate_valid ? t.ate_se3_rmse_m : NAN);
  j->Num("ate_estimate_scale_ratio", t.ate_valid ? t.estimate_scale : NAN);
  WriteRpe("rpe_time", t.rpe_time, j);
  WriteRpe("rpe_path", t.rpe_path, j);
  j->Close();
}

void WriteOutagesJson(const OutageEval& o, JsonWriter* j) {
  j->Open("gps_outages");
  j->Int("spans_count", static_cast<int64_t>(o.spans_ns.size()));
  for (size_t i = 0; i < o.spans_ns.size(); ++i) {
    j->Num("span" + std::to_string(i) + "_start_s", NsToSeconds(o.spans_ns[i].first));
    j->Num("span" + std::to_string(i) + "_end_s", NsToSeconds(o.spans_ns[i].second));
  }
  if (o.has_keyframes) {
    j->Int("keyframes_outside_count", o.keyframes_outside.count);
    j->Num("abs_position_outside_rmse_m", o.keyframes_outside.count ? o.keyframes_outside.rmse : NAN);
    j->Num("abs_horizontal_outside_rmse_m", o.horizontal_outside.count ? o.horizontal_outside.rmse : NAN);
    j->Int("keyframes_inside_count", o.keyframes_inside.count);
    j->Num("abs_position_inside_rmse_m", o.keyframes_inside.count ? o.keyframes_inside.rmse : NAN);
    j->Num("abs_horizontal_inside_rmse_m", o.horizontal_inside.count ? o.horizontal_inside.rmse : NAN);
  }
  if (o.has_mosaic) {
    j->Int("mosaic_patches_outside_count", o.mosaic_outside.count);
    j->Num("mosaic_abs_outside_rmse_m", o.mosaic_outside.count ? o.mosaic_outside.rmse : NAN);
    j->Int("mosaic_patches_inside_count", o.mosaic_inside.count);
    j->Num("mosaic_abs_inside_rmse_m", o.mosaic_inside.count ? o.mosaic_inside.rmse : NAN);
  }
  j->Close();
}

void WriteSyncJson(const SyncEval& s, JsonWriter* j) {
  j->Open("sync");
  j->Num("t_vg_estimate_s", s.estimate_s);
  j->Num("t_vg_truth_s", s.truth_s);
  j->Num("t_vg_error_s", s.estimate_s - s.truth_s);
  j->Num("t_vg_sigma_s", s.sigma_s);
  j->Num("t_vg_floor_error_s", s.floor_error_s);
  j->Num("t_vg_floor_sigma_s", s.floor_sigma_s);
  j->Int("t_vg_floor_fixes_count", s.floor_fixes);
  j->Close();
}

void PlotShiftField(const MosaicEval& m, const MosaicEvalOptions& o, const fs::path& path) {
  std::vector<PlotArrow> arrows;
  for (const PatchShift& p : m.patches) {
    const cv::Point2d c(p.rect_px.x + 0.5 * p.rect_px.width, p.rect_px.y + 0.5 * p.rect_px.height);
    arrows.push_back({c * m.preview_scale, p.shift_px * m.preview_scale, p.valid});
  }
  // Longest arrow about 80 % of a patch, on a 1-2-5 ladder.
  const double want = 0.8 * o.patch_stride_px / std::max(m.local_max_px, 0.01);
  double gain = 1;
  for (double g : {1, 2, 5, 10, 20, 50}) {  // beyond x50 a perfect field shows noise
    if (g <= want) gain = g;
  }
  char caption[160];
  std::snprintf(caption, sizeof(caption),
                "local shift after removing the global (e %.2f m, n %.2f m); rmse %.3f m",
                m.abs_shift_east_m, m.abs_shift_north_m, m.local_rmse_m);
  cv::imwrite(path.string(), DrawArrowField(m.truth_preview_bgr, arrows, gain, caption));
}

void PlotTrajectory(const TrajectoryEval& t, const fs::path& out_dir) {
  PlotSeries h{"horizontal", {}, {}, cv::Scalar(200, 80, 0)};
  PlotSeries v{"vertical", {}, {}, cv::Scalar(0, 140, 0)};
  PlotSeries ate{"ATE (Sim3 aligned)", {}, {}, cv::Scalar(0, 0, 210)};
  std::vector<double> e3, eh, ea;
  for (const KeyframeError& k : t.per_keyframe) {
    const double ts = NsToSeconds(k.t_v_ns);
    h.x.push_back(ts);
    h.y.push_back(k.position_error_m.head<2>().norm());
    v.x.push_back(ts);
    v.y.push_back(std::abs(k.position_error_m.z()));
    ate.x.push_back(ts);
    ate.y.push_back(t.ate_valid ? k.ate_error_m : NAN);
    e3.push_back(k.position_error_m.norm());
    eh.push_back(h.y.back());
    ea.push_back(ate.y.back());
  }
  PlotOptions o;
  o.title = "keyframe position error vs time (no alignment; ATE after Sim3)";
  o.x_label = "video time [s]";
  o.y_label = "error [m]";
  cv::imwrite((out_dir / "eval_error_vs_time.png").string(), PlotLines({h, v, ate}, o));
  o.title = "CDF of keyframe position errors";
  o.x_label = "error [m]";
  o.y_label = "fraction";
  cv::imwrite((out_dir / "eval_error_cdf.png").string(),
              PlotLines({CdfSeries(e3, "3D", cv::Scalar(80, 80, 80)),
                         CdfSeries(eh, "horizontal", cv::Scalar(200, 80, 0)),
                         CdfSeries(ea, "ATE (Sim3 aligned)", cv::Scalar(0, 0, 210))},
                        o));
}

void PrintSummary(const EvalInputs& in, const std::optional<MosaicEval>& m,
                  const std::optional<TrajectoryEval>& t, const SyncEval& s, const OutageEval& o) {
  std::printf("orthofuse eval: %s\n", in.out_dir.string().c_str());
  if (m) {
    std::printf("  mosaic      %s (%dx%d on the truth grid, %.3f m/px)\n", in.mosaic.string().c_str(),
                m->width_px, m->height_px, m->gsd_m);
    std::printf("  coverage    %.2f %% of %.0f m2 (%.0f m2 outside the footprint)\n",
                100.0 * m->coverage_fraction, m->footprint_area_m2, m->outside_footprint_area_m2);
    std::printf("  abs shift   %.3f m  (east %+.3f m, north %+.3f m; %.2f px)\n", m->abs_shift_m,
                m->abs_shift_east_m, m->abs_shift_north_m, std::hypot(m->abs_shift_px.x, m->abs_shift_px.y));
    std::printf("  local       rmse %.3f m (%.2f px), max %.3f m over %d/%zu patches\n", m->local_rmse_m,
                m->local_rmse_px, m->local_max_m, m->patches_valid, m->patches.size());
    std::printf("  abs rmse    %.3f m over the same patches (global + local shift)\n", m->abs_rmse_m);
    std::printf("  photometry  PSNR %.2f dB, SSIM %.4f, seam score %.2f (1 = seamless)\n", m->psnr_db,
                m->ssim, m->seam_score);
  } else {
    std::printf("  mosaic      none in the result: skipped\n");
  }
  if (t) {
    std::printf("  keyframes   %d/%d matched, truth path %.1f m\n", t->keyframes_matched,
                t->keyframes_total, t->truth_path_length_m);
    std::printf("  abs error   rmse %.3f m (horizontal %.3f, vertical %.3f), max %.3f m, rot %.2f deg\n",
                t->position_error_m.rmse, t->horizontal_error_m.rmse, t->vertical_error_m.rmse,
                t->position_error_m.max, t->rotation_error_deg.rmse);
    if (t->ate_valid) {
      std::printf("  ATE (Sim3)  rmse %.3f m at scale %.4f (SE3 %.3f m)\n", t->ate_rmse_m,
                  t->estimate_scale, t->ate_se3_rmse_m);
    }
    std::printf("  RPE %-8s %.3f m (%.2f %%), %.3f deg over %d pairs\n", t->rpe_time.delta.c_str(),
                t->rpe_time.translation_rmse_m, t->rpe_time.translation_rmse_pct,
                t->rpe_time.rotation_rmse_deg, t->rpe_time.pairs);
    std::printf("  RPE %s: %.3f m (%.2f %%), %.3f deg over %d pairs\n", t->rpe_path.delta.c_str(),
                t->rpe_path.translation_rmse_m, t->rpe_path.translation_rmse_pct,
                t->rpe_path.rotation_rmse_deg, t->rpe_path.pairs);
  } else {
    std::printf("  keyframes   no keyframes.csv in the result: skipped\n");
  }
  if (!o.spans_ns.empty()) {
    std::printf("  GPS outages");
    for (const auto& [a, b] : o.spans_ns) {
      std::printf(" %.1f-%.1f s", NsToSeconds(a - o.first_frame_ns), NsToSeconds(b - o.first_frame_ns));
    }
    std::printf(" after the first frame (scenario gps.dropouts)\n");
    if (o.has_keyframes) {
      std::printf("  outside     keyframes abs rmse %.3f m (horizontal %.3f) over %d; inside %.3f m over %d\n",
                  o.keyframes_outside.rmse, o.horizontal_outside.rmse, o.keyframes_outside.count,
                  o.keyframes_inside.rmse, o.keyframes_inside.count);
    }
    if (o.has_mosaic) {
      std::printf("  outside     mosaic abs rmse %.3f m over %d patches; inside %.3f m over %d\n",
                  o.mosaic_outside.rmse, o.mosaic_outside.count, o.mosaic_inside.rmse, o.mosaic_inside.count);
    } else if (!o.mosaic_note.empty()) {
      std::printf("  outside     %s\n", o.mosaic_note.c_str());
    }
  }
  if (std::isfinite(s.estimate_s)) {
    std::printf("  time offset t_vg %.4f s, truth %.4f s, error %+.4f s\n", s.estimate_s, s.truth_s,
                s.estimate_s - s.truth_s);
  }
  if (std::isfinite(s.floor_error_s)) {
    std::printf("  floor       a perfect map with this GPS log: t_vg error %+.4f s (1-sigma %.4f s, %d fixes)\n",
                s.floor_error_s, s.floor_sigma_s, s.floor_fixes);
  }
  std::printf("  wrote       eval.json and eval_*.png\n");
}

}  // namespace

int RunEval(const EvalArgs& args) {
  const EvalInputs in = ResolveInputs(args);
  std::optional<MosaicEval> mosaic;
  const MosaicEvalOptions mosaic_options;
  if (!in.mosaic.empty()) mosaic = EvaluateMosaic(in.mosaic.string(), in.ortho.string(), mosaic_options);
  std::vector<TruthPoseRow> truth_poses;
  if (IsFile(in.poses)) truth_poses = ReadTruthPosesCsv(in.poses.string());
  std::vector<TimedPose> truth;
  for (const TruthPoseRow& r : truth_poses) truth.push_back(r.pose);
  std::optional<TrajectoryEval> trajectory;
  if (!in.keyframes.empty()) trajectory = EvaluateKeyframes(in, truth);
  SyncEval sync = ReadSync(in);
  if (!in.sync.empty()) OffsetFloor(in, truth, &sync);
  const OutageEval outages = EvaluateOutages(in, truth_poses, mosaic, trajectory);

  JsonWriter j;
  j.Open();
  j.Str("truth_dir", in.truth_dir.string());
  j.Str("mosaic_path", in.mosaic.string());
  j.Str("keyframes_path", in.keyframes.string());
  if (mosaic) WriteMosaicJson(*mosaic, &j);
  if (trajectory) WriteTrajectoryJson(*trajectory, &j);
  if (!in.sync.empty()) WriteSyncJson(sync, &j);
  if (!outages.spans_ns.empty()) WriteOutagesJson(outages, &j);
  j.Close();
  const fs::path json = in.out_dir / "eval.json";
  std::ofstream out(json);
  out << j.Text();
  if (!out) throw InputError(json.string(), "cannot write");

  if (mosaic) PlotShiftField(*mosaic, mosaic_options, in.out_dir / "eval_shift_field.png");
  if (trajectory) PlotTrajectory(*trajectory, in.out_dir);
  PrintSummary(in, mosaic, trajectory, sync, outages);
  return 0;
}

const std::vector<SuiteMetric> kSuiteMetrics = {
    {"mosaic", "coverage_fraction", "coverage", false, false, 0},
    {"mosaic", "abs_shift_m", "shift m", true, false, 0},
    {"mosaic", "local_rmse_m", "local m", true, false, 0},
    {"mosaic", "psnr_db", "PSNR dB", false, false, 0},
    {"mosaic", "ssim_index", "SSIM", false, false, 0},
    {"mosaic", "seam_score_ratio", "seam", true, true, 1.0},
    {"trajectory", "abs_position_rmse_m", "abs m", true, false, 0},
    {"trajectory", "ate_rmse_m", "ATE m", true, false, 0},
    {"sync", "t_vg_error_s", "t_vg err s", true, true, 0},
};

namespace {

// "flat forward", "hilly reversed", ... from the run's truth scenario; "" if unreadable.
std::string RunGroup(const fs::path& truth_dir) {
  try {
    const YAML::Node s = YAML::LoadFile((truth_dir / "scenario.yaml").string());
    const std::string relief = s["world"] && s["world"]["relief"] ? s["world"]["relief"].as<std::string>() : "none";
    const bool reverse = s["flight"] && s["flight"]["reverse"] ? s["flight"]["reverse"].as<bool>() : false;
    return std::string(relief == "none" ? "flat" : "hilly") + (reverse ? " reversed" : " forward");
  } catch (const std::exception&) {
    return "";
  }
}

// Every eval.json under the inputs (folders recursively, in name order), with run names.
std::vector<std::pair<fs::path, std::string>> FindEvalFiles(const std::vector<std::string>& inputs) {
  std::vector<std::pair<fs::path, std::string>> found;
  std::error_code ec;
  for (const std::string& input : inputs) {
    const fs::path root(input);
    auto name_of = [&](const fs::path& json) {
      fs::path dir = json.parent_path();
      if (dir.filename() == "result" && dir.has_parent_path()) dir = dir.parent_path();
      // Under a folder: the path below it; a file given directly: its run folder's name.
      std::string name = fs::is_directory(root, ec) ? fs::relative(dir, root, ec).string() : dir.filename().string();
      if (name.empty() || name == "." || name.rfind("..", 0) == 0) name = dir.filename().string();
      return name.empty() ? json.string() : name;
    };
    if (IsFile(root)) {
      found.emplace_back(root, name_of(root));
      continue;
    }
    if (!fs::is_directory(root, ec)) throw InputError(input, "neither an eval.json nor a folder");
    std::vector<fs::path> here;
    for (auto it = fs::recursive_directory_iterator(root, ec); it != fs::recursive_directory_iterator(); ++it) {
      if (it->is_regular_file(ec) && it->path().filename() == "eval.json") here.push_back(it->path());
    }
    std::sort(here.begin(), here.end());
    for (const fs::path& p : here) found.emplace_back(p, name_of(p));
  }
  return found;
}

std::string FormatMetric(const SuiteMetric& m, double v) {
  if (!std::isfinite(v)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof(buf), std::string(m.key) == "psnr_db" ? "%.2f" : "%.3f", v);
  return buf;
}

void PlotSuiteMetric(const SuiteMetric& m, const std::vector<SuiteRun>& runs, const fs::path& path) {
  static const cv::Scalar kColours[] = {{200, 80, 0}, {0, 140, 0}, {0, 0, 210}, {160, 0, 160}, {0, 150, 200}};
  std::map<std::string, std::vector<double>> groups;
  std::vector<double> all;
  const size_t k = static_cast<size_t>(&m - kSuiteMetrics.data());
  for (const SuiteRun& r : runs) {
    double v = r.values[k];
    if (m.plot_abs) v = std::abs(v - m.plot_offset);
    all.push_back(v);
    if (!r.group.empty()) groups[r.group].push_back(v);
  }
  std::vector<PlotSeries> series{BetterThanSeries(all, m.lower_is_better, "all runs", cv::Scalar(60, 60, 60))};
  size_t colour = 0;
  if (groups.size() > 1) {
    for (const auto& [group, values] : groups)
      series.push_back(BetterThanSeries(values, m.lower_is_better, group, kColours[colour++ % 5]));
  }
  // Each staircase runs on at its final count to the far end of the common x range.
  double far_end = m.lower_is_better ? -INFINITY : INFINITY;
  for (double v : all)
    if (std::isfinite(v)) far_end = m.lower_is_better ? std::max(far_end, v) : std::min(far_end, v);
  for (PlotSeries& line : series) {
    if (line.x.empty() || !std::isfinite(far_end)) continue;
    line.x.push_back(far_end);
    line.y.push_back(line.y.back());
  }
  PlotOptions o;
  const std::string quantity = m.plot_abs ? (m.plot_offset != 0 ? "|" + std::string(m.heading) + " - 1|"
                                                                : "|" + std::string(m.heading) + "|")
                                          : std::string(m.heading);
  o.title = std::string("runs better than x: ") + m.section + "." + m.key +
            (m.lower_is_better ? " (value <= x)" : " (value >= x)");
  o.x_label = "x = " + quantity;
  o.y_label = "runs";
  cv::imwrite(path.string(), PlotLines(series, o));
}

}  // namespace

SuiteRun ReadSuiteRun(const std::string& eval_json_path, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(eval_json_path);  // JSON is YAML: yaml-cpp reads eval.json as is
  } catch (const YAML::Exception& e) {
    throw InputError(InputLocation{eval_json_path, e.mark.line + 1}, "cannot parse: " + e.msg);
  }
  if (!root.IsMap()) throw InputError(eval_json_path, "not a JSON object");
  SuiteRun run;
  run.name = name;
  for (const SuiteMetric& m : kSuiteMetrics) {
    double v = NAN;
    const YAML::Node section = root[m.section];
    const YAML::Node value = section && section.IsMap() ? section[m.key] : YAML::Node();
    if (value && !value.IsNull()) {  // null: a non-finite value
      try {
        if (!value.IsScalar()) throw YAML::Exception(value.Mark(), "not a scalar");
        v = value.as<double>();
      } catch (const YAML::Exception&) {
        throw InputError(InputLocation{eval_json_path, value.Mark().line + 1},
                         std::string(m.section) + "." + m.key + ": not a number");
      }
    }
    run.values.push_back(v);
  }
  if (root["truth_dir"] && root["truth_dir"].IsScalar()) run.group = RunGroup(root["truth_dir"].as<std::string>());
  return run;
}

int RunEvalSuite(const EvalSuiteArgs& args) {
  if (args.inputs.empty()) throw InputError("eval-suite", "name at least one folder or eval.json");
  const auto files = FindEvalFiles(args.inputs);
  if (files.empty()) throw InputError(args.inputs.front(), "no eval.json found");
  std::vector<SuiteRun> runs;
  for (const auto& [path, name] : files) runs.push_back(ReadSuiteRun(path.string(), name));
  std::error_code ec;
  const fs::path out = !args.out_dir.empty() ? fs::path(args.out_dir)
                       : fs::is_directory(args.inputs.front(), ec) ? fs::path(args.inputs.front())
                                                                    : fs::path(args.inputs.front()).parent_path();
  fs::create_directories(out, ec);

  std::ostringstream md, csv;
  md << "| scenario | group |";
  csv << "scenario,group";
  for (const SuiteMetric& m : kSuiteMetrics) md << " " << m.heading << " |", csv << "," << m.section << "." << m.key;
  md << "\n|---|---|";
  for (size_t i = 0; i < kSuiteMetrics.size(); ++i) md << "---|";
  md << "\n";
  csv << "\n";
  for (const SuiteRun& r : runs) {
    md << "| " << r.name << " | " << (r.group.empty() ? "-" : r.group) << " |";
    csv << r.name << "," << r.group;
    for (size_t k = 0; k < kSuiteMetrics.size(); ++k) {
      md << " " << FormatMetric(kSuiteMetrics[k], r.values[k]) << " |";
      csv << ",";
      if (std::isfinite(r.values[k])) csv << std::setprecision(10) << r.values[k];
    }
    md << "\n", csv << "\n";
  }
  std::ofstream(out / "suite.md") << md.str();
  std::ofstream(out / "suite.csv") << csv.str();
  int plots = 0;
  for (const SuiteMetric& m : kSuiteMetrics) {
    const size_t k = static_cast<size_t>(&m - kSuiteMetrics.data());
    if (std::none_of(runs.begin(), runs.end(), [&](const SuiteRun& r) { return std::isfinite(r.values[k]); })) continue;
    PlotSuiteMetric(m, runs, out / ("suite_better_than_" + std::string(m.key) + ".png"));
    ++plots;
  }
  std::cout << md.str() << "\neval-suite: " << runs.size() << " runs; wrote " << (out / "suite.md").string()
            << ", suite.csv and " << plots << " suite_better_than_*.png plots\n";
  return 0;
}

}  // namespace orthofuse
