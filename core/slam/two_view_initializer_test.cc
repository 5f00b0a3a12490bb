#include "core/slam/two_view_initializer.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/slam/feature_matcher.h"
#include "core/base/input_error.h"
#include "core/sources/npu_dataset.h"
#include "core/slam/orb_extractor.h"
#include "core/base/random.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

constexpr double kDeg = M_PI / 180.0;

PinholeIntrinsics Intrinsics() { return {800.0, 800.0, 479.5, 269.5}; }

bool Project(const PinholeIntrinsics& k, const Eigen::Vector3d& p, Eigen::Vector2d* px) {
  if (p.z() <= 0.1) return false;
  *px = Eigen::Vector2d(k.fx * p.x() / p.z() + k.cx, k.fy * p.y() / p.z() + k.cy);
  return px->x() >= 0 && px->x() < 960 && px->y() >= 0 && px->y() < 540;
}

// Two views of synthetic points: `depth(u, v, rng)` gives the depth in camera 0 of the point
// seen at pixel (u, v); camera 1 sits at `centre1_in_cam0` with rotation `cam1_from_cam0_R`.
// Pixels get Gaussian noise, and `outlier_fraction` of the view-1 pixels are replaced by
// random ones.
struct Scene {
  std::vector<Eigen::Vector3d> points_in_cam0;  // truth
  std::vector<Eigen::Vector2d> px0, px1;
  std::vector<bool> outlier;
  Rigid3d cam1_from_cam0;
};

template <typename DepthFn>
Scene MakeScene(const Eigen::Quaterniond& cam1_from_cam0_R, const Eigen::Vector3d& centre1_in_cam0, DepthFn depth,
                int num_points, double noise_px, double outlier_fraction, uint64_t seed) {
  Scene s;
  s.cam1_from_cam0 = Rigid3d(cam1_from_cam0_R, -(cam1_from_cam0_R * centre1_in_cam0));
  const PinholeIntrinsics k = Intrinsics();
  Rng rng(seed);
  while (static_cast<int>(s.px0.size()) < num_points) {
    const double u = rng.Uniform(0, 960), v = rng.Uniform(0, 540);
    const double z = depth(u, v, rng);
    const Eigen::Vector3d p((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
    Eigen::Vector2d q0, q1;
    if (!Project(k, p, &q0) || !Project(k, s.cam1_from_cam0 * p, &q1)) continue;
    const bool out = rng.Uniform() < outlier_fraction;
    q0 += Eigen::Vector2d(rng.Gaussian(noise_px), rng.Gaussian(noise_px));
    q1 += Eigen::Vector2d(rng.Gaussian(noise_px), rng.Gaussian(noise_px));
    if (out) q1 = Eigen::Vector2d(rng.Uniform(0, 960), rng.Uniform(0, 540));
    s.points_in_cam0.push_back(p);
    s.px0.push_back(q0);
    s.px1.push_back(q1);
    s.outlier.push_back(out);
  }
  return s;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) / kDeg;
}

// Checks motion and structure against the truth, up to the median-depth scale.
// `tolerance`: relative, for the scale; 95 % of the points must be within 1 % plus three
// sigmas of the triangulation noise for `noise_px` (far points of a short baseline are worse).
void ExpectMatchesTruth(const Scene& s, const TwoViewResult& r, double tolerance, double noise_px) {
  const double rot_err = RotationAngle(Rigid3d(s.cam1_from_cam0.rotation.conjugate() * r.cam1_from_cam0.rotation,
                                               Eigen::Vector3d::Zero())) / kDeg;
  const double dir_err = AngleDeg(r.cam1_from_cam0.translation, s.cam1_from_cam0.translation);
  std::printf("[ two-view ] %s, ratio %.3f; rotation error %.4f deg, translation direction error %.3f deg\n",
              r.BriefReport().c_str(), r.score_h / (r.score_h + r.score_f), rot_err, dir_err);
  EXPECT_LT(rot_err, 0.2);
  EXPECT_LT(dir_err, 2.0);
  ASSERT_EQ(r.point_match.size(), r.points_in_cam0.size());
  ASSERT_GT(r.points_in_cam0.size(), 0u);
  // The scale is the median depth of the triangulated points: the truth scaled by the same
  // rule must coincide point by point (within the triangulation noise).
  std::vector<double> depth;
  for (int m : r.point_match) depth.push_back(s.points_in_cam0[m].z());
  std::nth_element(depth.begin(), depth.begin() + depth.size() / 2, depth.end());
  const double scale = 1.0 / depth[depth.size() / 2];
  EXPECT_NEAR(r.cam1_from_cam0.translation.norm(), s.cam1_from_cam0.translation.norm() * scale,
              tolerance * s.cam1_from_cam0.translation.norm() * scale);
  int close = 0, outliers = 0;
  for (size_t k = 0; k < r.points_in_cam0.size(); ++k) {
    const int m = r.point_match[k];
    ASSERT_GE(m, 0);
    ASSERT_LT(m, static_cast<int>(s.px0.size()));
    if (s.outlier[m]) ++outliers;
    const Eigen::Vector3d truth = s.points_in_cam0[m] * scale;
    // Depth noise of a two-view triangulation: sigma_z / z ~ z * sqrt(2) * noise / (f * baseline).
    const double sigma_rel = s.points_in_cam0[m].z() * std::sqrt(2.0) * noise_px /
                             (Intrinsics().fx * s.cam1_from_cam0.translation.norm());
    if ((r.points_in_cam0[k] - truth).norm() < (0.01 + 3 * sigma_rel) * truth.norm()) ++close;
  }
  EXPECT_GE(close, 0.95 * r.points_in_cam0.size());
  EXPECT_LE(outliers, 0.01 * r.points_in_cam0.size() + 1);
}

// (a) Aerial: flat ground 100 m below a nadir camera that moves 10 m sideways and turns a little.
TEST(TwoViewInitializer, PlanarGroundChoosesHomography) {
  const Eigen::Quaterniond rot(Eigen::AngleAxisd(2.0 * kDeg, Eigen::Vector3d(0.3, 0.2, 1.0).normalized()));
  const Scene s = MakeScene(rot, Eigen::Vector3d(10, 1, 0.5), [](double, double, Rng&) { return 100.0; }, 600,
                            0.5, 0.1, 3);
  TwoViewResult r;
  std::string why;
  ASSERT_TRUE(InitializeTwoView(Intrinsics(), s.px0, s.px1, TwoViewOptions(), &r, &why)) << why;
  EXPECT_TRUE(r.used_homography);
  // F fits a plane too (degenerate) and scores higher per inlier: hence a ratio below 0.5.
  EXPECT_GT(r.score_h / (r.score_h + r.score_f), TwoViewOptions().homography_ratio);
  EXPECT_NEAR(r.num_inliers, 540, 30);
  EXPECT_GT(r.median_parallax_deg, 4.0);
  ExpectMatchesTruth(s, r, 0.02, 0.5);
  // Deterministic.
  TwoViewResult again;
  ASSERT_TRUE(InitializeTwoView(Intrinsics(), s.px0, s.px1, TwoViewOptions(), &again, &why));
  EXPECT_EQ(again.cam1_from_cam0.translation, r.cam1_from_cam0.translation);
  EXPECT_EQ(again.point_match, r.point_match);
}

// The same with gentle relief (+-0.5 m on 100 m) and 1 px noise: still H, still accurate.
TEST(TwoViewInitializer, NearlyPlanarGroundWithOnePixelNoise) {
  const Eigen::Quaterniond rot(Eigen::AngleAxisd(1.0 * kDeg, Eigen::Vector3d(1.0, -0.5, 0.2).normalized()));
  const Scene s = MakeScene(rot, Eigen::Vector3d(-8, 6, 0),
                            [](double u, double v, Rng&) { return 100.0 + 0.5 * std::sin(u / 90.0) * std::cos(v / 70.0); },
                            600, 1.0, 0.1, 4);
  TwoViewResult r;
  std::string why;
  // The score sigma follows the matching noise: 1 px in each view is ~1.4 px of transfer
  // error (at the default 1 px, S_H / (S_H + S_F) sits right at 0.40 here).
  TwoViewOptions options;
  options.ransac_threshold_px = 1.4;
  ASSERT_TRUE(InitializeTwoView(Intrinsics(), s.px0, s.px1, options, &r, &why)) << why;
  EXPECT_TRUE(r.used_homography);
  EXPECT_GT(r.score_h / (r.score_h + r.score_f), 0.42);
  ExpectMatchesTruth(s, r, 0.03, 1.0);
}

// (b) Strongly non-planar: depths 5-50 m in front of the camera.
TEST(TwoViewInitializer, NonPlanarSceneChoosesFundamental) {
  const Eigen::Quaterniond rot(Eigen::AngleAxisd(3.0 * kDeg, Eigen::Vector3d(-0.2, 1.0, 0.1).normalized()));
  const Scene s = MakeScene(rot, Eigen::Vector3d(1.0, 0.2, 0.3),
                            [](double, double, Rng& rng) { return rng.Uniform(5.0, 50.0); }, 600, 0.5, 0.1, 5);
  TwoViewResult r;
  std::string why;
  ASSERT_TRUE(InitializeTwoView(Intrinsics(), s.px0, s.px1, TwoViewOptions(), &r, &why)) << why;
  EXPECT_FALSE(r.used_homography);
  EXPECT_GT(r.score_f, r.score_h);
  ExpectMatchesTruth(s, r, 0.05, 0.5);
}

// (c) A pure rotation, and a 0.1 m baseline at 100 m: rejected with a reason, not accepted.
TEST(TwoViewInitializer, RejectsPureRotationAndTinyBaseline) {
  const Eigen::Quaterniond rot(Eigen::AngleAxisd(3.0 * kDeg, Eigen::Vector3d(0.1, 1.0, 0.3).normalized()));
  for (const Eigen::Vector3d& centre : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0, 0)}) {
    for (int scene = 0; scene < 2; ++scene) {
      const Scene s = scene == 0 ? MakeScene(rot, centre, [](double, double, Rng&) { return 100.0; }, 600, 0.5, 0.1, 6)
                                 : MakeScene(rot, centre, [](double, double, Rng& rng) { return rng.Uniform(60.0, 140.0); },
                                             600, 0.5, 0.1, 7);
      TwoViewResult r;
      std::string why;
      EXPECT_FALSE(InitializeTwoView(Intrinsics(), s.px0, s.px1, TwoViewOptions(), &r, &why))
          << "baseline " << centre.norm() << " m accepted: " << r.BriefReport();
      EXPECT_FALSE(why.empty());
      std::printf("[ two-view ] baseline %.1f m, scene %d rejected: %s\n", centre.norm(), scene, why.c_str());
    }
  }
}

// (d) Too few matches, inconsistent input, bad options: false with a reason, no crash.
TEST(TwoViewInitializer, RefusesBadInput) {
  const Scene s = MakeScene(Eigen::Quaterniond::Identity(), Eigen::Vector3d(10, 0, 0),
                            [](double, double, Rng&) { return 100.0; }, 7, 0.5, 0.0, 8);
  TwoViewResult r;
  std::string why;
  EXPECT_FALSE(InitializeTwoView(Intrinsics(), s.px0, s.px1, TwoViewOptions(), &r, &why));
  EXPECT_EQ(why, "only 7 matches (need at least 8)");
  EXPECT_FALSE(InitializeTwoView(Intrinsics(), {}, {}, TwoViewOptions(), &r, &why));
  std::vector<Eigen::Vector2d> shorter(s.px1.begin(), s.px1.end() - 1);
  EXPECT_FALSE(InitializeTwoView(Intrinsics(), s.px0, shorter, TwoViewOptions(), &r, &why));
  EXPECT_EQ(why, "7 pixels in view 0 but 6 in view 1");
  // Eight identical matches: degenerate, must not crash.
  std::vector<Eigen::Vector2d> same(12, Eigen::Vector2d(100, 100));
  EXPECT_FALSE(InitializeTwoView(Intrinsics(), same, same, TwoViewOptions(), &r, &why));
  EXPECT_FALSE(why.empty());
  std::printf("[ two-view ] 12 identical matches rejected: %s\n", why.c_str());
  // Collinear matches (a road edge): degenerate for both models.
  std::vector<Eigen::Vector2d> line0, line1;
  for (int i = 0; i < 40; ++i) {
    line0.emplace_back(100 + 20 * i, 50 + 10 * i);
    line1.emplace_back(110 + 20 * i, 52 + 10 * i);
  }
  EXPECT_FALSE(InitializeTwoView(Intrinsics(), line0, line1, TwoViewOptions(), &r, &why));
  std::printf("[ two-view ] collinear matches rejected: %s\n", why.c_str());
  std::vector<Eigen::Vector2d> with_nan = same;
  with_nan[3].x() = NAN;
  EXPECT_FALSE(InitializeTwoView(Intrinsics(), with_nan, same, TwoViewOptions(), &r, &why));
  EXPECT_EQ(why, "match 3 is not finite");
  TwoViewOptions bad;
  bad.ransac_iterations = 0;
  EXPECT_FALSE(InitializeTwoView(Intrinsics(), same, same, bad, &r, &why));
  EXPECT_EQ(why, "bad options: ransac_iterations: must be in [1, 100000]");
  PinholeIntrinsics no_focal;
  no_focal.fx = 0;
  EXPECT_FALSE(InitializeTwoView(no_focal, same, same, TwoViewOptions(), &r, &why));
}

// The whole front end on real frames: ORB, window matching and initialisation on consecutive
// phantom3-village frames (160 m above a village, 1.2 s apart at the start), against the
// dataset's own trajectory (itself an estimate, hence the loose bounds).
TEST(TwoViewInitializer, RealPhantom3VillagePairs) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::string folder = data + "/phantom3-village";
  InputReport report;
  const NpuConfig config = ReadNpuConfig(folder + "/config.cfg", &report);
  const std::vector<TimedPose> poses = ReadNpuTrajectory(folder + "/trajectory.txt", &report);
  ASSERT_GT(poses.size(), 301u);
  const PinholeIntrinsics k{config.fx, config.fy, config.cx, config.cy};
  const OrbExtractor extractor{OrbOptions()};
  auto features = [&](size_t i) {
    char name[64];
    std::snprintf(name, sizeof(name), "/rgb/%.6f.jpg", poses[i].t_ns * 1e-9);
    const cv::Mat gray = cv::imread(folder + name, cv::IMREAD_GRAYSCALE);
    EXPECT_EQ(gray.cols, config.width) << name;
    return extractor.Extract(gray);
  };
  for (size_t i : {size_t{0}, size_t{100}, size_t{300}}) {
    const FrameFeatures f0 = features(i), f1 = features(i + 1);
    const auto matches = MatchInWindow(f0, f1, 100.0, MatchOptions());
    std::vector<Eigen::Vector2d> px0, px1;
    for (auto [a, b] : matches) {
      px0.emplace_back(f0.keypoints[a].pt.x, f0.keypoints[a].pt.y);
      px1.emplace_back(f1.keypoints[b].pt.x, f1.keypoints[b].pt.y);
    }
    TwoViewResult r;
    std::string why;
    ASSERT_TRUE(InitializeTwoView(k, px0, px1, TwoViewOptions(), &r, &why)) << "frame " << i << ": " << why;
    const Rigid3d truth = poses[i + 1].world_from_cam.Inverse() * poses[i].world_from_cam;
    const double rot_err = RotationAngle(truth.Inverse() * r.cam1_from_cam0) / kDeg;
    const double dir_err = AngleDeg(truth.translation, r.cam1_from_cam0.translation);
    std::printf("[ real ] frame %zu: %zu matches, %s; rotation error %.3f deg, direction error %.2f deg\n", i,
                matches.size(), r.BriefReport().c_str(), rot_err, dir_err);
    EXPECT_GT(r.points_in_cam0.size(), 150u);
    EXPECT_LT(rot_err, 0.5);
    EXPECT_LT(dir_err, 3.0);
  }
}

}  // namespace
}  // namespace orthofuse
