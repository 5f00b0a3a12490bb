// The feature SLAM on simulated flights: tracking accuracy against the truth, determinism,
// and loss + relocalisation over a blanked stretch of frames.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <map>

#include "app/sim/simulate.h"
#include "core/geometry/camera_io.h"
#include "core/sources/frame_source.h"
#include "core/slam/slam_system.h"
#include "app/eval/trajectory_eval.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

// One short simulated flight shared by the tests: 100 m up, 8 m/s, 10 frames/s, a lane, a
// turn and the next lane (26 s, 260 frames).
class SlamOnSimulatedFlight : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::MakeTempDir("slam_sim"));
    SimulateArgs sim;
    sim.out_dir = *dir_;
    sim.force = true;
    sim.sets = {"flight.duration_s=26", "flight.lane_length_m=120", "flight.fps=10", "world.margin_m=60",
                "gps.formats=[csv]"};
    ASSERT_EQ(RunSimulate(sim), 0);
    for (const TruthPoseRow& row : ReadTruthPosesCsv(*dir_ + "/truth/poses.csv")) truth_->push_back(row.pose);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }

  struct Result {
    SlamStats stats;
    std::vector<std::pair<int, TimedPose>> keyframes;
    std::vector<std::pair<int, TimedPose>> frames;
  };
  // Runs the SLAM (deterministic) over the flight; frames in [blank_from, blank_to) are black.
  static Result Run(int64_t max_frames = -1, int64_t blank_from = -1, int64_t blank_to = -1,
                    SlamOptions options = SlamOptions()) {
    const Camera camera = LoadCameraYaml(*dir_ + "/camera.yaml");
    options.deterministic = true;
    Slam slam(camera, options);
    std::unique_ptr<FrameSource> source = OpenFrameSource(*dir_, FrameSourceOptions());
    Frame frame;
    int64_t n = 0;
    while ((max_frames < 0 || n < max_frames) && source->Next(&frame)) {
      if (frame.index >= blank_from && frame.index < blank_to) frame.image.setTo(cv::Scalar::all(0));
      slam.Track(frame);
      slam.TakeMessages();
      ++n;
    }
    slam.Finish();
    return {slam.Stats(), slam.KeyframePoses(), slam.FramePoses()};
  }
  static TrajectoryEval Score(const std::vector<std::pair<int, TimedPose>>& poses, int map_id) {
    std::vector<TimedPose> est;
    for (const auto& [m, p] : poses) {
      if (m == map_id) est.push_back(p);
    }
    return EvaluateTrajectory(*truth_, est, TrajectoryEvalOptions());
  }

  static std::string* dir_;
  static std::vector<TimedPose>* truth_;
};

std::string* SlamOnSimulatedFlight::dir_ = nullptr;
std::vector<TimedPose>* SlamOnSimulatedFlight::truth_ = new std::vector<TimedPose>();

TEST_F(SlamOnSimulatedFlight, TracksTheWholeFlightWithinHalfAPercentOfAltitude) {
  const Result r = Run();
  SCOPED_TRACE(r.stats.BriefReport());
  EXPECT_EQ(r.stats.maps, 1);
  // Only the frames before the map exists are untracked.
  EXPECT_LE(r.stats.frames - r.stats.frames_tracked, 15);
  const TrajectoryEval frames = Score(r.frames, 0);
  const TrajectoryEval keyframes = Score(r.keyframes, 0);
  SCOPED_TRACE(frames.BriefReport());
  ASSERT_TRUE(frames.ate_valid);
  EXPECT_GE(frames.keyframes_matched, 240);
  EXPECT_LT(frames.ate_rmse_m, 0.5);     // 0.5 % of 100 m
  EXPECT_LT(keyframes.ate_rmse_m, 0.5);
  EXPECT_LT(frames.rpe_time.rotation_rmse_deg, 0.5);  // the local frame's rotation is arbitrary: RPE
  EXPECT_GE(r.keyframes.size(), 10u);
}

TEST_F(SlamOnSimulatedFlight, FramesSeenWhileInitialisingAreTrackedOnceTheMapExists) {
  const Result r = Run();
  SCOPED_TRACE(r.stats.BriefReport());
  EXPECT_GT(r.stats.frames_backfilled, 5);
  EXPECT_LE(r.stats.frames - r.stats.frames_tracked, 2);
  ASSERT_FALSE(r.keyframes.empty());
  EXPECT_TRUE(std::is_sorted(r.frames.begin(), r.frames.end(),
                             [](const auto& a, const auto& b) { return a.second.t_ns < b.second.t_ns; }));
  const TrajectoryEval all = Score(r.frames, 0);
  ASSERT_TRUE(all.ate_valid);
  // The frames outside (here: between) the initial pair of keyframes exist only through the
  // backfill: each within 0.5 % of the altitude of the truth after the flight's Sim3.
  ASSERT_GE(r.keyframes.size(), 2u);
  const TimestampNs kf0 = r.keyframes[0].second.t_ns, kf1 = r.keyframes[1].second.t_ns;
  int early = 0;
  for (const auto& [map_id, p] : r.frames) {
    const bool backfilled = p.t_ns < kf0 || (p.t_ns > kf0 && p.t_ns < kf1);
    if (!backfilled) continue;
    const auto truth = std::find_if(truth_->begin(), truth_->end(), [&](const TimedPose& t) { return t.t_ns == p.t_ns; });
    ASSERT_NE(truth, truth_->end());
    const Eigen::Vector3d aligned = all.truth_from_estimate * p.world_from_cam.translation;
    EXPECT_LT((aligned - truth->world_from_cam.translation).norm(), 0.5) << "frame at t " << p.t_ns;
    ++early;
  }
  EXPECT_GT(early, 0);
}

TEST_F(SlamOnSimulatedFlight, TheMapGrowsBackOverTheFramesBeforeItsFirstKeyframe) {
  // A narrow initialisation window (40 px instead of 150) loses its reference frame's
  // matches before the parallax suffices, so the map starts a few frames into the flight.
  // The frames before its first keyframe are then tracked backwards from it, with keyframes
  // of their own, and get poses as accurate as the rest.
  SlamOptions options;
  options.init_window_px = 40;
  options.init.min_parallax_deg = 4;
  const Result r = Run(120, -1, -1, options);
  SCOPED_TRACE(r.stats.BriefReport());
  EXPECT_EQ(r.stats.maps, 1);
  EXPECT_EQ(r.stats.frames_tracked, r.stats.frames);
  EXPECT_GE(r.stats.frames_tracked_backwards, 5);
  ASSERT_FALSE(r.frames.empty());
  EXPECT_EQ(r.frames.front().second.t_ns, truth_->front().t_ns);  // the first frame has a pose
  const TrajectoryEval all = Score(r.frames, 0);
  ASSERT_TRUE(all.ate_valid);
  EXPECT_LT(all.ate_rmse_m, 0.5);
}

TEST_F(SlamOnSimulatedFlight, DeterministicModeGivesTheSameKeyframes) {
  const Result a = Run(80);
  const Result b = Run(80);
  ASSERT_EQ(a.keyframes.size(), b.keyframes.size());
  ASSERT_GT(a.keyframes.size(), 2u);
  for (size_t i = 0; i < a.keyframes.size(); ++i) {
    EXPECT_EQ(a.keyframes[i].second.t_ns, b.keyframes[i].second.t_ns);
    EXPECT_EQ((a.keyframes[i].second.world_from_cam.translation - b.keyframes[i].second.world_from_cam.translation).norm(), 0.0);
  }
}

TEST_F(SlamOnSimulatedFlight, ABlankedStretchIsLostThenRecovered) {
  // 1.5 s of black frames in the middle of the first lane: the drone moves 12 m (84 px). With
  // the motion model's second-chance window narrowed to 20 px it cannot bridge that, so
  // tracking must relocalise against the keyframes (or restart a map).
  SlamOptions options;
  options.track_wide_radius_px = 20;
  const Result r = Run(-1, 100, 115, options);
  SCOPED_TRACE(r.stats.BriefReport());
  EXPECT_GE(r.stats.frames_lost, 15);
  // Either relocalised into the same map or restarted a second one; tracking resumes.
  EXPECT_TRUE(r.stats.relocalisations >= 1 || r.stats.maps == 2);
  EXPECT_GE(r.stats.frames_tracked, r.stats.frames - 15 - 15 - 25);
  int64_t after = 0;
  for (const auto& [m, p] : r.frames) after += p.t_ns > (*truth_)[120].t_ns ? 1 : 0;
  EXPECT_GE(after, 130);
  std::map<int, int> sizes;
  for (const auto& [m, p] : r.frames) ++sizes[m];
  int best = 0, best_n = 0;
  for (const auto& [m, n] : sizes) {
    if (n > best_n) best = m, best_n = n;
  }
  const TrajectoryEval e = Score(r.frames, best);
  SCOPED_TRACE(e.BriefReport());
  EXPECT_LT(e.ate_rmse_m, 1.0);
}

// Hilly ground (issue 5: no lost track on hilly ground, ATE <= 0.5 % of altitude): a short
// lane over hills of +-20 m with a 150 m wavelength (the height above the ground under the
// drone varies between ~80 and ~120 m), 16 s at 10 frames/s.
TEST(SlamOnHillyFlight, TracksWithinHalfAPercentOfAltitude) {
  const std::string dir = testing::MakeTempDir("slam_hills");
  SimulateArgs sim;
  sim.out_dir = dir;
  sim.force = true;
  sim.sets = {"flight.duration_s=16", "flight.lane_length_m=140", "flight.fps=10", "world.margin_m=60",
              "world.relief=hills", "world.relief_amplitude_m=20", "world.relief_wavelength_m=150",
              "gps.formats=[csv]"};
  ASSERT_EQ(RunSimulate(sim), 0);
  std::vector<TimedPose> truth;
  for (const TruthPoseRow& row : ReadTruthPosesCsv(dir + "/truth/poses.csv")) truth.push_back(row.pose);
  SlamOptions options;
  options.deterministic = true;
  Slam slam(LoadCameraYaml(dir + "/camera.yaml"), options);
  std::unique_ptr<FrameSource> source = OpenFrameSource(dir, FrameSourceOptions());
  Frame frame;
  while (source->Next(&frame)) {
    slam.Track(frame);
    slam.TakeMessages();
  }
  slam.Finish();
  const SlamStats stats = slam.Stats();
  SCOPED_TRACE(stats.BriefReport());
  EXPECT_EQ(stats.maps, 1);
  EXPECT_EQ(stats.relocalisations, 0);
  EXPECT_LE(stats.frames - stats.frames_tracked, 15);  // only before the map exists
  std::vector<TimedPose> est;
  for (const auto& [m, p] : slam.FramePoses()) est.push_back(p);
  const TrajectoryEval e = EvaluateTrajectory(truth, est, TrajectoryEvalOptions());
  SCOPED_TRACE(e.BriefReport());
  ASSERT_TRUE(e.ate_valid);
  EXPECT_GE(e.keyframes_matched, 145);
  EXPECT_LT(e.ate_rmse_m, 0.5);  // 0.5 % of 100 m
}

}  // namespace
}  // namespace orthofuse
