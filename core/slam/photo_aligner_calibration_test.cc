// The photo aligner on rendered photo surveys through a distorting lens it does not know:
// self-calibration of focal length and k1, k2; a fix far off rejected by the robust
// georeference; a photo without a fix placed by the images; climb-out photos left out of the
// mosaic (photo_selection).
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <random>

#include <opencv2/imgproc.hpp>

#include "core/slam/photo_aligner.h"
#include "core/slam/photo_bundle.h"
#include "core/slam/photo_selection.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

constexpr double kGroundGsd = 0.05;  // m per texture pixel
constexpr int kGroundPx = 3600;      // 180 m x 180 m, centred on the origin, north up

// The photo of the textured plane z = 0 through `camera` (with its distortion) from
// world_from_cam: every pixel's ray (Camera::Unproject, on a 4 px lattice, interpolated)
// intersected with the plane and the texture sampled there.
cv::Mat Photograph(const cv::Mat& ground, const Camera& camera, const Rigid3d& world_from_cam) {
  constexpr int kStep = 4;
  const int gw = camera.width() / kStep + 2, gh = camera.height() / kStep + 2;
  cv::Mat coarse_x(gh, gw, CV_32F), coarse_y(gh, gw, CV_32F);
  for (int r = 0; r < gh; ++r) {
    for (int c = 0; c < gw; ++c) {
      const Eigen::Vector3d d = world_from_cam.rotation * camera.Unproject(Eigen::Vector2d(c * kStep, r * kStep));
      const Eigen::Vector3d o = world_from_cam.translation;
      const Eigen::Vector3d p = o + d * (-o.z() / d.z());
      coarse_x.at<float>(r, c) = static_cast<float>(p.x() / kGroundGsd + kGroundPx / 2.0);
      coarse_y.at<float>(r, c) = static_cast<float>(kGroundPx / 2.0 - p.y() / kGroundGsd);
    }
  }
  // Bilinear between lattice nodes: full-resolution maps (node k at pixel k * kStep).
  cv::Mat map_x(camera.height(), camera.width(), CV_32F), map_y(camera.height(), camera.width(), CV_32F);
  for (int y = 0; y < camera.height(); ++y) {
    const int r = y / kStep;
    const float fy = static_cast<float>(y % kStep) / kStep;
    for (int x = 0; x < camera.width(); ++x) {
      const int c = x / kStep;
      const float fx = static_cast<float>(x % kStep) / kStep;
      auto lerp = [&](const cv::Mat& m) {
        return (1 - fy) * ((1 - fx) * m.at<float>(r, c) + fx * m.at<float>(r, c + 1)) +
               fy * ((1 - fx) * m.at<float>(r + 1, c) + fx * m.at<float>(r + 1, c + 1));
      };
      map_x.at<float>(y, x) = lerp(coarse_x);
      map_y.at<float>(y, x) = lerp(coarse_y);
    }
  }
  cv::Mat photo;
  cv::remap(ground, photo, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REFLECT);
  cv::Mat bgr;
  cv::cvtColor(photo, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

// Image top along yaw (clockwise from north), tilted about the camera's x and y axes.
Eigen::Quaterniond Nadir(double yaw_deg, double tilt_x_deg, double tilt_y_deg) {
  const double a = yaw_deg * M_PI / 180;
  const Eigen::Vector3d heading(std::sin(a), std::cos(a), 0);
  Eigen::Matrix3d r;
  r.col(1) = -heading;
  r.col(2) = -Eigen::Vector3d::UnitZ();
  r.col(0) = r.col(1).cross(r.col(2));
  return Eigen::Quaterniond(r) * Eigen::AngleAxisd(tilt_x_deg * M_PI / 180, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(tilt_y_deg * M_PI / 180, Eigen::Vector3d::UnitY());
}

struct RenderedSurvey {
  std::vector<Rigid3d> truth;
  std::vector<PhotoPrior> priors;
  std::vector<cv::Mat> photos;
};

// Four lanes of six photos at 44-56 m (~70 % forward, ~60 % side overlap, up to 6 degrees
// of tilt, no attitude prior), GPS 1 m / 1.5 m noise; `climb` photos first, low over the start
// of lane 0 (15-22 m up) as a fixed wing climbing out; fix `bad_fix` (an index into the
// survey photos, -1: none) is 40 m off.
RenderedSurvey Render(const cv::Mat& ground, const Camera& lens, int climb, int bad_fix) {
  RenderedSurvey s;
  std::mt19937 rng(11);
  std::normal_distribution<double> gps_h(0, 1.0), gps_v(0, 1.5), tilt(0, 3.0);
  auto add = [&](const Eigen::Vector3d& c, double yaw, bool bad) {
    const Rigid3d pose(Nadir(yaw, std::clamp(tilt(rng), -6.0, 6.0), std::clamp(tilt(rng), -6.0, 6.0)), c);
    PhotoPrior p;
    p.id = static_cast<int64_t>(s.truth.size());
    p.name = "photo_" + std::to_string(p.id);
    p.t_s = 2.0 * static_cast<double>(p.id);
    p.position = c + Eigen::Vector3d(gps_h(rng), gps_h(rng), gps_v(rng));
    if (bad) p.position += Eigen::Vector3d(40, -25, 0);
    p.sigma_h_m = 1.0;
    p.sigma_v_m = 1.5;
    s.truth.push_back(pose);
    s.priors.push_back(p);
    s.photos.push_back(Photograph(ground, lens, pose));
  };
  for (int i = 0; i < climb; ++i) add(Eigen::Vector3d(-36.0, -48.0 + 6.0 * i, 15.0 + 3.5 * i), 0, false);
  int k = 0;
  for (int lane = 0; lane < 4; ++lane) {
    for (int i = 0; i < 6; ++i, ++k) {
      const int along = lane % 2 == 0 ? i : 5 - i;
      // Fixed-wing height keeping: lanes flown 44-56 m up (what makes the focal length
      // observable over flat ground: at one height it trades off against the ground's depth).
      const double z = 50.0 + (lane == 0 ? -6 : lane == 1 ? 6 : lane == 2 ? -2 : 2) + (along % 3 - 1) * 1.5;
      add(Eigen::Vector3d(-36.0 + 24.0 * lane, -40.0 + 16.0 * along, z), lane % 2 == 0 ? 0 : 180, k == bad_fix);
    }
  }
  return s;
}

TEST(PhotoAlignerCalibration, RecoversFocalLengthAndRadialDistortionAndRejectsAFarFix) {
  const cv::Mat ground = testing::SyntheticImage(kGroundPx, kGroundPx, 21);
  // The lens: f 700 px, barrel distortion (1.6 % at the corners); the aligner is told f 770
  // (the EXIF rules' kind of 10 % error) and no distortion.
  const Camera lens = Camera::BrownConrady(800, 600, 700, 700, 399.5, 299.5, {-0.10, 0.03, 0, 0, 0});
  const Camera nominal = Camera::Pinhole(800, 600, 770, 770, 399.5, 299.5);
  const int bad = 9;
  const RenderedSurvey s = Render(ground, lens, 0, bad);
  PhotoAlignerOptions options;
  options.num_features = 2000;
  PhotoAligner aligner(nominal, options);
  for (size_t i = 0; i < s.photos.size(); ++i) ASSERT_TRUE(aligner.AddPhoto(s.photos[i], s.priors[i]));
  const PhotoAlignment a = aligner.Solve();
  SCOPED_TRACE(a.summary.BriefReport());
  std::printf("%s\n", a.summary.BriefReport().c_str());
  EXPECT_EQ(a.summary.photos_aligned, static_cast<int>(s.photos.size()));
  EXPECT_LT(a.summary.final_rms_photo_px, 0.6);
  // The calibrated camera: focal length to 2 % (the 50 m height is known to ~0.3 m from 24
  // fixes of 1.5 m), the distortion's effect at the image corner to 0.5 px.
  ASSERT_EQ(a.camera.model(), CameraModel::kBrownConrady);
  EXPECT_NEAR(a.camera.fx(), 700, 14);
  EXPECT_NEAR(a.camera.distortion()[0], -0.10, 0.03);
  const Eigen::Vector3d corner_ray = lens.Unproject(Eigen::Vector2d(0, 0));
  const Camera same_f = Camera::BrownConrady(800, 600, 700, 700, 399.5, 299.5, a.camera.distortion());
  EXPECT_LT((same_f.Project(corner_ray) - Eigen::Vector2d(0, 0)).norm(), 1.0);
  // The uncalibrated start would be far off at the corner: 1.6 % of 500 px.
  const Camera no_k = Camera::Pinhole(800, 600, 700, 700, 399.5, 299.5);
  EXPECT_GT((no_k.Project(corner_ray) - Eigen::Vector2d(0, 0)).norm(), 5.0);

  // The fix 40 m off gets no weight; its photo lands where it was, not at the fix.
  EXPECT_EQ(a.summary.gps_outliers, 1);
  EXPECT_EQ(a.photos[bad].gps_weight, 0.0);
  EXPECT_GT(a.photos[bad].gps_residual_m.norm(), 30.0);
  EXPECT_LT((a.photos[bad].world_from_cam.translation - s.truth[bad].translation).norm(), 2.0);
  double worst = 0;
  for (size_t i = 0; i < s.truth.size(); ++i) {
    if (static_cast<int>(i) == bad) continue;
    EXPECT_GT(a.photos[i].gps_weight, 0.0) << i;
    worst = std::max(worst, (a.photos[i].world_from_cam.translation - s.truth[i].translation).norm());
  }
  EXPECT_LT(worst, 2.0);
  EXPECT_LT(a.summary.prior_inlier_rms_m, 2.5);
  EXPECT_EQ(a.summary.groups, 1);
}

TEST(PhotoAlignerCalibration, HeldIntrinsicsStayAsGiven) {
  const cv::Mat ground = testing::SyntheticImage(kGroundPx, kGroundPx, 22);
  const Camera lens = Camera::Pinhole(800, 600, 700, 700, 399.5, 299.5);
  const RenderedSurvey s = Render(ground, lens, 0, -1);
  PhotoAlignerOptions options;
  options.num_features = 1500;
  options.self_calibrate = false;
  PhotoAligner aligner(Camera::Pinhole(800, 600, 720, 720, 399.5, 299.5), options);
  for (size_t i = 0; i < s.photos.size(); ++i) ASSERT_TRUE(aligner.AddPhoto(s.photos[i], s.priors[i]));
  const PhotoAlignment a = aligner.Solve();
  EXPECT_EQ(a.camera.fx(), 720);
  EXPECT_EQ(a.camera.distortion()[0], 0.0);
  EXPECT_EQ(a.summary.gps_outliers, 0);
}

TEST(PhotoAlignerCalibration, ClimbOutPhotosAreLeftOutOfTheMosaicWithTheirReason) {
  const cv::Mat ground = testing::SyntheticImage(kGroundPx, kGroundPx, 23);
  const Camera lens = Camera::Pinhole(800, 600, 700, 700, 399.5, 299.5);
  const int climb = 3;
  RenderedSurvey s = Render(ground, lens, climb, -1);
  // One photo of the survey without a GPS tag: aligned by the images alone.
  const int untagged = climb + 8;
  s.priors[untagged].has_fix = false;
  s.priors[untagged].position = Eigen::Vector3d(1e6, 1e6, 0);  // ignored
  PhotoAlignerOptions options;
  options.num_features = 1500;
  PhotoAligner aligner(lens, options);
  for (size_t i = 0; i < s.photos.size(); ++i) ASSERT_TRUE(aligner.AddPhoto(s.photos[i], s.priors[i]));
  const PhotoAlignment a = aligner.Solve();
  SCOPED_TRACE(a.summary.BriefReport());
  EXPECT_GE(a.summary.photos_aligned, static_cast<int>(s.photos.size()) - climb);
  EXPECT_EQ(a.summary.without_fix, 1);
  EXPECT_TRUE(a.photos[untagged].aligned);
  EXPECT_LT((a.photos[untagged].world_from_cam.translation - s.truth[untagged].translation).norm(), 2.0);
  EXPECT_TRUE(std::isnan(a.photos[untagged].gps_residual_m.x()));
  EXPECT_EQ(a.photos[untagged].gps_weight, 0.0);
  const PhotoSelection sel = SelectPhotos(a, s.priors, PhotoSelectionOptions());
  SCOPED_TRACE(sel.BriefReport());
  EXPECT_NEAR(sel.survey_height_m, 50.0, 2.0);
  for (int i = 0; i < climb; ++i) {
    EXPECT_FALSE(sel.choices[i].blend) << i;
    EXPECT_EQ(sel.choices[i].reason_key, "low") << sel.choices[i].reason;
    EXPECT_NE(sel.choices[i].reason.find("m above the ground"), std::string::npos);
  }
  for (size_t i = climb; i < s.photos.size(); ++i) EXPECT_TRUE(sel.choices[i].blend) << i << ": " << sel.choices[i].reason;
  EXPECT_EQ(sel.left_out.at("low"), climb);
  EXPECT_EQ(sel.blended, static_cast<int>(s.photos.size()) - climb);
}

}  // namespace
}  // namespace orthofuse
