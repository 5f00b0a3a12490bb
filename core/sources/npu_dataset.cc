#include "core/sources/npu_dataset.h"

#include <glog/logging.h>

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <system_error>

#include "core/sources/frame_folder_source.h"
#include "core/base/text.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

constexpr double kQuatRoundingTol = 1e-5;  // |norm - 1| from printing 6 decimals
constexpr double kQuatMaxTol = 1e-2;       // beyond: not a rotation, reject

// Whitespace- or comma-separated numbers, optionally in [ ]; false on any bad token.
bool ParseNumbers(std::string text, std::vector<double>* numbers) {
  numbers->clear();
  text = Trim(text);
  if (!text.empty() && text.front() == '[' && text.back() == ']') {
    text = text.substr(1, text.size() - 2);
  }
  for (char& c : text) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(text);
  std::string token;
  while (in >> token) {
    char* end = nullptr;
    const double x = std::strtod(token.c_str(), &end);
    if (end != token.c_str() + token.size() || !std::isfinite(x)) return false;
    numbers->push_back(x);
  }
  return true;
}

enum class QuatStatus { kOk, kNormalised, kRejected };

// q from (qx, qy, qz, qw), normalised; see ReadNpuTrajectory for the tolerances.
QuatStatus MakeRotation(double qx, double qy, double qz, double qw, Eigen::Quaterniond* q,
                        double* norm) {
  *q = Eigen::Quaterniond(qw, qx, qy, qz);
  *norm = q->norm();
  if (!(std::abs(*norm - 1.0) <= kQuatMaxTol)) return QuatStatus::kRejected;
  q->normalize();
  return std::abs(*norm - 1.0) <= kQuatRoundingTol ? QuatStatus::kOk : QuatStatus::kNormalised;
}

// The pose of `values` = x y z qx qy qz qw; false (reported at `line`) when rejected.
bool MakePose(const std::vector<double>& v, int64_t line, InputReport* report, Rigid3d* pose) {
  Eigen::Quaterniond q;
  double norm = 0;
  const QuatStatus status = MakeRotation(v[3], v[4], v[5], v[6], &q, &norm);
  if (status == QuatStatus::kRejected) {
    report->Skip(line, "quaternion norm " + std::to_string(norm) + " is far from 1");
    return false;
  }
  if (status == QuatStatus::kNormalised) {
    report->Warn(line, "quaternion norm " + std::to_string(norm) + " normalised to 1");
  }
  *pose = Rigid3d(q, Eigen::Vector3d(v[0], v[1], v[2]));
  return true;
}

// Applies one `key=value` line to *config; false when the value is malformed.
bool ApplyConfigLine(const std::string& key, const std::string& value, const fs::path& dir,
                     int64_t line, InputReport* report, NpuConfig* config, bool* known) {
  *known = true;
  std::vector<double> v;
  if (key == "Camera.Paraments") {
    if (!ParseNumbers(value, &v) || v.size() < 6 || v[0] < 1 || v[1] < 1 || v[2] <= 0 ||
        v[3] <= 0) {
      return false;
    }
    if (v.size() > 6) report->Warn(line, "parameters after the 6th (distortion) are ignored");
    config->width = static_cast<int>(v[0]);
    config->height = static_cast<int>(v[1]);
    config->fx = v[2], config->fy = v[3], config->cx = v[4], config->cy = v[5];
  } else if (key == "GPS.Origin") {
    if (!ParseNumbers(value, &v) || v.size() != 3 || std::abs(v[0]) > 180 || std::abs(v[1]) > 90) {
      return false;
    }
    config->origin_lon_deg = v[0], config->origin_lat_deg = v[1], config->origin_alt_m = v[2];
  } else if (key == "Plane") {
    if (!ParseNumbers(value, &v) || v.size() != 7) return false;
    config->has_plane = MakePose(v, line, report, &config->plane);
  } else if (key == "Camera.CameraType") {
    if (value.empty()) return false;
    config->camera_type = value;
  } else if (key == "TrajectoryFile") {
    std::string file = value;
    const std::string var = "$(Svar.ParsingPath)";
    for (size_t at; (at = file.find(var)) != std::string::npos;) {
      file.replace(at, var.size(), dir.string());
    }
    if (file.empty()) return false;
    config->trajectory_file = fs::path(file).is_relative() ? (dir / file).string() : file;
  } else {
    *known = false;
  }
  return true;
}

struct PoseRecord {
  TimedPose pose;
  int64_t line = 0;
};

// Parses one trajectory line; false (reported) when it is skipped.
bool ParsePoseLine(const std::string& line, int64_t number, const PoseRecord* previous,
                   InputReport* report, PoseRecord* record) {
  std::istringstream in(line);
  std::string time_text, rest;
  in >> time_text;
  std::getline(in, rest);
  std::vector<double> v;
  TimestampNs t_ns = 0;
  if (!ParseSeconds(time_text, &t_ns)) {
    report->Skip(number, "bad time \"" + time_text + "\" (decimal seconds)");
  } else if (!ParseNumbers(rest, &v) || v.size() != 7) {
    report->Skip(number, "expected 8 numbers: time x y z qx qy qz qw");
  } else if (previous != nullptr && t_ns <= previous->pose.t_ns) {
    report->Skip(number, "time " + time_text + " s is not after the previous line's " +
                             FormatSeconds(previous->pose.t_ns) + " s");
  } else if (MakePose(v, number, report, &record->pose.world_from_cam)) {
    record->pose.t_ns = t_ns;
    record->line = number;
    return true;
  }
  return false;
}

std::vector<PoseRecord> ReadPoseRecords(const std::string& path, InputReport* report) {
  report->file = path;
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open trajectory file");
  std::vector<PoseRecord> records;
  std::string line;
  for (int64_t number = 1; std::getline(in, line); ++number) {
    line = Trim(line);
    if (line.empty() || line[0] == '#') continue;
    PoseRecord record;
    if (ParsePoseLine(line, number, records.empty() ? nullptr : &records.back(), report,
                      &record)) {
      records.push_back(record);
      ++report->records_used;
    }
  }
  if (records.empty()) {
    throw InputError(path, "no usable pose line (" + std::to_string(report->records_skipped) +
                               " skipped; expected `time x y z qx qy qz qw`)");
  }
  return records;
}

// rgb/<time>.jpg files by their parsed time.
std::map<TimestampNs, std::string> ListTimedImages(const fs::path& rgb_dir, int64_t* unnamed) {
  std::map<TimestampNs, std::string> images;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(rgb_dir, ec)) {
    TimestampNs t_ns = 0;
    if (!entry.is_regular_file(ec)) continue;
    if (IsJpegPath(entry.path().string()) && ParseSeconds(entry.path().stem().string(), &t_ns)) {
      images[t_ns] = entry.path().string();
    } else {
      ++*unnamed;
    }
  }
  return images;
}

void Merge(const InputReport& from, InputReport* to) {
  for (const InputIssue& issue : from.issues) ReportWarn(to, issue.where, issue.message);
  to->records_skipped += from.records_skipped;
}

}  // namespace

NpuConfig ReadNpuConfig(const std::string& path, InputReport* report) {
  report->file = path;
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open NPU dataset config");
  const fs::path parent = fs::path(path).parent_path();
  const fs::path dir = parent.empty() ? fs::path(".") : parent;  // $(Svar.ParsingPath)
  NpuConfig config;
  config.trajectory_file = (dir / "trajectory.txt").string();
  bool have_camera = false, have_origin = false;
  std::string line;
  for (int64_t number = 1; std::getline(in, line); ++number) {
    line = Trim(line);
    if (line.empty() || line[0] == '#' || line.rfind("//", 0) == 0) continue;
    const size_t eq = line.find('=');
    if (eq == std::string::npos) {
      report->Warn(number, "expected Key=Value, got \"" + line + "\"");
      continue;
    }
    const std::string key = Trim(line.substr(0, eq));
    bool known = false;
    if (!ApplyConfigLine(key, Trim(line.substr(eq + 1)), dir, number, report, &config, &known)) {
      report->Warn(number, "malformed value of " + key + ": \"" + line + "\"");
    } else if (!known) {
      report->Warn(number, "unknown key " + key + ", ignored");
    } else {
      have_camera |= key == "Camera.Paraments";
      have_origin |= key == "GPS.Origin";
    }
  }
  if (!have_camera) throw InputError(path, "no valid Camera.Paraments=[w,h,fx,fy,cx,cy] line");
  if (!have_origin) throw InputError(path, "no valid GPS.Origin=lon lat alt line");
  return config;
}

std::vector<TimedPose> ReadNpuTrajectory(const std::string& path, InputReport* report) {
  std::vector<TimedPose> poses;
  for (const PoseRecord& record : ReadPoseRecords(path, report)) poses.push_back(record.pose);
  return poses;
}

std::unique_ptr<FrameSource> OpenNpuDataset(const std::string& folder,
                                            const FrameSourceOptions& options) {
  const fs::path dir(folder);
  InputReport config_report, trajectory_report, report;
  report.file = folder;
  const NpuConfig config = ReadNpuConfig((dir / "config.cfg").string(), &config_report);
  const std::vector<PoseRecord> records =
      ReadPoseRecords(config.trajectory_file, &trajectory_report);
  Merge(config_report, &report);
  Merge(trajectory_report, &report);
  int64_t unnamed = 0;
  const std::map<TimestampNs, std::string> images = ListTimedImages(dir / "rgb", &unnamed);
  std::vector<ImageEntry> entries;
  for (const PoseRecord& record : records) {
    const InputLocation where{config.trajectory_file, record.line, -1};
    const auto it = images.find(record.pose.t_ns);
    if (it == images.end()) {
      ReportSkip(&report, where, "no image rgb/" + FormatSeconds(record.pose.t_ns) +
                                     "*.jpg for this pose, skipped");
    } else {
      entries.push_back(ImageEntry{it->second, record.pose.t_ns, where});
    }
  }
  const int64_t without_pose = static_cast<int64_t>(images.size() + unnamed) -
                               static_cast<int64_t>(entries.size());
  if (without_pose > 0) {
    ReportWarn(&report, InputLocation{(dir / "rgb").string(), 0, -1},
               std::to_string(without_pose) + " files have no trajectory pose, not used");
  }
  if (entries.empty()) throw InputError(folder, "no trajectory pose has an image in rgb/");
  FrameSourceInfo info;
  info.kind = FrameSourceKind::kNpuDataset;
  info.path = folder;
  info.width_px = config.width;
  info.height_px = config.height;
  int width = 0, height = 0;
  if (ReadImageSize(entries.front().path, &width, &height) &&
      (width != config.width || height != config.height)) {
    ReportWarn(&report, entries.front().where,
               "images are " + std::to_string(width) + "x" + std::to_string(height) +
                   ", config.cfg's Camera.Paraments say " + std::to_string(config.width) + "x" +
                   std::to_string(config.height));
    info.width_px = width;
    info.height_px = height;
  }
  for (const InputIssue& issue : report.issues) LOG(WARNING) << issue.ToString();
  return std::make_unique<ImageListSource>(std::move(info), std::move(entries), std::move(report),
                                           options);
}

}  // namespace orthofuse
