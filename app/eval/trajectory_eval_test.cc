#include "app/eval/trajectory_eval.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

// A lawnmower-ish flight: 60 s at 10 Hz, 8 m/s, gentle climb and yaw, camera looking down.
std::vector<TimedPose> MakeTruth() {
  std::vector<TimedPose> truth;
  for (int i = 0; i <= 600; ++i) {
    const double t = 0.1 * i;
    const double yaw = 0.3 * std::sin(0.1 * t);
    const Eigen::Quaterniond down(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
    const Eigen::Quaterniond q = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * down;
    const Eigen::Vector3d p(8.0 * t, 40.0 * std::sin(0.15 * t), 100.0 + 0.2 * t);
    truth.push_back({SecondsToNs(t), Rigid3d(q, p)});
  }
  return truth;
}

// Keyframes every 0.73 s (between truth samples), taken from the interpolated truth.
std::vector<TimedPose> SampleKeyframes(const std::vector<TimedPose>& truth) {
  std::vector<TimedPose> kf;
  for (double t = 0.05; t < 59.9; t += 0.73) {
    Rigid3d p;
    EXPECT_TRUE(InterpolateTruth(truth, SecondsToNs(t), 1.0, &p));
    kf.push_back({SecondsToNs(t), p});
  }
  return kf;
}

TEST(TrajectoryEval, PerfectTrajectoryScoresZero) {
  const std::vector<TimedPose> truth = MakeTruth();
  const std::vector<TimedPose> kf = SampleKeyframes(truth);
  const TrajectoryEval e = EvaluateTrajectory(truth, kf, TrajectoryEvalOptions());
  EXPECT_EQ(e.keyframes_matched, e.keyframes_total);
  EXPECT_NEAR(e.position_error_m.max, 0.0, 1e-9);
  EXPECT_NEAR(e.rotation_error_deg.max, 0.0, 1e-6);
  ASSERT_TRUE(e.ate_valid);
  EXPECT_NEAR(e.ate_rmse_m, 0.0, 1e-6);
  EXPECT_NEAR(e.estimate_scale, 1.0, 1e-9);
  EXPECT_GT(e.rpe_time.pairs, 50);
  EXPECT_NEAR(e.rpe_time.translation_rmse_m, 0.0, 1e-9);
  EXPECT_NEAR(e.rpe_time.rotation_rmse_deg, 0.0, 1e-6);
  EXPECT_GT(e.rpe_path.pairs, 10);
  EXPECT_NEAR(e.rpe_path.translation_rmse_pct, 0.0, 1e-9);
  EXPECT_GT(e.truth_path_length_m, 480.0);
}

TEST(TrajectoryEval, KnownSim3IsRecoveredByAlignment) {
  const std::vector<TimedPose> truth = MakeTruth();
  std::vector<TimedPose> kf = SampleKeyframes(truth);
  const Sim3d est_from_truth(
      1.3, Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, -0.3, 1).normalized())),
      Eigen::Vector3d(12.0, -7.0, 3.0));
  std::vector<Eigen::Vector3d> displacement;
  for (TimedPose& k : kf) {
    const Eigen::Vector3d before = k.world_from_cam.translation;
    k.world_from_cam = est_from_truth.TransformPose(k.world_from_cam);
    displacement.push_back(k.world_from_cam.translation - before);
  }
  const TrajectoryEval e = EvaluateTrajectory(truth, kf, TrajectoryEvalOptions());
  ASSERT_TRUE(e.ate_valid);
  EXPECT_NEAR(e.ate_rmse_m, 0.0, 1e-6);
  EXPECT_NEAR(e.estimate_scale, 1.3, 1e-9);
  EXPECT_GT(e.ate_se3_rmse_m, 10.0);  // a rigid fit cannot absorb the scale
  ASSERT_EQ(e.per_keyframe.size(), displacement.size());
  std::vector<double> norms;
  for (size_t i = 0; i < displacement.size(); ++i) {
    EXPECT_NEAR((e.per_keyframe[i].position_error_m - displacement[i]).norm(), 0.0, 1e-9);
    EXPECT_NEAR(e.per_keyframe[i].rotation_error_deg, 0.4 * 180.0 / M_PI, 1e-6);
    norms.push_back(displacement[i].norm());
  }
  const ErrorStats expected = ErrorStats::Of(norms);
  EXPECT_NEAR(e.position_error_m.rmse, expected.rmse, 1e-9);
  EXPECT_NEAR(e.position_error_m.max, expected.max, 1e-9);
}

TEST(TrajectoryEval, ConstantOffsetGivesAbsoluteErrorAndZeroRpe) {
  const std::vector<TimedPose> truth = MakeTruth();
  std::vector<TimedPose> kf = SampleKeyframes(truth);
  for (TimedPose& k : kf) k.world_from_cam.translation += Eigen::Vector3d(3.0, 4.0, -2.0);
  const TrajectoryEval e = EvaluateTrajectory(truth, kf, TrajectoryEvalOptions());
  EXPECT_NEAR(e.horizontal_error_m.rmse, 5.0, 1e-9);
  EXPECT_NEAR(e.horizontal_error_m.median, 5.0, 1e-9);
  EXPECT_NEAR(e.vertical_error_m.mean, 2.0, 1e-9);
  EXPECT_NEAR(e.position_error_m.max, std::sqrt(29.0), 1e-9);
  EXPECT_NEAR(e.ate_rmse_m, 0.0, 1e-6);
  EXPECT_NEAR(e.rpe_time.translation_rmse_m, 0.0, 1e-9);
}

TEST(TrajectoryEval, RpeSeesADrift) {
  const std::vector<TimedPose> truth = MakeTruth();
  std::vector<TimedPose> kf = SampleKeyframes(truth);
  // 1 % scale drift along x: 10 % of a ~500 m path gives ~0.5 m error per pair at most.
  for (TimedPose& k : kf) k.world_from_cam.translation.x() *= 1.01;
  const TrajectoryEval e = EvaluateTrajectory(truth, kf, TrajectoryEvalOptions());
  EXPECT_GT(e.rpe_path.translation_rmse_pct, 0.3);
  EXPECT_LT(e.rpe_path.translation_rmse_pct, 1.1);
  EXPECT_GT(e.rpe_time.translation_rmse_m, 0.05);
}

TEST(TrajectoryEval, KeyframesOutsideTheTruthAreNotMatched) {
  const std::vector<TimedPose> truth = MakeTruth();
  std::vector<TimedPose> kf = SampleKeyframes(truth);
  kf.push_back({SecondsToNs(75.0), Rigid3d()});
  const TrajectoryEval e = EvaluateTrajectory(truth, kf, TrajectoryEvalOptions());
  EXPECT_EQ(e.keyframes_matched + 1, e.keyframes_total);
}

TEST(TrajectoryCsv, ReadsKeyframesAndTruth) {
  const std::string dir = testing::MakeTempDir("trajcsv");
  const std::string kf = testing::WriteFile(
      dir + "/keyframes.csv",
      "time,lat,lon,alt,qw,qx,qy,qz\n2.5,27.1,112.7,150,0,1,0,0\n1.0,27.2,112.8,151,2,0,0,0\n");
  const std::vector<KeyframeRow> rows = ReadKeyframesCsv(kf);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].t_v_ns, 1000000000);
  EXPECT_DOUBLE_EQ(rows[0].world_from_cam_rotation.w(), 1.0);
  EXPECT_EQ(rows[0].line, 3);
  const std::string poses = testing::WriteFile(
      dir + "/poses.csv",
      "time,x_east,y_north,z_up,qw,qx,qy,qz,lat,lon,alt\n0.0,1,2,3,1,0,0,0,27,112,100\n");
  const std::vector<TruthPoseRow> truth = ReadTruthPosesCsv(poses);
  ASSERT_EQ(truth.size(), 1u);
  EXPECT_DOUBLE_EQ(truth[0].pose.world_from_cam.translation.y(), 2.0);
  EXPECT_DOUBLE_EQ(truth[0].alt_m, 100.0);
}

void ExpectInputError(const std::string& path, bool keyframes, const std::string& needle) {
  try {
    if (keyframes) ReadKeyframesCsv(path);
    else ReadTruthPosesCsv(path);
    ADD_FAILURE() << "no InputError for " << path;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(TrajectoryCsv, BadInputNamesFileLineAndColumn) {
  const std::string dir = testing::MakeTempDir("trajcsv_bad");
  ExpectInputError(testing::WriteFile(dir + "/a.csv", "time,lat,lon,alt,qw,qx,qy\n1,2,3,4,1,0,0\n"),
                   true, "a.csv:1: missing column 'qz'");
  ExpectInputError(
      testing::WriteFile(dir + "/b.csv", "time,lat,lon,alt,qw,qx,qy,qz\n1,2,3,4,1,0,0,0\n1,2,x,4,1,0,0,0\n"),
      true, "b.csv:3: 'lon' is not a finite number");
  ExpectInputError(testing::WriteFile(dir + "/c.csv", "time,lat,lon,alt,qw,qx,qy,qz\n1,2,3\n"), true,
                   "c.csv:2: 3 fields");
  ExpectInputError(testing::WriteFile(dir + "/d.csv", "time,lat,lon,alt,qw,qx,qy,qz\n1,2,3,4,0,0,0,0\n"),
                   true, "d.csv:2: quaternion");
  ExpectInputError(
      testing::WriteFile(dir + "/e.csv", "time,x_east,y_north,z_up,qw,qx,qy,qz,lat,lon,alt\n"
                                         "1,0,0,0,1,0,0,0,0,0,0\n1,0,0,0,1,0,0,0,0,0,0\n"),
      false, "e.csv:3: time does not increase");
  ExpectInputError(dir + "/missing.csv", true, "missing.csv: cannot open");
  ExpectInputError(testing::WriteFile(dir + "/f.csv", "time,lat,lon,alt,qw,qx,qy,qz\n"), true,
                   "no data rows");
}

}  // namespace
}  // namespace orthofuse
