// The replay driver of `orthofuse run` end to end on a short simulated flight: frames -> SLAM -> time sync ->
// mosaic, scored against the simulator's truth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <variant>

#include "app/eval/trajectory_eval.h"
#include "app/pipeline/app_config.h"
#include "app/pipeline/flight_replay.h"
#include "app/sim/sim_scenario.h"
#include "app/sim/simulate.h"
#include "core/base/config.h"
#include "core/geometry/camera_io.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_log.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double JsonNumber(const std::string& json, const std::string& key) {
  const size_t at = json.find("\"" + key + "\": ");
  if (at == std::string::npos) return NAN;
  return std::stod(json.substr(at + key.size() + 4));
}

TEST(Run, RecoversTheClockOffsetAndGeoreferencesTheMosaic) {
  const std::string flight = testing::MakeTempDir("run_flight");
  SimulateArgs sim;
  sim.out_dir = flight;
  sim.force = true;
  // Two lanes and a turn at 5 frames/s; GPS 5 Hz, 2 m / 4 m noise, t_vg = -1.3 s.
  sim.sets = {"flight.duration_s=36", "flight.lane_length_m=100", "flight.fps=5", "world.margin_m=60",
              "gps.formats=[csv]", "gps.t_vg_s=-1.3"};
  ASSERT_EQ(RunSimulate(sim), 0);

  const std::string session = testing::MakeTempDir("run_session");
  ReplayRequest args;
  args.input = flight;
  args.out_dir = session;
  args.force = true;
  args.deterministic = true;
  const AppConfig config = DefaultAppConfig();
  const ReplayResult result = ReplayFlight(args, config, [](const PipelineEvent&) {});
  ASSERT_TRUE(result.pipeline.georeferenced) << result.pipeline.no_georeference_reason;
  ASSERT_GT(result.pipeline.keyframes_in_mosaic, 0);
  ASSERT_TRUE(fs::exists(session + "/mosaic.vrt"));
  ASSERT_TRUE(fs::exists(session + "/sync.json"));

  const std::string sync = ReadAll(session + "/sync.json");
  const double t_vg = JsonNumber(sync, "t_vg_s");
  EXPECT_NEAR(t_vg, -1.3, 0.1) << sync.substr(0, 800);

  // Keyframe centres against the truth, on the truth's ENU frame.
  std::vector<TimedPose> truth;
  const std::vector<TruthPoseRow> rows = ReadTruthPosesCsv(flight + "/truth/poses.csv");
  for (const TruthPoseRow& r : rows) truth.push_back(r.pose);
  // The truth ENU origin is the first pose's geodetic position minus its ENU offset: recover
  // it from any row (lat/lon/alt and x/y/z of the same point).
  const LocalEnu enu(Geodetic{rows.front().lat_deg, rows.front().lon_deg, rows.front().alt_m});
  std::vector<TimedPose> estimate;
  for (const KeyframeRow& k : ReadKeyframesCsv(session + "/keyframes.csv")) {
    TimedPose p;
    p.t_ns = k.t_v_ns;
    p.world_from_cam.rotation = k.world_from_cam_rotation;
    p.world_from_cam.translation =
        enu.Forward(Geodetic{k.lat_deg, k.lon_deg, k.alt_m}) + rows.front().pose.world_from_cam.translation;
    estimate.push_back(p);
  }
  ASSERT_GE(estimate.size(), 20u);
  // Every keyframe, culled by the SLAM or not, stays a sample of the sync's trajectory.
  EXPECT_EQ(JsonNumber(sync, "keyframes_total"), static_cast<double>(estimate.size()));
  const TrajectoryEval e = EvaluateTrajectory(truth, estimate, TrajectoryEvalOptions());
  SCOPED_TRACE(e.BriefReport());
  EXPECT_GE(e.keyframes_matched, static_cast<int>(estimate.size()) - 1);
  // Absolute georeferencing from 2 m / 4 m GPS noise: metres, not tens of metres.
  EXPECT_LT(e.horizontal_error_m.rmse, 2.0);
  EXPECT_LT(e.vertical_error_m.rmse, 3.0);
  EXPECT_LT(e.rotation_error_deg.rmse, 3.0);
}

// A DJI-style flight: the telemetry only as a mov_text subtitle track inside video.mp4 (the
// simulator's gps.SRT muxed in by the ffmpeg program, then removed), the video's clock from
// 0. `run` finds the track as the flight's GPS log and recovers t_vg on that clock.
TEST(Run, UsesTheTelemetryTrackInsideTheVideo) {
  if (std::system("command -v ffmpeg >/dev/null 2>&1") != 0) GTEST_SKIP() << "no ffmpeg program";
  const std::string flight = testing::MakeTempDir("run_flight");
  SimulateArgs sim;
  sim.out_dir = flight;
  sim.force = true;
  sim.sets = {"flight.duration_s=36", "flight.lane_length_m=100", "flight.fps=5", "world.margin_m=60",
              "camera.format=mp4", "gps.formats=[srt]", "gps.t_vg_s=-1.3"};
  ASSERT_EQ(RunSimulate(sim), 0);
  const std::string cmd = "cd " + flight + " && ffmpeg -nostdin -v error -y -i video.mp4 -i gps.SRT "
                          "-map 0:v -map 1:s -c:v copy -c:s mov_text with_track.mp4 && "
                          "mv with_track.mp4 video.mp4 && rm gps.SRT";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  ASSERT_EQ(DetectGpsLogFormat(flight + "/video.mp4"), GpsLogFormat::kSrtTrack);

  const std::string session = testing::MakeTempDir("run_session");
  ReplayRequest args;
  args.input = flight;
  args.out_dir = session;
  args.force = true;
  args.deterministic = true;
  std::string header;  // the replay's first milestone: input, camera, GPS log, video container
  const ReplayResult result = ReplayFlight(args, DefaultAppConfig(), [&](const PipelineEvent& e) {
    if (const auto* m = std::get_if<MilestoneEvent>(&e); m != nullptr && header.empty()) header = m->text;
  });
  ASSERT_TRUE(result.pipeline.georeferenced) << result.pipeline.no_georeference_reason;
  ASSERT_GT(result.pipeline.keyframes_in_mosaic, 0);
  EXPECT_NE(header.find(" fixes, srt-track), ENU origin"), std::string::npos) << header;
  EXPECT_NE(header.find("\n  video container: "), std::string::npos) << header;
  ASSERT_TRUE(fs::exists(session + "/mosaic.vrt"));
  const std::string sync = ReadAll(session + "/sync.json");
  // The folder's t_vg: the GPS clock at the video's t_v = 0 (video_start_s) - 1.3 s.
  const double truth = SimScenario().flight.video_start_s - 1.3;
  EXPECT_NEAR(JsonNumber(sync, "t_vg_s"), truth, 0.1) << sync.substr(0, 800);
}

// Brighton Beach: 18 DJI photos with EXIF GPS and gimbal attitude (real data). The photo
// aligner ties them and self-calibrates the camera, t_vg is known (0), the selection leaves
// out what does not belong in a survey mosaic (with its reason, in photos.csv and a warning),
// and every photo it keeps lands in a georeferenced mosaic near its own fix.
TEST(Run, MapsTheBrightonBeachPhotoGridGeoreferenced) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::string images = data + "/brighton-beach/images";
  const std::string out = testing::MakeTempDir("run_brighton");
  ReplayRequest args;
  args.input = images;
  args.out_dir = out;
  args.force = true;
  const AppConfig config = DefaultAppConfig();
  int left_out_warnings = 0, milestones = 0;
  const ReplayResult result = ReplayFlight(args, config, [&](const PipelineEvent& e) {
    if (const auto* w = std::get_if<WarningEvent>(&e); w && w->text.find("left out: ") != std::string::npos) {
      ++left_out_warnings;
    }
    if (std::holds_alternative<MilestoneEvent>(e)) ++milestones;
  });
  ASSERT_TRUE(result.pipeline.georeferenced) << result.pipeline.no_georeference_reason;
  ASSERT_GE(result.pipeline.keyframes_in_mosaic, 15);
  EXPECT_GE(milestones, 4);  // the header, aligning, the aligner's report, the selection's, the camera
  EXPECT_TRUE(fs::exists(out + "/mosaic.vrt"));
  const std::string sync = ReadAll(out + "/sync.json");
  EXPECT_NE(sync.find("\"t_vg_known\": true"), std::string::npos);
  // The aligned camera centres against the photos' own fixes: within the GPS noise.
  EXPECT_LT(JsonNumber(sync, "residual_rms_m"), 2.0);
  const GpsLog log = ReadGpsLog(images, GpsReaderOptions());
  ASSERT_EQ(log.fixes.size(), 18u);

  // photos.csv: one row per photo; the ones out of the mosaic say why, and each is a warning.
  std::ifstream photos(out + "/photos.csv");
  std::string line;
  std::getline(photos, line);
  EXPECT_EQ(line.rfind("name,id,aligned,group,in_mosaic,reason", 0), 0u) << line;
  int photo_rows = 0, out_rows = 0;
  while (std::getline(photos, line)) {
    ++photo_rows;
    if (line.find(",0,\"") != std::string::npos && line.find(",0,\"\"") == std::string::npos) ++out_rows;
  }
  EXPECT_EQ(photo_rows, 18);
  EXPECT_EQ(out_rows, 18 - result.pipeline.keyframes_in_mosaic);
  EXPECT_EQ(left_out_warnings, out_rows);

  // camera.yaml: the refined camera, at the photos' size.
  const Camera refined = LoadCameraYaml(out + "/camera.yaml");
  EXPECT_EQ(refined.width(), 2000);
  EXPECT_EQ(refined.height(), 1125);

  // keyframes.csv: the photos in the mosaic, each near its own fix (same time: t_vg = 0).
  std::ifstream csv(out + "/keyframes.csv");
  std::getline(csv, line);  // header
  int rows = 0;
  double worst_m = 0;
  const LocalEnu enu(Geodetic{log.fixes[0].lat_deg, log.fixes[0].lon_deg, log.fixes[0].alt_m});
  while (std::getline(csv, line)) {
    double t, lat, lon, alt;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf", &t, &lat, &lon, &alt), 4) << line;
    const GpsFix* fix = &log.fixes[0];
    for (const GpsFix& f : log.fixes) {
      if (std::abs(NsToSeconds(f.t_g_ns) - t) < std::abs(NsToSeconds(fix->t_g_ns) - t)) fix = &f;
    }
    const Eigen::Vector3d d =
        enu.Forward(Geodetic{lat, lon, alt}) - enu.Forward(Geodetic{fix->lat_deg, fix->lon_deg, fix->alt_m});
    worst_m = std::max(worst_m, d.head<2>().norm());
    ++rows;
  }
  EXPECT_EQ(rows, result.pipeline.keyframes_in_mosaic);
  EXPECT_LT(worst_m, 5.0);
}

// Lines of a CSV file after its header.
int CsvRows(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  int rows = -1;
  while (std::getline(in, line)) ++rows;
  return rows;
}

// Issue 19: an MP4 (its clock from 0) and a GPS log on Unix time, 49 years apart, found with
// no option given; a hint three hours off finds nothing, exits 4 ("could not georeference")
// and says why, with the SLAM's keyframes still written in their own frame.
TEST(Run, FindsAnMp4ClockDecadesFromTheGpsLogAndExplainsAHintThatMissesIt) {
  const std::string flight = testing::MakeTempDir("run_mp4_flight");
  SimulateArgs sim;
  sim.out_dir = flight;
  sim.force = true;
  sim.sets = {"flight.duration_s=36", "flight.lane_length_m=100", "flight.fps=5", "world.margin_m=60",
              "gps.formats=[csv]", "gps.t_vg_s=-1.3", "camera.format=mp4", "gps.lead_s=600", "gps.trail_s=300"};
  ASSERT_EQ(RunSimulate(sim), 0);
  double truth = 0.0;
  ConfigNode::LoadFile(flight + "/truth/scenario.yaml").Section("truth").Get("t_vg_flight_clock_s", &truth);
  ASSERT_GT(truth, 1.7e9);

  const std::string session = testing::MakeTempDir("run_mp4_session");
  ReplayRequest args;
  args.input = flight;
  args.out_dir = session;
  args.force = true;
  args.deterministic = true;
  const ReplayResult found = ReplayFlight(args, DefaultAppConfig(), [](const PipelineEvent&) {});
  ASSERT_TRUE(found.pipeline.georeferenced) << found.pipeline.no_georeference_reason;
  EXPECT_GT(found.pipeline.keyframes_in_mosaic, 0);
  const std::string sync = ReadAll(session + "/sync.json");
  EXPECT_NEAR(JsonNumber(sync, "t_vg_s"), truth, 0.1) << sync.substr(0, 800);
  EXPECT_GT(CsvRows(session + "/keyframes.csv"), 20);
  EXPECT_EQ(CsvRows(session + "/keyframes_map.csv"), CsvRows(session + "/keyframes.csv"));

  // `orthofuse run` exits 4 (kExitNoGeoreference) on exactly this result (app/run_command.cc).
  AppConfig config = DefaultAppConfig();
  config.sync.t_vg_hint_s = truth + 3 * 3600.0;
  const std::string missed = testing::MakeTempDir("run_mp4_missed");
  args.out_dir = missed;
  const ReplayResult lost = ReplayFlight(args, config, [](const PipelineEvent&) {});
  EXPECT_FALSE(lost.pipeline.georeferenced);
  EXPECT_NE(lost.pipeline.no_georeference_reason.find("hint"), std::string::npos)
      << lost.pipeline.no_georeference_reason;
  EXPECT_TRUE(fs::exists(missed + "/sync.json"));
  EXPECT_EQ(CsvRows(missed + "/keyframes.csv"), 0);
  EXPECT_GT(CsvRows(missed + "/keyframes_map.csv"), 20);
  EXPECT_FALSE(fs::exists(missed + "/mosaic.vrt"));
}

}  // namespace
}  // namespace orthofuse
