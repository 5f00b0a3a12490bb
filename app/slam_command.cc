// `orthofuse slam`: the feature SLAM alone, scored against a reference trajectory.
#include "app/slam_command.h"

#include <cerrno>
#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include "app/pipeline/input_summary.h"
#include "app/eval/plot.h"
#include "core/sources/frame_source.h"
#include "core/sources/npu_dataset.h"
#include "core/slam/slam_system.h"
#include "app/eval/trajectory_eval.h"
#include "core/base/io_error.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// The reference poses of an input, if it has any: an NPU dataset's trajectory.txt or a
// simulated flight's truth/poses.csv (both in a local ENU frame, on the video clock).
std::vector<TimedPose> ReferenceTrajectory(const std::string& input, std::string* what) {
  std::error_code ec;
  const fs::path p(input);
  if (fs::exists(p / "config.cfg", ec) && fs::exists(p / "trajectory.txt", ec)) {
    InputReport report;
    report.file = (p / "config.cfg").string();
    const NpuConfig cfg = ReadNpuConfig(report.file, &report);
    *what = cfg.trajectory_file;
    return ReadNpuTrajectory(cfg.trajectory_file, &report);
  }
  if (fs::exists(p / "truth" / "poses.csv", ec)) {
    *what = (p / "truth" / "poses.csv").string();
    std::vector<TimedPose> out;
    for (const TruthPoseRow& row : ReadTruthPosesCsv(*what)) out.push_back(row.pose);
    return out;
  }
  return {};
}

void WritePosesCsv(const std::string& path, const std::vector<std::pair<int, TimedPose>>& poses) {
  std::ofstream out(path);
  out << "time,map,x,y,z,qw,qx,qy,qz\n";
  char buf[256];
  for (const auto& [map_id, p] : poses) {
    const Eigen::Vector3d& t = p.world_from_cam.translation;
    const Eigen::Quaterniond& q = p.world_from_cam.rotation;
    std::snprintf(buf, sizeof(buf), ",%d,%.9g,%.9g,%.9g,%.9f,%.9f,%.9f,%.9f\n", map_id, t.x(), t.y(), t.z(), q.w(),
                  q.x(), q.y(), q.z());
    out << FormatSeconds(p.t_ns) << buf;
  }
  if (!out) throw IoError(path, "write failed", errno);
}

}  // namespace

int RunSlam(const SlamArgs& args, const AppConfig& config) {
  std::error_code ec;
  fs::create_directories(args.out_dir, ec);
  if (ec) throw InputError(args.out_dir, "cannot create the folder: " + ec.message());
  AppConfig cfg = config;
  cfg.frames.reverse = cfg.frames.reverse || args.reverse;
  const InputSummary summary = SummariseInput(args.input, cfg.camera.profile, cfg);
  if (!summary.frames) throw InputError(args.input, "slam needs frames");
  if (!summary.camera) throw InputError(args.input, "no camera model: " + summary.camera_text);
  SlamOptions options = cfg.slam;
  options.deterministic = options.deterministic || args.deterministic;
  Slam slam(*summary.camera, options);
  std::unique_ptr<FrameSource> source = OpenFrameSource(args.input, cfg.frames);
  const FrameSourceInfo info = source->Info();
  // Reversed playback runs on t' = first + last - t; results are mapped back to the
  // source's clock so that they compare with the reference.
  const TimestampNs time_sum = info.first_t_v_ns + info.last_t_v_ns;
  auto source_time = [&](TimestampNs t) { return cfg.frames.reverse ? time_sum - t : t; };
  std::printf("slam: %s%s, camera %s\n", info.BriefReport().c_str(), cfg.frames.reverse ? " (reversed)" : "",
              summary.camera_text.c_str());
  Frame frame;
  int64_t n = 0;
  const auto t0 = Clock::now();
  TrackingState last = TrackingState::kNoImages;
  std::vector<double> lost_times;
  while (source->Next(&frame)) {
    ++n;
    const TrackingState state = slam.Track(frame);
    if (state != last) {
      std::printf("slam: frame %lld (%s): %s\n", static_cast<long long>(frame.index), frame.name.c_str(), ToString(state));
      last = state;
    }
    slam.TakeMessages();
    if (n % 100 == 0) {
      std::printf("slam: %lld frames, %.1f frames/s\n", static_cast<long long>(n),
                  n / std::chrono::duration<double>(Clock::now() - t0).count());
      std::fflush(stdout);
    }
  }
  slam.Finish();
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  const SlamStats stats = slam.Stats();
  std::vector<std::pair<int, TimedPose>> keyframes = slam.KeyframePoses();
  std::vector<std::pair<int, TimedPose>> frames = slam.FramePoses();
  for (auto* list : {&keyframes, &frames}) {
    for (auto& [m, p] : *list) p.t_ns = source_time(p.t_ns);
    std::sort(list->begin(), list->end(), [](const auto& a, const auto& b) { return a.second.t_ns < b.second.t_ns; });
  }
  WritePosesCsv(args.out_dir + "/slam_keyframes.csv", keyframes);
  WritePosesCsv(args.out_dir + "/slam_frames.csv", frames);
  std::printf("slam: %s\nslam: %lld frames in %.1f s (%.1f frames/s with mapping)\n", stats.BriefReport().c_str(),
              static_cast<long long>(n), wall, n / wall);

  std::string what;
  const std::vector<TimedPose> reference = ReferenceTrajectory(args.input, &what);
  std::ofstream json(args.out_dir + "/slam_eval.json");
  json << "{\n  \"frames\": " << stats.frames << ",\n  \"frames_tracked\": " << stats.frames_tracked
       << ",\n  \"keyframes\": " << stats.keyframes << ",\n  \"keyframes_culled\": " << stats.keyframes_culled
       << ",\n  \"maps\": " << stats.maps << ",\n  \"relocalisations\": " << stats.relocalisations
       << ",\n  \"median_track_ms\": " << stats.median_track_ms << ",\n  \"median_mapping_ms\": " << stats.median_mapping_ms
       << ",\n  \"frames_per_s\": " << n / wall << ",\n  \"reversed\": " << (cfg.frames.reverse ? "true" : "false");
  if (!reference.empty()) {
    // Score the largest map (a single Sim3 cannot align two maps); say how many there are.
    std::map<int, int> sizes;
    for (const auto& [m, p] : frames) ++sizes[m];
    int best_map = 0, best_n = -1;
    for (const auto& [m, c] : sizes) {
      if (c > best_n) best_map = m, best_n = c;
    }
    std::vector<TimedPose> kf_est, frame_est;
    for (const auto& [m, p] : keyframes) {
      if (m == best_map) kf_est.push_back(p);
    }
    for (const auto& [m, p] : frames) {
      if (m == best_map) frame_est.push_back(p);
    }
    TrajectoryEvalOptions eval_options;
    eval_options.max_truth_gap_s = 5.0;  // NPU keyframes are ~1.6 s apart
    // The SLAM's scale is arbitrary: every metric is taken after mapping the estimate into
    // the reference frame through the ATE's Sim3 (so RPE is in metres, not SLAM units).
    auto aligned = [&](const std::vector<TimedPose>& est) {
      const TrajectoryEval first = EvaluateTrajectory(reference, est, eval_options);
      if (!first.ate_valid) return first;
      std::vector<TimedPose> moved = est;
      for (TimedPose& p : moved) p.world_from_cam = first.truth_from_estimate.TransformPose(p.world_from_cam);
      TrajectoryEval e = EvaluateTrajectory(reference, moved, eval_options);
      e.estimate_scale = first.estimate_scale;
      return e;
    };
    const TrajectoryEval kf_eval = aligned(kf_est);
    const TrajectoryEval frame_eval = aligned(frame_est);
    std::printf("slam: against %s (map %d, %d of %zu maps' frames):\n  keyframes: %s\n  frames:    %s\n", what.c_str(),
                best_map, best_n, sizes.size(), kf_eval.BriefReport().c_str(), frame_eval.BriefReport().c_str());
    json << ",\n  \"reference\": \"" << what << "\",\n  \"scored_map\": " << best_map
         << ",\n  \"keyframe_ate_m\": " << kf_eval.ate_rmse_m << ",\n  \"frame_ate_m\": " << frame_eval.ate_rmse_m
         << ",\n  \"frames_scored\": " << frame_eval.keyframes_matched
         << ",\n  \"reference_frames\": " << reference.size()
         << ",\n  \"rpe_1s_translation_pct\": " << frame_eval.rpe_time.translation_rmse_pct
         << ",\n  \"rpe_1s_rotation_deg\": " << frame_eval.rpe_time.rotation_rmse_deg
         << ",\n  \"rpe_1s_translation_m\": " << frame_eval.rpe_time.translation_rmse_m
         << ",\n  \"aligned_rotation_rmse_deg\": " << frame_eval.rotation_error_deg.rmse
         << ",\n  \"path_length_m\": " << frame_eval.truth_path_length_m;
    // Cumulative error plot: how many frames were better than x metres (after Sim3).
    std::vector<double> errors;
    for (const KeyframeError& e : frame_eval.per_keyframe) errors.push_back(e.ate_error_m);
    PlotOptions po;
    po.title = "SLAM frames better than x after Sim3 alignment" + std::string(cfg.frames.reverse ? " (reversed)" : "");
    po.x_label = "position error after Sim3 alignment [m]";
    po.y_label = "frames";
    cv::imwrite(args.out_dir + "/slam_ate_cumulative.png",
                PlotLines({BetterThanSeries(errors, true, "frames", cv::Scalar(200, 80, 0))}, po));
  }
  json << "\n}\n";
  std::printf("slam: wrote %s/slam_keyframes.csv, slam_frames.csv, slam_eval.json\n", args.out_dir.c_str());
  return 0;
}

}  // namespace orthofuse
