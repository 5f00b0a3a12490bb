#include "core/slam/bundle_adjuster.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <iostream>
#include <map>
#include <set>
#include <vector>

#include "core/base/median.h"
#include "core/base/random.h"
#include "core/geometry/sim3.h"

namespace orthofuse {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr int kWidth = 640, kHeight = 480;

PinholeIntrinsics TestIntrinsics() { return {500.0, 500.0, 319.5, 239.5}; }

// The defaults without the wall-clock cap: only iteration and tolerance limits, however loaded.
BundleAdjustmentOptions TestOptions() {
  BundleAdjustmentOptions options;
  options.max_solver_time_s = 600.0;
  return options;
}

// Rough ground: a few metres of rolling relief plus roughness, metres (world z up).
double GroundHeight(double x, double y) {
  return 4.0 * std::sin(x / 17.0) * std::cos(y / 23.0) + 2.0 * std::sin(0.1 * (x + y)) +
         1.5 * std::sin(0.7 * x + 0.3) * std::sin(0.9 * y);
}

// Roofs and trees: a third of the points stand 3-15 m above the ground.
double Clutter(Rng* rng) { return rng->Uniform() < 1.0 / 3.0 ? rng->Uniform(3.0, 15.0) : 0.0; }

// A nadir camera (optical axis down, image x along the heading) at `centre`, with `yaw` about
// world z and a small tilt, as world_from_cam.
Rigid3d NadirWorldFromCam(const Eigen::Vector3d& centre, double yaw, double tilt_x, double tilt_y) {
  Eigen::Matrix3d nadir;
  nadir << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // columns: cam x, y, z in the world
  const Eigen::Quaterniond r = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                               Eigen::Quaterniond(nadir) *
                               Eigen::AngleAxisd(tilt_x, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(tilt_y, Eigen::Vector3d::UnitY());
  return Rigid3d(r.normalized(), centre);
}

Eigen::Vector3d RandomUnit(Rng* rng) {
  Eigen::Vector3d v(rng->Gaussian(), rng->Gaussian(), rng->Gaussian());
  return v.normalized();
}

struct Scene {
  std::vector<Rigid3d> cam_from_world;  // truth
  std::vector<Eigen::Vector3d> points;  // truth
  BundleAdjustmentProblem problem;      // truth poses and points, noisy pixels
};

// `num_keyframes` nadir keyframes 100 m above the ground along a line, then a 90-degree turn;
// `num_points` ground points, each observed wherever it projects into the 640x480 image.
Scene MakeAerialScene(int num_keyframes, int num_points, double spacing_m, uint64_t seed) {
  Rng rng(seed);
  Scene scene;
  scene.problem.intrinsics = TestIntrinsics();
  const int straight = (num_keyframes * 7 + 6) / 12;
  Eigen::Vector2d xy(0.0, 0.0);
  double yaw = 0.0;
  for (int k = 0; k < num_keyframes; ++k) {
    if (k >= straight) yaw = std::min(M_PI / 2, yaw + M_PI / 4);
    if (k > 0) xy += spacing_m * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
    const Eigen::Vector3d centre(xy.x(), xy.y(), 100.0 + rng.Uniform(-2.0, 2.0));
    const Rigid3d world_from_cam =
        NadirWorldFromCam(centre, yaw, rng.Uniform(-2, 2) * kDeg, rng.Uniform(-2, 2) * kDeg);
    scene.cam_from_world.push_back(world_from_cam.Inverse());
    scene.problem.keyframes.push_back({100 + k, scene.cam_from_world.back(), false});
  }
  const PinholeIntrinsics& intr = scene.problem.intrinsics;
  for (int i = 0; i < num_points; ++i) {
    // Through a random pixel of a random keyframe down to the ground.
    const Rigid3d world_from_cam = scene.cam_from_world[rng.Int(0, num_keyframes - 1)].Inverse();
    const Eigen::Vector3d ray =
        world_from_cam.rotation *
        Eigen::Vector3d((rng.Uniform(10, kWidth - 10) - intr.cx) / intr.fx,
                        (rng.Uniform(10, kHeight - 10) - intr.cy) / intr.fy, 1.0);
    const double s = -world_from_cam.translation.z() / ray.z();
    const Eigen::Vector3d on_plane = world_from_cam.translation + s * ray;
    scene.points.emplace_back(on_plane.x(), on_plane.y(),
                              GroundHeight(on_plane.x(), on_plane.y()) + Clutter(&rng));
    scene.problem.points.push_back({5000 + i, scene.points.back(), false});
    for (int k = 0; k < num_keyframes; ++k) {
      Eigen::Vector2d px;
      if (!ProjectPinhole(intr, scene.cam_from_world[k], scene.points.back(), &px)) continue;
      if (px.x() < 0 || px.y() < 0 || px.x() > kWidth - 1 || px.y() > kHeight - 1) continue;
      px += Eigen::Vector2d(rng.Gaussian(0.5), rng.Gaussian(0.5));
      scene.problem.observations.push_back({100 + k, 5000 + i, px, 1.0});
    }
  }
  return scene;
}

// Moves non-fixed keyframe centres by 1 m and turns them by 1 degree; moves points by 2 m.
void Perturb(uint64_t seed, BundleAdjustmentProblem* problem) {
  Rng rng(seed, 7);
  for (BaKeyframe& kf : problem->keyframes) {
    if (kf.fixed) continue;
    Rigid3d world_from_cam = kf.cam_from_world.Inverse();
    world_from_cam.translation += 1.0 * RandomUnit(&rng);
    world_from_cam.rotation =
        (world_from_cam.rotation * Eigen::AngleAxisd(1.0 * kDeg, RandomUnit(&rng))).normalized();
    kf.cam_from_world = world_from_cam.Inverse();
  }
  for (BaPoint& p : problem->points) {
    if (!p.fixed) p.p_in_world += 2.0 * RandomUnit(&rng);
  }
}

Eigen::Vector3d Centre(const Rigid3d& cam_from_world) {
  return cam_from_world.Inverse().translation;
}

struct PoseErrors {
  double max_centre_m = 0.0;
  double max_rotation_deg = 0.0;
  double median_point_m = 0.0;
};

// Errors after the Sim3 (Umeyama on the camera centres) that best maps the estimate onto
// the truth, so that a free gauge does not count as error.
PoseErrors AlignedErrors(const Scene& scene, const BundleAdjustmentProblem& estimate) {
  std::vector<Eigen::Vector3d> est, truth;
  for (size_t k = 0; k < scene.cam_from_world.size(); ++k) {
    est.push_back(Centre(estimate.keyframes[k].cam_from_world));
    truth.push_back(Centre(scene.cam_from_world[k]));
  }
  Sim3d truth_from_est;
  EXPECT_TRUE(UmeyamaFit(est, truth, /*with_scale=*/true, &truth_from_est));
  PoseErrors errors;
  for (size_t k = 0; k < est.size(); ++k) {
    errors.max_centre_m =
        std::max(errors.max_centre_m, (truth_from_est * est[k] - truth[k]).norm());
    const Rigid3d world_from_cam =
        truth_from_est.TransformPose(estimate.keyframes[k].cam_from_world.Inverse());
    errors.max_rotation_deg = std::max(
        errors.max_rotation_deg, RotationAngle(scene.cam_from_world[k] * world_from_cam) / kDeg);
  }
  std::vector<double> point_errors;
  for (size_t i = 0; i < scene.points.size(); ++i) {
    point_errors.push_back(
        (truth_from_est * estimate.points[i].p_in_world - scene.points[i]).norm());
  }
  std::nth_element(point_errors.begin(), point_errors.begin() + point_errors.size() / 2,
                   point_errors.end());
  errors.median_point_m = point_errors[point_errors.size() / 2];
  return errors;
}

void ExpectSameProblem(const BundleAdjustmentProblem& a, const BundleAdjustmentProblem& b) {
  ASSERT_EQ(a.keyframes.size(), b.keyframes.size());
  for (size_t k = 0; k < a.keyframes.size(); ++k) {
    EXPECT_EQ(a.keyframes[k].cam_from_world.ToMatrix4(), b.keyframes[k].cam_from_world.ToMatrix4());
  }
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i)
    EXPECT_EQ(a.points[i].p_in_world, b.points[i].p_in_world);
}

TEST(BundleAdjuster, PerturbedAerialSceneConverges) {
  Scene scene = MakeAerialScene(12, 800, 15.0, 1);
  BundleAdjustmentProblem& problem = scene.problem;
  problem.keyframes[0].fixed = true;
  problem.keyframes[1].fixed = true;
  Perturb(2, &problem);
  const BundleAdjustmentProblem before = problem;
  BundleAdjustmentSummary summary;
  std::vector<int> outliers;
  ASSERT_TRUE(SolveBundleAdjustment(TestOptions(), &problem, nullptr, &summary, &outliers))
      << summary.message;
  EXPECT_TRUE(summary.usable);
  EXPECT_EQ(summary.num_keyframes, 12);
  EXPECT_EQ(summary.num_fixed_keyframes, 2);
  EXPECT_EQ(summary.num_points, 800);
  EXPECT_GT(summary.initial_rms_px, 5.0);
  EXPECT_LT(summary.final_rms_px, 0.8);
  EXPECT_GT(summary.iterations, 0);
  EXPECT_LT(outliers.size(), problem.observations.size() / 1000 + 1);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(problem.keyframes[k].cam_from_world.translation,
              before.keyframes[k].cam_from_world.translation);
    EXPECT_EQ(problem.keyframes[k].cam_from_world.rotation.coeffs(),
              before.keyframes[k].cam_from_world.rotation.coeffs());
  }
  // The noise alone leaves ~0.1-0.2 m and ~0.1 degree along this 12-keyframe strip (held at
  // one end by two keyframes 15 m apart): bound the error to truth loosely, and check that
  // the solve reached the optimum that the same data has when started from the truth.
  const PoseErrors errors = AlignedErrors(scene, problem);
  EXPECT_LT(errors.max_centre_m, 0.25);     // perturbation: 1 m
  EXPECT_LT(errors.max_rotation_deg, 0.2);  // perturbation: 1 degree
  EXPECT_LT(errors.median_point_m, 0.3);    // perturbation: 2 m
  BundleAdjustmentProblem from_truth = scene.problem;
  for (size_t k = 0; k < scene.cam_from_world.size(); ++k) {
    from_truth.keyframes[k].cam_from_world = scene.cam_from_world[k];
  }
  for (size_t i = 0; i < scene.points.size(); ++i)
    from_truth.points[i].p_in_world = scene.points[i];
  ASSERT_TRUE(SolveBundleAdjustment(TestOptions(), &from_truth, nullptr, nullptr, nullptr));
  double max_gap_m = 0.0;
  for (size_t k = 0; k < scene.cam_from_world.size(); ++k) {
    max_gap_m = std::max(max_gap_m, (Centre(problem.keyframes[k].cam_from_world) -
                                     Centre(from_truth.keyframes[k].cam_from_world))
                                        .norm());
  }
  EXPECT_LT(max_gap_m, 0.01);
  std::cout << summary.BriefReport() << "; aligned errors: centre " << errors.max_centre_m
            << " m, rotation " << errors.max_rotation_deg << " deg, points (median) "
            << errors.median_point_m << " m; gap to the optimum from the truth " << max_gap_m
            << " m\n";
}

TEST(BundleAdjuster, HoldsTheFirstKeyframeWhenNoneIsFixed) {
  Scene scene = MakeAerialScene(12, 800, 15.0, 3);
  BundleAdjustmentProblem& problem = scene.problem;
  Perturb(4, &problem);
  const Rigid3d first = problem.keyframes[0].cam_from_world;
  BundleAdjustmentSummary summary;
  ASSERT_TRUE(SolveBundleAdjustment(TestOptions(), &problem, nullptr, &summary, nullptr));
  EXPECT_EQ(summary.num_fixed_keyframes, 1);
  EXPECT_EQ(problem.keyframes[0].cam_from_world.translation, first.translation);
  EXPECT_EQ(problem.keyframes[0].cam_from_world.rotation.coeffs(), first.rotation.coeffs());
  EXPECT_LT(summary.final_rms_px, 0.8);
  // The scale is free: compare after a Sim3 alignment only.
  const PoseErrors errors = AlignedErrors(scene, problem);
  EXPECT_LT(errors.max_centre_m, 1.0);
  EXPECT_LT(errors.max_rotation_deg, 0.1);
}

struct OutlierRun {
  int corrupted = 0;
  int found = 0;
  int false_positives = 0;
  int num_inliers = 0;  // good observations
  PoseErrors errors;
  BundleAdjustmentSummary summary;
};

// The 12-keyframe scene with 5 % of the observations replaced by random pixels.
OutlierRun SolveWithOutliers(bool refine_without_outliers) {
  Scene scene = MakeAerialScene(12, 800, 15.0, 5);
  BundleAdjustmentProblem& problem = scene.problem;
  problem.keyframes[0].fixed = true;
  problem.keyframes[1].fixed = true;
  Rng rng(6);
  std::set<int> corrupted;
  const int num_obs = static_cast<int>(problem.observations.size());
  while (static_cast<int>(corrupted.size()) < num_obs / 20) {
    const int i = rng.Int(0, num_obs - 1);
    if (!corrupted.insert(i).second) continue;
    problem.observations[i].pixel =
        Eigen::Vector2d(rng.Uniform(0, kWidth), rng.Uniform(0, kHeight));
  }
  Perturb(7, &problem);
  OutlierRun run;
  BundleAdjustmentOptions options = TestOptions();
  options.refine_without_outliers = refine_without_outliers;
  std::vector<int> outliers;
  EXPECT_TRUE(SolveBundleAdjustment(options, &problem, nullptr, &run.summary, &outliers));
  EXPECT_TRUE(std::is_sorted(outliers.begin(), outliers.end()));
  EXPECT_EQ(run.summary.num_outliers, static_cast<int>(outliers.size()));
  run.corrupted = static_cast<int>(corrupted.size());
  run.num_inliers = num_obs - run.corrupted;
  for (int i : outliers) run.found += corrupted.count(i) ? 1 : 0;
  run.false_positives = static_cast<int>(outliers.size()) - run.found;
  run.errors = AlignedErrors(scene, problem);
  std::cout << run.summary.BriefReport() << "; corrupted " << run.corrupted << ", found "
            << run.found << ", false positives " << run.false_positives
            << "; aligned errors: centre " << run.errors.max_centre_m << " m, rotation "
            << run.errors.max_rotation_deg << " deg\n";
  return run;
}

TEST(BundleAdjuster, ReportsOutliersAndStaysAccurate) {
  const OutlierRun run = SolveWithOutliers(/*refine_without_outliers=*/true);
  EXPECT_GE(run.found, 0.9 * run.corrupted);
  EXPECT_LE(run.false_positives, 0.01 * run.num_inliers);
  EXPECT_LT(run.summary.final_inlier_rms_px, 0.8);
  EXPECT_GT(run.summary.final_rms_px, 10.0);  // the random pixels are in the plain RMS
  // As good as without outliers (PerturbedAerialSceneConverges: the noise floor).
  EXPECT_LT(run.errors.max_centre_m, 0.25);
  EXPECT_LT(run.errors.max_rotation_deg, 0.2);
  EXPECT_LT(run.errors.median_point_m, 0.3);
}

TEST(BundleAdjuster, HuberAloneBoundsTheOutliers) {
  // One pass, Huber only: the outliers are still found and the solution is still far better
  // than the 1 m / 1 degree start, but their bounded pull costs accuracy against the default.
  const OutlierRun huber = SolveWithOutliers(/*refine_without_outliers=*/false);
  const OutlierRun refined = SolveWithOutliers(/*refine_without_outliers=*/true);
  EXPECT_GE(huber.found, 0.9 * huber.corrupted);
  EXPECT_LE(huber.false_positives, 0.01 * huber.num_inliers);
  EXPECT_LT(huber.errors.max_centre_m, 0.6);
  EXPECT_LT(huber.errors.max_rotation_deg, 0.5);
  EXPECT_LT(refined.errors.max_centre_m, huber.errors.max_centre_m);
}

TEST(BundleAdjuster, PointBehindTheCameraIsSkippedAndReported) {
  Scene scene = MakeAerialScene(6, 200, 15.0, 8);
  BundleAdjustmentProblem& problem = scene.problem;
  problem.keyframes[0].fixed = true;
  problem.keyframes[1].fixed = true;
  problem.points.push_back({99, Eigen::Vector3d(10.0, 0.0, 150.0), false});  // above the cameras
  problem.observations.push_back({102, 99, Eigen::Vector2d(300, 200), 1.0});
  BundleAdjustmentSummary summary;
  std::vector<int> outliers;
  ASSERT_TRUE(SolveBundleAdjustment(TestOptions(), &problem, nullptr, &summary, &outliers));
  EXPECT_EQ(summary.num_skipped_observations, 1);
  ASSERT_FALSE(outliers.empty());
  EXPECT_EQ(outliers.back(), static_cast<int>(problem.observations.size()) - 1);
  EXPECT_EQ(problem.points.back().p_in_world, Eigen::Vector3d(10.0, 0.0, 150.0));
}

TEST(BundleAdjuster, DegenerateProblemsDoNotCrash) {
  Scene scene = MakeAerialScene(4, 60, 15.0, 15);
  // Everything fixed: nothing to solve, nothing changes.
  BundleAdjustmentProblem all_fixed = scene.problem;
  for (BaKeyframe& kf : all_fixed.keyframes) kf.fixed = true;
  for (BaPoint& p : all_fixed.points) p.fixed = true;
  const BundleAdjustmentProblem before = all_fixed;
  BundleAdjustmentSummary summary;
  EXPECT_TRUE(SolveBundleAdjustment(TestOptions(), &all_fixed, nullptr, &summary, nullptr))
      << summary.message;
  ExpectSameProblem(all_fixed, before);
  // Every point above the cameras: no residual can be evaluated, all are outliers.
  BundleAdjustmentProblem behind = scene.problem;
  for (BaPoint& p : behind.points) p.p_in_world.z() = 300.0;
  std::vector<int> outliers;
  EXPECT_TRUE(SolveBundleAdjustment(TestOptions(), &behind, nullptr, &summary, &outliers))
      << summary.message;
  EXPECT_EQ(summary.num_skipped_observations, static_cast<int>(behind.observations.size()));
  EXPECT_EQ(outliers.size(), behind.observations.size());
}

// Pulls keyframe centres towards targets: r = (centre - target) / sigma.
class PositionPrior : public BundleAdjustmentExtension {
 public:
  PositionPrior(std::map<int64_t, Eigen::Vector3d> targets, double sigma_m, bool fixes_gauge)
      : targets_(std::move(targets)), sigma_m_(sigma_m), fixes_gauge_(fixes_gauge) {}

  void AddResiduals(const std::map<int64_t, BaPoseBlock*>& poses,
                    ceres::Problem* problem) override {
    ++add_calls;
    added_poses = poses;
    for (const auto& [id, target] : targets_) {
      BaPoseBlock* block = poses.at(id);
      problem->AddResidualBlock(
          new ceres::AutoDiffCostFunction<Residual, 3, 4, 3>(new Residual{target, sigma_m_}),
          nullptr, block->q, block->t);
    }
  }
  void OnSolved(const std::map<int64_t, BaPoseBlock*>& poses) override {
    ++solved_calls;
    solved_poses = poses;
  }
  bool FixesGauge() const override { return fixes_gauge_; }

  int add_calls = 0;
  int solved_calls = 0;
  std::map<int64_t, BaPoseBlock*> added_poses, solved_poses;

 private:
  struct Residual {
    template <typename T>
    bool operator()(const T* q, const T* t, T* r) const {
      const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
      const Eigen::Matrix<T, 3, 1> centre =
          -(rotation.conjugate() * Eigen::Map<const Eigen::Matrix<T, 3, 1>>(t));
      for (int i = 0; i < 3; ++i) r[i] = (centre[i] - T(target[i])) / T(sigma);
      return true;
    }
    Eigen::Vector3d target;
    double sigma;
  };
  std::map<int64_t, Eigen::Vector3d> targets_;
  double sigma_m_;
  bool fixes_gauge_;
};

TEST(BundleAdjuster, ExtensionPriorMovesItsKeyframe) {
  Scene scene = MakeAerialScene(12, 800, 15.0, 9);
  BundleAdjustmentProblem& problem = scene.problem;
  problem.keyframes[0].fixed = true;
  problem.keyframes[1].fixed = true;
  Perturb(10, &problem);
  const Eigen::Vector3d target = Centre(scene.cam_from_world[5]) + Eigen::Vector3d(0.5, -0.3, 0.4);
  PositionPrior prior({{105, target}}, 0.001, /*fixes_gauge=*/false);
  BundleAdjustmentSummary summary;
  ASSERT_TRUE(SolveBundleAdjustment(TestOptions(), &problem, &prior, &summary, nullptr));
  EXPECT_EQ(prior.add_calls, 1);
  EXPECT_EQ(prior.solved_calls, 1);
  EXPECT_EQ(prior.added_poses.size(), 12u);
  EXPECT_EQ(prior.added_poses, prior.solved_poses);
  EXPECT_EQ(summary.num_fixed_keyframes, 2);
  EXPECT_LT((Centre(problem.keyframes[5].cam_from_world) - target).norm(), 0.02);
  // Without the prior the same solve puts it back near the truth, 0.7 m away.
  EXPECT_GT((Centre(problem.keyframes[5].cam_from_world) - Centre(scene.cam_from_world[5])).norm(),
            0.6);
}

TEST(BundleAdjuster, ExtensionThatFixesTheGaugeLeavesAllKeyframesFree) {
  Scene scene = MakeAerialScene(12, 800, 15.0, 11);
  BundleAdjustmentProblem& problem = scene.problem;
  Perturb(12, &problem);
  std::map<int64_t, Eigen::Vector3d> targets;
  for (size_t k = 0; k < problem.keyframes.size(); ++k) {
    targets[problem.keyframes[k].id] = Centre(scene.cam_from_world[k]);
  }
  PositionPrior prior(targets, 0.05, /*fixes_gauge=*/true);
  const double error_before =
      (Centre(problem.keyframes[0].cam_from_world) - Centre(scene.cam_from_world[0])).norm();
  BundleAdjustmentSummary summary;
  ASSERT_TRUE(SolveBundleAdjustment(TestOptions(), &problem, &prior, &summary, nullptr));
  EXPECT_EQ(summary.num_fixed_keyframes, 0);
  EXPECT_EQ(prior.solved_calls, 1);
  EXPECT_NEAR(error_before, 1.0, 1e-9);
  for (size_t k = 0; k < problem.keyframes.size(); ++k) {
    EXPECT_LT(
        (Centre(problem.keyframes[k].cam_from_world) - Centre(scene.cam_from_world[k])).norm(), 0.1)
        << "keyframe " << k;
  }
  EXPECT_LT(summary.final_rms_px, 0.8);
}

TEST(BundleAdjuster, RejectsBadInputAndLeavesTheProblemUntouched) {
  Scene scene = MakeAerialScene(4, 50, 15.0, 13);
  Perturb(14, &scene.problem);
  const BundleAdjustmentProblem good = scene.problem;
  struct Case {
    const char* expect_in_message;
    void (*spoil)(BundleAdjustmentProblem*);
  };
  const Case cases[] = {
      {"unknown keyframe id 77",
       [](BundleAdjustmentProblem* p) { p->observations[3].keyframe_id = 77; }},
      {"unknown point id 42",
       [](BundleAdjustmentProblem* p) { p->observations.back().point_id = 42; }},
      {"no keyframes", [](BundleAdjustmentProblem* p) { p->observations.clear(); }},
      {"duplicate point id", [](BundleAdjustmentProblem* p) { p->points[1].id = p->points[0].id; }},
      {"non-finite pixel", [](BundleAdjustmentProblem* p) { p->observations[0].pixel.x() = NAN; }},
      {"sigma_px", [](BundleAdjustmentProblem* p) { p->observations[0].sigma_px = 0.0; }},
      {"point 5001 is not finite",
       [](BundleAdjustmentProblem* p) { p->points[1].p_in_world.z() = INFINITY; }},
      {"keyframe 101",
       [](BundleAdjustmentProblem* p) {
         p->keyframes[1].cam_from_world.rotation.coeffs().setZero();
       }},
      {"intrinsics", [](BundleAdjustmentProblem* p) { p->intrinsics.fx = -500.0; }},
  };
  for (const Case& c : cases) {
    BundleAdjustmentProblem problem = good;
    c.spoil(&problem);
    const BundleAdjustmentProblem spoiled = problem;
    BundleAdjustmentSummary summary;
    std::vector<int> outliers = {1, 2, 3};
    EXPECT_FALSE(SolveBundleAdjustment(TestOptions(), &problem, nullptr, &summary, &outliers));
    EXPECT_NE(summary.message.find(c.expect_in_message), std::string::npos) << summary.message;
    EXPECT_TRUE(outliers.empty());
    ExpectSameProblem(problem, spoiled);
  }
  BundleAdjustmentProblem empty;
  EXPECT_FALSE(SolveBundleAdjustment(TestOptions(), &empty, nullptr, nullptr, nullptr));
  EXPECT_FALSE(SolveBundleAdjustment(TestOptions(), nullptr, nullptr, nullptr, nullptr));
  BundleAdjustmentOptions bad_options;
  bad_options.max_iterations = 0;
  BundleAdjustmentProblem problem = good;
  BundleAdjustmentSummary summary;
  EXPECT_FALSE(SolveBundleAdjustment(bad_options, &problem, nullptr, &summary, nullptr));
  EXPECT_NE(summary.message.find("max_iterations"), std::string::npos);
  ExpectSameProblem(problem, good);
}

TEST(BundleAdjuster, OptionsCheckNamesTheField) {
  std::string why;
  EXPECT_TRUE(BundleAdjustmentOptions().Check(&why));
  EXPECT_TRUE(why.empty());
  BundleAdjustmentOptions o;
  o.huber_threshold = 0.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("huber_threshold"), std::string::npos);
  o = BundleAdjustmentOptions();
  o.outlier_chi2 = NAN;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("outlier_chi2"), std::string::npos);
  o = BundleAdjustmentOptions();
  o.num_threads = 0;
  EXPECT_FALSE(o.Check(nullptr));
  o = BundleAdjustmentOptions();
  o.max_solver_time_s = 0.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("max_solver_time_s"), std::string::npos);
}

TEST(BundleAdjuster, BriefReport) {
  BundleAdjustmentSummary s;
  s.num_keyframes = 10;
  s.num_fixed_keyframes = 2;
  s.num_points = 1523;
  s.initial_rms_px = 1.923;
  s.final_rms_px = 0.708;
  s.iterations = 7;
  s.num_outliers = 12;
  s.solve_time_s = 0.0351;
  s.usable = true;
  EXPECT_EQ(s.BriefReport(),
            "BA: 10 kf (2 fixed), 1523 pts, rms 1.92 -> 0.71 px, 7 it, 12 outliers, 35.1 ms");
  s.usable = false;
  s.message = "Ceres: boom";
  EXPECT_NE(s.BriefReport().find("not usable: Ceres: boom"), std::string::npos);
}

TEST(ProjectPinhole, ProjectsAndRejectsPointsBehind) {
  const PinholeIntrinsics k = TestIntrinsics();
  const Rigid3d cam_from_world(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 10));
  Eigen::Vector2d px(-1, -1);
  ASSERT_TRUE(ProjectPinhole(k, cam_from_world, Eigen::Vector3d(2, -1, 10), &px));
  EXPECT_NEAR(px.x(), 319.5 + 500.0 * 2 / 20, 1e-12);
  EXPECT_NEAR(px.y(), 239.5 - 500.0 * 1 / 20, 1e-12);
  EXPECT_FALSE(ProjectPinhole(k, cam_from_world, Eigen::Vector3d(0, 0, -10), &px));
  EXPECT_FALSE(ProjectPinhole(k, cam_from_world, Eigen::Vector3d(0, 0, -11), &px));
}

struct PoseScene {
  Rigid3d truth;
  std::vector<PoseObservation> observations;
  std::vector<bool> is_outlier;
};

// `n` ground points seen by a nadir camera 100 m up, pixel noise `noise_px` (1-sigma per
// axis); `outlier_fraction` of them get a random pixel instead.
PoseScene MakePoseScene(int n, double outlier_fraction, double noise_px, uint64_t seed) {
  Rng rng(seed);
  PoseScene scene;
  const Rigid3d world_from_cam =
      NadirWorldFromCam(Eigen::Vector3d(40, 10, 100), 0.3, 1.5 * kDeg, -2.0 * kDeg);
  scene.truth = world_from_cam.Inverse();
  const PinholeIntrinsics k = TestIntrinsics();
  while (static_cast<int>(scene.observations.size()) < n) {
    const Eigen::Vector3d ray =
        world_from_cam.rotation * Eigen::Vector3d((rng.Uniform(5, kWidth - 5) - k.cx) / k.fx,
                                                  (rng.Uniform(5, kHeight - 5) - k.cy) / k.fy, 1.0);
    const Eigen::Vector3d on_plane =
        world_from_cam.translation - world_from_cam.translation.z() / ray.z() * ray;
    const Eigen::Vector3d p(on_plane.x(), on_plane.y(),
                            GroundHeight(on_plane.x(), on_plane.y()) + Clutter(&rng));
    Eigen::Vector2d px;
    if (!ProjectPinhole(k, scene.truth, p, &px)) continue;
    const bool outlier = rng.Uniform() < outlier_fraction;
    px =
        outlier
            ? Eigen::Vector2d(rng.Uniform(0, kWidth), rng.Uniform(0, kHeight))
            : Eigen::Vector2d(px + Eigen::Vector2d(rng.Gaussian(noise_px), rng.Gaussian(noise_px)));
    scene.observations.push_back({p, px, 1.0});
    scene.is_outlier.push_back(outlier);
  }
  return scene;
}

// The truth moved by 2 m and turned by 3 degrees, as cam_from_world.
Rigid3d PerturbedPose(const Rigid3d& cam_from_world, uint64_t seed) {
  Rng rng(seed);
  Rigid3d world_from_cam = cam_from_world.Inverse();
  world_from_cam.translation += 2.0 * RandomUnit(&rng);
  world_from_cam.rotation =
      (world_from_cam.rotation * Eigen::AngleAxisd(3.0 * kDeg, RandomUnit(&rng))).normalized();
  return world_from_cam.Inverse();
}

struct PoseResult {
  int num_inliers = 0;
  int outliers_kept = 0;    // gross outliers marked as inliers
  int inliers_dropped = 0;  // good observations marked as outliers
  double centre_error_m = 0.0;
  double rotation_error_deg = 0.0;
  Rigid3d pose;
};

PoseResult RunOptimizePose(const PoseScene& scene, const Rigid3d& start) {
  PoseResult result;
  result.pose = start;
  std::vector<bool> inliers;
  result.num_inliers = OptimizePose(TestIntrinsics(), scene.observations, BundleAdjustmentOptions(),
                                    &result.pose, &inliers);
  EXPECT_EQ(inliers.size(), scene.observations.size());
  int count = 0;
  for (size_t i = 0; i < inliers.size(); ++i) {
    count += inliers[i] ? 1 : 0;
    if (scene.is_outlier[i] && inliers[i]) ++result.outliers_kept;
    if (!scene.is_outlier[i] && !inliers[i]) ++result.inliers_dropped;
  }
  EXPECT_EQ(result.num_inliers, count);
  result.centre_error_m = (Centre(result.pose) - Centre(scene.truth)).norm();
  result.rotation_error_deg = RotationAngle(result.pose * scene.truth.Inverse()) / kDeg;
  return result;
}

TEST(OptimizePose, RecoversThePoseThroughGrossOutliers) {
  // Exact pixels for the inliers: only the 20 % gross outliers disturb the solve.
  const PoseScene exact = MakePoseScene(300, 0.2, 0.0, 21);
  const PoseResult r = RunOptimizePose(exact, PerturbedPose(exact.truth, 22));
  EXPECT_EQ(r.outliers_kept, 0);
  EXPECT_EQ(r.inliers_dropped, 0);
  EXPECT_GT(r.num_inliers, 220);
  EXPECT_LT(r.centre_error_m, 1e-6);
  EXPECT_LT(r.rotation_error_deg, 1e-6);
}

TEST(OptimizePose, ReachesTheOptimumWithPixelNoise) {
  // 0.5 px noise: 300 points at 100 m determine the centre to ~0.05 m (1-sigma, measured
  // over seeds), so the truth is a loose bound; the optimum reached from the truth is tight.
  const PoseScene noisy = MakePoseScene(300, 0.2, 0.5, 31);
  const PoseResult r = RunOptimizePose(noisy, PerturbedPose(noisy.truth, 32));
  const PoseResult reference = RunOptimizePose(noisy, noisy.truth);
  EXPECT_EQ(r.outliers_kept, 0);
  EXPECT_LE(r.inliers_dropped, 2);
  EXPECT_EQ(r.num_inliers, reference.num_inliers);
  EXPECT_LT((Centre(r.pose) - Centre(reference.pose)).norm(), 1e-5);
  EXPECT_LT(RotationAngle(r.pose * reference.pose.Inverse()) / kDeg, 1e-5);
  EXPECT_LT(r.centre_error_m, 0.15);
  EXPECT_LT(r.rotation_error_deg, 0.1);
  std::cout << "OptimizePose (0.5 px): " << r.num_inliers << " inliers, centre error "
            << r.centre_error_m << " m, rotation error " << r.rotation_error_deg << " deg\n";
}

TEST(OptimizePose, TooFewObservationsLeaveThePose) {
  PoseScene scene = MakePoseScene(2, 0.0, 0.5, 23);
  const Rigid3d start = PerturbedPose(scene.truth, 24);
  Rigid3d pose = start;
  std::vector<bool> inliers = {true, true, true, true};
  EXPECT_EQ(OptimizePose(TestIntrinsics(), scene.observations, BundleAdjustmentOptions(), &pose,
                         &inliers),
            0);
  EXPECT_EQ(pose.ToMatrix4(), start.ToMatrix4());
  EXPECT_EQ(inliers, std::vector<bool>(2, false));
  // Non-finite input is refused the same way.
  scene = MakePoseScene(50, 0.0, 0.5, 25);
  scene.observations[7].pixel.y() = NAN;
  EXPECT_EQ(OptimizePose(TestIntrinsics(), scene.observations, BundleAdjustmentOptions(), &pose,
                         &inliers),
            0);
  EXPECT_EQ(pose.ToMatrix4(), start.ToMatrix4());
}

// Timings (run with --gtest_also_run_disabled_tests --gtest_filter=*Timing*): printed
// medians, no assertions. Figures are in core/README.md.
// CPU seconds of the calling thread: the machine the tests run on is shared, wall time is not
// a measure of the code. (Ceres with num_threads = 1 works in the calling thread.)
double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

void CorruptObservations(double fraction, uint64_t seed, BundleAdjustmentProblem* problem) {
  Rng rng(seed, 3);
  for (BaObservation& obs : problem->observations) {
    if (rng.Uniform() < fraction) {
      obs.pixel = Eigen::Vector2d(rng.Uniform(0, kWidth), rng.Uniform(0, kHeight));
    }
  }
}

TEST(DISABLED_Timing, LocalBundleAdjustment) {
  // 15 keyframes, 3000 points, ~21000 observations; two keyframes fixed.
  struct Config {
    double outliers;
    bool refine;
    int dense_schur_max_keyframes;
    int first_pass_iterations;
  };
  for (const Config& c :
       {Config{0.0, true, 40, 10}, Config{0.0, false, 40, 10}, Config{0.0, true, 0, 10},
        Config{0.05, true, 40, 10}, Config{0.05, true, 40, 5}, Config{0.05, false, 40, 10}}) {
    {
      const double outliers = c.outliers;
      std::vector<double> times, wall;
      BundleAdjustmentSummary summary;
      BundleAdjustmentOptions options;
      options.refine_without_outliers = c.refine;
      options.dense_schur_max_keyframes = c.dense_schur_max_keyframes;
      options.first_pass_iterations = c.first_pass_iterations;
      for (int rep = 0; rep < 9; ++rep) {
        Scene scene = MakeAerialScene(15, 3000, 15.0, 100 + rep);
        scene.problem.keyframes[0].fixed = true;
        scene.problem.keyframes[1].fixed = true;
        CorruptObservations(outliers, 300 + rep, &scene.problem);
        Perturb(200 + rep, &scene.problem);
        const double t0 = ThreadCpuSeconds();
        EXPECT_TRUE(SolveBundleAdjustment(options, &scene.problem, nullptr, &summary, nullptr));
        times.push_back(ThreadCpuSeconds() - t0);
        wall.push_back(summary.solve_time_s);
      }
      std::cout << "BA " << 100 * outliers << " % outliers, refine " << c.refine << ", "
                << (c.dense_schur_max_keyframes > 0 ? "dense" : "sparse") << ", first pass "
                << c.first_pass_iterations << ": median CPU " << 1e3 * Median(times) << " ms, wall "
                << 1e3 * Median(wall) << " ms (" << summary.num_observations
                << " obs; last: " << summary.BriefReport() << ")\n";
    }
  }
}

// The same rounds as OptimizePose, with Ceres doing each round's 10 iterations.
struct PoseOnlyResidual {
  template <typename T>
  bool operator()(const T* q, const T* t, T* r) const {
    const Eigen::Matrix<T, 3, 1> p =
        Eigen::Map<const Eigen::Quaternion<T>>(q) * p_in_world.cast<T>() +
        Eigen::Map<const Eigen::Matrix<T, 3, 1>>(t);
    if (!(p.z() > T(1e-9))) return false;
    r[0] = (T(k.fx) * p.x() / p.z() + T(k.cx) - T(pixel.x())) / T(sigma);
    r[1] = (T(k.fy) * p.y() / p.z() + T(k.cy) - T(pixel.y())) / T(sigma);
    return true;
  }
  PinholeIntrinsics k;
  Eigen::Vector3d p_in_world;
  Eigen::Vector2d pixel;
  double sigma;
};

int CeresOptimizePose(const PinholeIntrinsics& k, const std::vector<PoseObservation>& obs,
                      const BundleAdjustmentOptions& options, Rigid3d* cam_from_world,
                      std::vector<bool>* inliers) {
  BaPoseBlock block;
  Eigen::Map<Eigen::Vector4d>(block.q) = cam_from_world->rotation.coeffs();
  Eigen::Map<Eigen::Vector3d>(block.t) = cam_from_world->translation;
  inliers->assign(obs.size(), true);
  int num_inliers = 0;
  for (int round = 0; round < 4; ++round) {
    ceres::Problem problem;
    problem.AddParameterBlock(block.q, 4, new ceres::EigenQuaternionManifold);
    ceres::LossFunction* loss = new ceres::HuberLoss(options.huber_threshold);
    for (size_t i = 0; i < obs.size(); ++i) {
      if (!(*inliers)[i]) continue;
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PoseOnlyResidual, 2, 4, 3>(
              new PoseOnlyResidual{k, obs[i].p_in_world, obs[i].pixel, obs[i].sigma_px}),
          loss, block.q, block.t);
    }
    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::DENSE_QR;
    solver_options.max_num_iterations = 10;
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options, &problem, &summary);
    const Rigid3d pose(Eigen::Quaterniond(block.q), Eigen::Vector3d(block.t));
    num_inliers = 0;
    for (size_t i = 0; i < obs.size(); ++i) {
      Eigen::Vector2d px;
      (*inliers)[i] = ProjectPinhole(k, pose, obs[i].p_in_world, &px) &&
                      (px - obs[i].pixel).squaredNorm() / (obs[i].sigma_px * obs[i].sigma_px) <=
                          options.outlier_chi2;
      num_inliers += (*inliers)[i] ? 1 : 0;
    }
  }
  *cam_from_world = Rigid3d(Eigen::Quaterniond(block.q), Eigen::Vector3d(block.t));
  return num_inliers;
}

TEST(DISABLED_Timing, PoseOptimisation) {
  for (int n : {300, 600}) {
    const PoseScene scene = MakePoseScene(n, 0.2, 0.5, 41);
    const Rigid3d start = PerturbedPose(scene.truth, 42);
    std::vector<double> hand, with_ceres;
    Rigid3d hand_pose, ceres_pose;
    int hand_inliers = 0, ceres_inliers = 0;
    for (int rep = 0; rep < 201; ++rep) {
      std::vector<bool> inliers;
      hand_pose = start;
      const double t0 = ThreadCpuSeconds();
      hand_inliers = OptimizePose(TestIntrinsics(), scene.observations, BundleAdjustmentOptions(),
                                  &hand_pose, &inliers);
      const double t1 = ThreadCpuSeconds();
      ceres_pose = start;
      ceres_inliers = CeresOptimizePose(TestIntrinsics(), scene.observations,
                                        BundleAdjustmentOptions(), &ceres_pose, &inliers);
      const double t2 = ThreadCpuSeconds();
      hand.push_back(t1 - t0);
      with_ceres.push_back(t2 - t1);
    }
    std::cout << "OptimizePose " << n << " obs: hand-written median CPU " << 1e3 * Median(hand)
              << " ms (" << hand_inliers << " inliers, centre error "
              << (Centre(hand_pose) - Centre(scene.truth)).norm() << " m); Ceres median "
              << 1e3 * Median(with_ceres) << " ms (" << ceres_inliers << " inliers, centre error "
              << (Centre(ceres_pose) - Centre(scene.truth)).norm() << " m)\n";
  }
}

}  // namespace
}  // namespace orthofuse
