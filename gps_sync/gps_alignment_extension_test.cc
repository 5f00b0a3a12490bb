#include "gps_sync/gps_alignment_extension.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include "core/base/random.h"

namespace orthofuse {
namespace {

const Geodetic kOrigin{47.3769, 8.5417, 400.0};

// A weaving flight, 10 m/s east with +-30 m north, 100 m up.
Eigen::Vector3d Truth(double t) {
  return Eigen::Vector3d(10.0 * t, 30.0 * std::sin(0.1 * t), 100.0 + 5.0 * std::sin(0.05 * t));
}

Sim3d TrueEnuFromLocal() {
  return Sim3d(50.0, Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.1, 0.2, 1.0).normalized())),
               Eigen::Vector3d(30.0, -20.0, 5.0));
}

struct World {
  std::vector<GpsFix> fixes;
  std::vector<SyncKeyframe> keyframes;
};

// 90 s of flight, GPS at 5 Hz (2 m / 4 m noise) on the video clock (t_vg = 0 known) with no
// fixes in [20, 30) s, keyframes every 0.5 s.
World MakeWorld() {
  World w;
  Rng rng(5);
  const LocalEnu enu(kOrigin);
  for (int i = 0; i <= 450; ++i) {
    const double t = 0.2 * i;
    if (i >= 100 && i < 150) continue;  // [20, 30) s
    const Eigen::Vector3d p =
        Truth(t) + Eigen::Vector3d(rng.Gaussian(2.0), rng.Gaussian(2.0), rng.Gaussian(4.0));
    const Geodetic g = enu.Reverse(p);
    GpsFix f;
    f.t_g_ns = SecondsToNs(t);
    f.lat_deg = g.lat_deg;
    f.lon_deg = g.lon_deg;
    f.alt_m = g.alt_m;
    w.fixes.push_back(f);
  }
  int64_t id = 0;
  for (double t = 0.0; t <= 90.0; t += 0.5) {
    w.keyframes.push_back({id++, SecondsToNs(t), TrueEnuFromLocal().Inverse() * Truth(t), 0});
  }
  return w;
}

class GpsAlignmentExtensionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    world_ = MakeWorld();
    TimeSyncOptions o;
    o.known_t_vg_s = 0.0;
    sync_ = std::make_unique<TimeSync>(world_.fixes, LocalEnu(kOrigin), o);
    for (const SyncKeyframe& kf : world_.keyframes) sync_->AddKeyframe(kf);
    ASSERT_TRUE(sync_->Update(true));
    for (const SyncKeyframe& kf : world_.keyframes) clocks_[kf.id] = {kf.t_v_ns, kf.map_id};
  }

  World world_;
  std::unique_ptr<TimeSync> sync_;
  std::map<int64_t, GpsKeyframeClock> clocks_;
};

// Pose blocks (cam_from_world) of a nadir-looking camera at centre c_local.
BaPoseBlock PoseAt(const Eigen::Vector3d& c_local, double yaw) {
  const Eigen::Quaterniond world_from_cam =
      Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())) *
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
  const Eigen::Quaterniond cam_from_world = world_from_cam.conjugate();
  const Eigen::Vector3d t = -(cam_from_world * c_local);
  BaPoseBlock b;
  b.q[0] = cam_from_world.x();
  b.q[1] = cam_from_world.y();
  b.q[2] = cam_from_world.z();
  b.q[3] = cam_from_world.w();
  for (int k = 0; k < 3; ++k) b.t[k] = t[k];
  return b;
}

Eigen::Vector3d Centre(const BaPoseBlock& b) {
  const Eigen::Quaterniond q(b.q[3], b.q[0], b.q[1], b.q[2]);
  return -(q.conjugate() * Eigen::Vector3d(b.t[0], b.t[1], b.t[2]));
}

TEST_F(GpsAlignmentExtensionTest, PullsCameraCentresOntoGps) {
  GpsAlignmentExtension gps(*sync_, clocks_);
  // 20 keyframes in the outage have no GPS.
  EXPECT_EQ(gps.num_keyframes_with_gps(), static_cast<int>(world_.keyframes.size()) - 20);
  EXPECT_FALSE(gps.HasGps(45));  // t = 22.5 s
  EXPECT_TRUE(gps.HasGps(10));
  EXPECT_TRUE(gps.FixesGauge());

  // The SLAM map drifted: every centre off by 8 m (in ENU terms) plus a random 2 m.
  const Sim3d enu_from_local = sync_->published().enu_from_local.at(0);
  Rng rng(3);
  std::vector<BaPoseBlock> blocks(world_.keyframes.size());
  std::vector<Eigen::Vector3d> initial(world_.keyframes.size());
  std::map<int64_t, BaPoseBlock*> poses;
  ceres::Problem problem;
  for (size_t i = 0; i < world_.keyframes.size(); ++i) {
    const SyncKeyframe& kf = world_.keyframes[i];
    const Eigen::Vector3d drift_enu =
        Eigen::Vector3d(8.0, -3.0, 1.0) +
        Eigen::Vector3d(rng.Gaussian(2.0), rng.Gaussian(2.0), rng.Gaussian(2.0));
    const Eigen::Vector3d c_local =
        kf.position_in_local + enu_from_local.rotation.conjugate() * drift_enu / enu_from_local.scale;
    blocks[i] = PoseAt(c_local, 0.1 * static_cast<double>(i));
    initial[i] = Centre(blocks[i]);
    problem.AddParameterBlock(blocks[i].q, 4, new ceres::EigenQuaternionManifold());
    problem.AddParameterBlock(blocks[i].t, 3);
    // The reprojection terms would hold the rotations; here they are fixed so that the
    // GPS term alone decides the centres.
    problem.SetParameterBlockConstant(blocks[i].q);
    poses[kf.id] = &blocks[i];
  }
  gps.AddResiduals(poses, &problem);
  EXPECT_EQ(gps.num_residuals_added(), gps.num_keyframes_with_gps());
  EXPECT_EQ(problem.NumResidualBlocks(), gps.num_keyframes_with_gps());
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::SPARSE_SCHUR;
  options.max_num_iterations = 50;
  options.function_tolerance = 1e-14;
  options.gradient_tolerance = 1e-14;
  options.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  ASSERT_TRUE(summary.IsSolutionUsable()) << summary.FullReport();
  gps.OnSolved(poses);
  EXPECT_LT(gps.solved_rms_m(), 1e-3);
  double sum_truth = 0.0, sum_before = 0.0;
  int n = 0;
  for (size_t i = 0; i < world_.keyframes.size(); ++i) {
    const SyncKeyframe& kf = world_.keyframes[i];
    const Eigen::Vector3d c_enu = enu_from_local * Centre(blocks[i]);
    Eigen::Vector3d p_gps;
    if (!sync_->GpsAtVideoTime(kf.t_v_ns, &p_gps, nullptr)) {
      // No GPS term: the centre did not move.
      EXPECT_LT((Centre(blocks[i]) - initial[i]).norm(), 1e-12);
      continue;
    }
    EXPECT_LT((c_enu - p_gps).norm(), 1e-3) << kf.id;
    const Eigen::Vector3d truth = Truth(NsToSeconds(kf.t_v_ns));
    sum_truth += (c_enu - truth).head<2>().squaredNorm();
    sum_before += (enu_from_local * initial[i] - truth).head<2>().squaredNorm();
    ++n;
  }
  // Each centre sits on its interpolated fix: the GPS noise, no longer the 8 m drift.
  const double rms_truth = std::sqrt(sum_truth / n), rms_before = std::sqrt(sum_before / n);
  std::printf("[measured] BA GPS term alone: horizontal centre error vs truth %.2f m RMS "
              "before, %.2f m after\n", rms_before, rms_truth);
  EXPECT_GT(rms_before, 8.0);
  EXPECT_LT(rms_truth, 3.5);
}

TEST_F(GpsAlignmentExtensionTest, ResidualIsWhitenedByTheGpsCovariance) {
  const SyncKeyframe& kf = world_.keyframes[10];
  std::map<int64_t, GpsKeyframeClock> one = {{kf.id, clocks_[kf.id]}};
  GpsAlignmentExtension gps(*sync_, one);
  EXPECT_FALSE(gps.FixesGauge());  // a single keyframe cannot fix the gauge
  Eigen::Vector3d p_gps;
  Eigen::Matrix3d cov;
  ASSERT_TRUE(sync_->GpsAtVideoTime(kf.t_v_ns, &p_gps, &cov));
  const Sim3d s = sync_->published().enu_from_local.at(0);
  // Put the centre 1 m east and 1 m up of the GPS position.
  const Eigen::Vector3d e(1.0, 0.0, 1.0);
  BaPoseBlock block = PoseAt(s.Inverse() * (p_gps + e), 0.3);
  ceres::Problem problem;
  std::map<int64_t, BaPoseBlock*> poses = {{kf.id, &block}};
  gps.AddResiduals(poses, &problem);
  double cost = 0.0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  EXPECT_NEAR(cost, 0.5 * e.dot(cov.inverse() * e), 1e-9);  // inside Huber's quadratic part
}

TEST_F(GpsAlignmentExtensionTest, BundleAdjustmentFollowsGpsScaleAndPosition) {
  // A nadir camera over a ground grid; the SLAM map is off by a similarity (5 % scale, a
  // tilt, 5 m) that reprojection alone cannot see. With the GPS term (no keyframe held
  // fixed: the GPS fixes the gauge) the BA brings the map onto the georeference.
  const Sim3d enu_from_local = sync_->published().enu_from_local.at(0);
  const Sim3d local_from_enu = enu_from_local.Inverse();
  const Sim3d error(1.05, Eigen::Quaterniond(Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitX())),
                    Eigen::Vector3d(0.1, 0.0, 0.0));  // in local units (0.1 = 5 m)
  BundleAdjustmentProblem ba;
  ba.intrinsics = {500.0, 500.0, 320.0, 240.0};
  std::map<int64_t, GpsKeyframeClock> clocks;
  std::vector<Rigid3d> truth_cam_from_local;
  for (int i = 0; i < 40; ++i) {
    const SyncKeyframe& kf = world_.keyframes[4 * i];  // every 2 s
    const Eigen::Quaterniond enu_from_cam(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
    const Rigid3d local_from_cam(local_from_enu.rotation * enu_from_cam,
                                 local_from_enu * Truth(NsToSeconds(kf.t_v_ns)));
    truth_cam_from_local.push_back(local_from_cam.Inverse());
    const Rigid3d perturbed(error.rotation * local_from_cam.rotation, error * local_from_cam.translation);
    ba.keyframes.push_back({kf.id, perturbed.Inverse(), false});
    clocks[kf.id] = {kf.t_v_ns, 0};
  }
  Rng rng(8);
  int64_t point_id = 0;
  for (double x = -60.0; x <= 860.0; x += 12.0) {
    for (double y = -90.0; y <= 90.0; y += 12.0) {
      const Eigen::Vector3d p_local = local_from_enu * Eigen::Vector3d(x, y, 5.0 * std::sin(x / 40.0));
      bool seen = false;
      for (size_t k = 0; k < ba.keyframes.size(); ++k) {
        Eigen::Vector2d px;
        if (!ProjectPinhole(ba.intrinsics, truth_cam_from_local[k], p_local, &px)) continue;
        if (px.x() < 0 || px.y() < 0 || px.x() > 640 || px.y() > 480) continue;
        px += Eigen::Vector2d(rng.Gaussian(0.5), rng.Gaussian(0.5));
        ba.observations.push_back({ba.keyframes[k].id, point_id, px, 1.0});
        seen = true;
      }
      if (seen) ba.points.push_back({point_id++, error * p_local, false});
    }
  }
  auto centre_rms = [&](const BundleAdjustmentProblem& problem) {
    double sum = 0.0;
    for (size_t k = 0; k < problem.keyframes.size(); ++k) {
      const Eigen::Vector3d c = enu_from_local * problem.keyframes[k].cam_from_world.Inverse().translation;
      sum += (c - Truth(NsToSeconds(clocks[problem.keyframes[k].id].t_v_ns))).squaredNorm();
    }
    return std::sqrt(sum / problem.keyframes.size());
  };
  const double before = centre_rms(ba);
  GpsAlignmentExtension gps(*sync_, clocks);
  ASSERT_TRUE(gps.FixesGauge());
  BundleAdjustmentOptions options;
  options.max_iterations = 50;
  options.max_solver_time_s = 20.0;
  BundleAdjustmentSummary summary;
  ASSERT_TRUE(SolveBundleAdjustment(options, &ba, &gps, &summary, nullptr)) << summary.BriefReport();
  const double after = centre_rms(ba);
  std::printf("[measured] BA + GPS (%d kf with GPS of %zu, %zu obs): centres vs truth %.2f m RMS "
              "before, %.2f m after; %s\n", gps.num_residuals_added(), ba.keyframes.size(),
              ba.observations.size(), before, after, summary.BriefReport().c_str());
  EXPECT_GT(before, 10.0);
  EXPECT_LT(after, 1.5);  // 35 GPS terms of 2 m / 4 m noise, averaged by a 7-dof map motion
  EXPECT_LT(summary.final_rms_px, 1.0);
}

TEST_F(GpsAlignmentExtensionTest, GaugeNeedsThreeNonCollinearKeyframes) {
  std::map<int64_t, GpsKeyframeClock> two = {{0, clocks_[0]}, {100, clocks_[100]}};
  EXPECT_FALSE(GpsAlignmentExtension(*sync_, two).FixesGauge());
  // Three keyframes 0.5 s apart: all but on a line.
  std::map<int64_t, GpsKeyframeClock> line = {{0, clocks_[0]}, {1, clocks_[1]}, {2, clocks_[2]}};
  EXPECT_FALSE(GpsAlignmentExtension(*sync_, line).FixesGauge());
  std::map<int64_t, GpsKeyframeClock> spread = {{0, clocks_[0]}, {100, clocks_[100]},
                                               {170, clocks_[170]}};
  EXPECT_TRUE(GpsAlignmentExtension(*sync_, spread).FixesGauge());
  // Keyframes of a map without a georeference get no term.
  std::map<int64_t, GpsKeyframeClock> other_map = {{0, {clocks_[0].t_v_ns, 7}}};
  EXPECT_EQ(GpsAlignmentExtension(*sync_, other_map).num_keyframes_with_gps(), 0);
  GpsAlignmentOptions bad;
  bad.huber_threshold = 0.0;
  EXPECT_THROW(GpsAlignmentExtension(*sync_, clocks_, bad), std::invalid_argument);
}

}  // namespace
}  // namespace orthofuse
