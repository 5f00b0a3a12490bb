#include "app/eval/trajectory_eval.h"

#include <glog/logging.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

#include "core/base/input_error.h"
#include "core/base/text.h"

namespace orthofuse {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

// A CSV file with a header, read into rows of numbers for the wanted columns. The time
// column (the first wanted) is parsed exactly into nanoseconds.
struct CsvRows {
  std::vector<int64_t> line;
  std::vector<TimestampNs> time_ns;
  std::vector<std::vector<double>> values;  // the other wanted columns, in wanted order
};

std::vector<int> FindColumns(const std::string& path, const std::string& header,
                             const std::vector<std::string>& wanted) {
  std::vector<std::string> names = SplitCsv(header);
  for (std::string& n : names) {
    std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  }
  std::vector<int> index;
  for (const std::string& w : wanted) {
    const auto it = std::find(names.begin(), names.end(), w);
    if (it == names.end()) {
      throw InputError(InputLocation{path, 1, -1},
                       "missing column '" + w + "' (header: " + header + ")");
    }
    index.push_back(static_cast<int>(it - names.begin()));
  }
  return index;
}

CsvRows ReadCsv(const std::string& path, const std::vector<std::string>& wanted) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open the file (missing or unreadable)");
  std::string text;
  int64_t line_no = 0;
  std::vector<int> index;
  size_t columns = 0;
  CsvRows rows;
  while (std::getline(in, text)) {
    ++line_no;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    if (line_no == 1 && text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);
    const std::string trimmed = Trim(text);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    if (index.empty()) {
      index = FindColumns(path, trimmed, wanted);
      columns = SplitCsv(trimmed).size();
      continue;
    }
    const std::vector<std::string> fields = SplitCsv(trimmed);
    const InputLocation where{path, line_no, -1};
    if (fields.size() != columns) {
      throw InputError(where, std::to_string(fields.size()) + " fields, the header has " +
                                  std::to_string(columns));
    }
    TimestampNs t = 0;
    if (!ParseSeconds(fields[index[0]], &t)) {
      throw InputError(where, "'" + wanted[0] + "' is not a number of seconds: '" +
                                  fields[index[0]] + "'");
    }
    std::vector<double> v;
    for (size_t k = 1; k < index.size(); ++k) {
      const std::string& f = fields[index[k]];
      char* end = nullptr;
      const double x = std::strtod(f.c_str(), &end);
      if (f.empty() || *end != '\0' || !std::isfinite(x)) {
        throw InputError(where, "'" + wanted[k] + "' is not a finite number: '" + f + "'");
      }
      v.push_back(x);
    }
    rows.line.push_back(line_no);
    rows.time_ns.push_back(t);
    rows.values.push_back(std::move(v));
  }
  if (index.empty()) throw InputError(path, "empty file: no header line");
  if (rows.line.empty()) throw InputError(path, "no data rows after the header");
  return rows;
}

Eigen::Quaterniond ToQuaternion(const std::string& path, int64_t line, double w, double x,
                                double y, double z) {
  const Eigen::Quaterniond q(w, x, y, z);
  if (!(q.norm() > 1e-9)) {
    throw InputError(InputLocation{path, line, -1}, "quaternion (qw,qx,qy,qz) is zero");
  }
  return q.normalized();
}

}  // namespace

std::vector<TruthPoseRow> ReadTruthPosesCsv(const std::string& path) {
  const CsvRows csv = ReadCsv(path, {"time", "x_east", "y_north", "z_up", "qw", "qx", "qy",
                                     "qz", "lat", "lon", "alt"});
  std::vector<TruthPoseRow> rows;
  for (size_t i = 0; i < csv.line.size(); ++i) {
    const std::vector<double>& v = csv.values[i];
    TruthPoseRow r;
    r.pose.t_ns = csv.time_ns[i];
    r.pose.world_from_cam = Rigid3d(ToQuaternion(path, csv.line[i], v[3], v[4], v[5], v[6]),
                                    Eigen::Vector3d(v[0], v[1], v[2]));
    r.lat_deg = v[7];
    r.lon_deg = v[8];
    r.alt_m = v[9];
    if (!rows.empty() && r.pose.t_ns <= rows.back().pose.t_ns) {
      throw InputError(InputLocation{path, csv.line[i], -1},
                       "time does not increase (" + FormatSeconds(r.pose.t_ns) + " after " +
                           FormatSeconds(rows.back().pose.t_ns) + ")");
    }
    rows.push_back(r);
  }
  return rows;
}

std::vector<KeyframeRow> ReadKeyframesCsv(const std::string& path) {
  const CsvRows csv = ReadCsv(path, {"time", "lat", "lon", "alt", "qw", "qx", "qy", "qz"});
  std::vector<KeyframeRow> rows;
  for (size_t i = 0; i < csv.line.size(); ++i) {
    const std::vector<double>& v = csv.values[i];
    KeyframeRow r;
    r.t_v_ns = csv.time_ns[i];
    r.lat_deg = v[0];
    r.lon_deg = v[1];
    r.alt_m = v[2];
    r.world_from_cam_rotation = ToQuaternion(path, csv.line[i], v[3], v[4], v[5], v[6]);
    r.line = csv.line[i];
    rows.push_back(r);
  }
  std::stable_sort(rows.begin(), rows.end(),
                   [](const KeyframeRow& a, const KeyframeRow& b) { return a.t_v_ns < b.t_v_ns; });
  return rows;
}

ErrorStats ErrorStats::Of(std::vector<double> errors) {
  ErrorStats s;
  s.count = static_cast<int>(errors.size());
  if (errors.empty()) return s;
  double sum = 0.0, sum_sq = 0.0;
  for (double e : errors) {
    sum += e;
    sum_sq += e * e;
    s.max = std::max(s.max, e);
  }
  s.mean = sum / s.count;
  s.rmse = std::sqrt(sum_sq / s.count);
  std::sort(errors.begin(), errors.end());
  const size_t mid = errors.size() / 2;
  s.median = errors.size() % 2 == 1 ? errors[mid] : 0.5 * (errors[mid - 1] + errors[mid]);
  return s;
}

bool TrajectoryEvalOptions::Check(std::string* reason) const {
  if (!(max_truth_gap_s > 0.0)) *reason = "max_truth_gap_s: must be > 0";
  else if (!(rpe_delta_s > 0.0)) *reason = "rpe_delta_s: must be > 0";
  else if (!(rpe_path_fraction > 0.0 && rpe_path_fraction <= 1.0))
    *reason = "rpe_path_fraction: must be in (0, 1]";
  else if (!(rpe_max_step_factor >= 1.0)) *reason = "rpe_max_step_factor: must be >= 1";
  else return true;
  return false;
}

bool InterpolateTruth(const std::vector<TimedPose>& truth, TimestampNs t_v_ns, double max_gap_s,
                      Rigid3d* world_from_cam) {
  if (truth.empty() || t_v_ns < truth.front().t_ns || t_v_ns > truth.back().t_ns) {
    return false;
  }
  const auto it = std::lower_bound(truth.begin(), truth.end(), t_v_ns,
                                   [](const TimedPose& p, TimestampNs t) { return p.t_ns < t; });
  if (it->t_ns == t_v_ns) {
    *world_from_cam = it->world_from_cam;
    return true;
  }
  const TimedPose& b = *it;
  const TimedPose& a = *(it - 1);
  const DurationNs gap = b.t_ns - a.t_ns;
  if (NsToSeconds(gap) > max_gap_s) return false;
  const double f = static_cast<double>(t_v_ns - a.t_ns) / static_cast<double>(gap);
  *world_from_cam = Interpolate(a.world_from_cam, b.world_from_cam, f);
  return true;
}

namespace {

// Pairs (i, j): j is the first keyframe whose coordinate (time or distance) is at least
// `step` past i's, kept when it is at most max_factor * step past.
RpeStats ComputeRpe(const std::vector<Rigid3d>& truth, const std::vector<Rigid3d>& est,
                    const std::vector<double>& coord, const std::vector<double>& path_m,
                    double step, double max_factor, const std::string& label) {
  RpeStats r;
  r.delta = label;
  double sum_t = 0, sum_pct = 0, sum_r = 0;
  int pct_count = 0;
  size_t j = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    j = std::max(j, i + 1);
    while (j < truth.size() && coord[j] - coord[i] < step) ++j;
    if (j >= truth.size()) break;
    if (coord[j] - coord[i] > max_factor * step) continue;
    const Rigid3d err = (truth[i].Inverse() * truth[j]).Inverse() * (est[i].Inverse() * est[j]);
    const double et = err.translation.norm();
    const double er = RotationAngle(err) * kRadToDeg;
    sum_t += et * et;
    sum_r += er * er;
    const double len = path_m[j] - path_m[i];
    if (len > 1e-6) {
      sum_pct += (100.0 * et / len) * (100.0 * et / len);
      ++pct_count;
    }
    ++r.pairs;
  }
  if (r.pairs > 0) {
    r.translation_rmse_m = std::sqrt(sum_t / r.pairs);
    r.rotation_rmse_deg = std::sqrt(sum_r / r.pairs);
  }
  if (pct_count > 0) r.translation_rmse_pct = std::sqrt(sum_pct / pct_count);
  return r;
}

void FitAte(const std::vector<Eigen::Vector3d>& p_est, const std::vector<Eigen::Vector3d>& p_true,
            TrajectoryEval* eval) {
  Sim3d fit;
  double rms = 0.0;
  if (!UmeyamaFit(p_est, p_true, /*with_scale=*/true, &fit, &rms)) {
    LOG(WARNING) << "ATE: Sim3 alignment is undetermined (" << p_est.size()
                 << " matched keyframes, fewer than 3 or collinear); ATE not reported";
    return;
  }
  eval->ate_valid = true;
  eval->truth_from_estimate = fit;
  eval->estimate_scale = 1.0 / fit.scale;
  eval->ate_rmse_m = rms;
  Sim3d rigid;
  if (UmeyamaFit(p_est, p_true, /*with_scale=*/false, &rigid, &rms)) eval->ate_se3_rmse_m = rms;
  for (size_t i = 0; i < p_est.size(); ++i) {
    eval->per_keyframe[i].ate_error_m = (fit * p_est[i] - p_true[i]).norm();
  }
}

}  // namespace

TrajectoryEval EvaluateTrajectory(const std::vector<TimedPose>& truth,
                                  const std::vector<TimedPose>& estimate,
                                  const TrajectoryEvalOptions& options) {
  TrajectoryEval eval;
  eval.keyframes_total = static_cast<int>(estimate.size());
  std::vector<TimedPose> est_sorted = estimate;
  std::stable_sort(est_sorted.begin(), est_sorted.end(),
                   [](const TimedPose& a, const TimedPose& b) { return a.t_ns < b.t_ns; });
  std::vector<Rigid3d> t_poses, e_poses;
  std::vector<double> time_s, path_m;
  std::vector<Eigen::Vector3d> p_true, p_est;
  std::vector<double> e3, eh, ev, er;
  for (const TimedPose& e : est_sorted) {
    Rigid3d t;
    if (!InterpolateTruth(truth, e.t_ns, options.max_truth_gap_s, &t)) continue;
    path_m.push_back(p_true.empty() ? 0.0 : path_m.back() + (t.translation - p_true.back()).norm());
    t_poses.push_back(t);
    e_poses.push_back(e.world_from_cam);
    time_s.push_back(NsToSeconds(e.t_ns));
    p_true.push_back(t.translation);
    p_est.push_back(e.world_from_cam.translation);
    KeyframeError k;
    k.t_v_ns = e.t_ns;
    k.position_error_m = e.world_from_cam.translation - t.translation;
    k.rotation_error_deg = RotationAngle(t.Inverse() * e.world_from_cam) * kRadToDeg;
    e3.push_back(k.position_error_m.norm());
    eh.push_back(k.position_error_m.head<2>().norm());
    ev.push_back(std::abs(k.position_error_m.z()));
    er.push_back(k.rotation_error_deg);
    eval.per_keyframe.push_back(k);
  }
  eval.keyframes_matched = static_cast<int>(t_poses.size());
  eval.truth_path_length_m = path_m.empty() ? 0.0 : path_m.back();
  eval.position_error_m = ErrorStats::Of(e3);
  eval.horizontal_error_m = ErrorStats::Of(eh);
  eval.vertical_error_m = ErrorStats::Of(ev);
  eval.rotation_error_deg = ErrorStats::Of(er);
  FitAte(p_est, p_true, &eval);

  std::ostringstream time_label, path_label;
  time_label << options.rpe_delta_s << " s";
  const double path_step = options.rpe_path_fraction * eval.truth_path_length_m;
  path_label << 100.0 * options.rpe_path_fraction << " % of path (" << path_step << " m)";
  eval.rpe_time = ComputeRpe(t_poses, e_poses, time_s, path_m, options.rpe_delta_s,
                             options.rpe_max_step_factor, time_label.str());
  if (path_step > 0.0) {
    eval.rpe_path = ComputeRpe(t_poses, e_poses, path_m, path_m, path_step,
                               options.rpe_max_step_factor, path_label.str());
  } else {
    eval.rpe_path.delta = path_label.str();
  }
  return eval;
}

std::string TrajectoryEval::BriefReport() const {
  std::ostringstream s;
  s.precision(3);
  s << keyframes_matched << "/" << keyframes_total << " keyframes matched, abs rmse "
    << position_error_m.rmse << " m (h " << horizontal_error_m.rmse << ", v "
    << vertical_error_m.rmse << "), rot rmse " << rotation_error_deg.rmse << " deg";
  if (ate_valid) s << ", ATE " << ate_rmse_m << " m at scale " << estimate_scale;
  s << ", RPE(" << rpe_time.delta << ") " << rpe_time.translation_rmse_m << " m / "
    << rpe_time.rotation_rmse_deg << " deg";
  return s.str();
}

}  // namespace orthofuse
