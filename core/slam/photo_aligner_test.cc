#include "core/slam/photo_aligner.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <random>

#include <opencv2/imgproc.hpp>

#include "tests/testing.h"

namespace orthofuse {
namespace {

constexpr double kGroundGsd = 0.05;  // m per texture pixel
constexpr int kGroundPx = 3000;      // 150 m x 150 m, centred on the origin, north up

// The photo of the textured plane z = 0 from world_from_cam (a homography of the texture).
cv::Mat Photograph(const cv::Mat& ground, const Camera& camera, const Rigid3d& world_from_cam) {
  const Eigen::Matrix3d k_inv = [&]() -> Eigen::Matrix3d {
    Eigen::Matrix3d k;
    k << camera.fx(), 0, camera.cx(), 0, camera.fy(), camera.cy(), 0, 0, 1;
    return k.inverse();
  }();
  std::vector<cv::Point2f> image_pts, ground_pts;
  for (const auto& [x, y] : {std::pair<double, double>{0, 0}, {camera.width() - 1.0, 0},
                             {camera.width() - 1.0, camera.height() - 1.0}, {0, camera.height() - 1.0}}) {
    const Eigen::Vector3d d = world_from_cam.rotation * (k_inv * Eigen::Vector3d(x, y, 1));
    const Eigen::Vector3d c = world_from_cam.translation;
    const Eigen::Vector3d p = c + d * (-c.z() / d.z());
    image_pts.emplace_back(static_cast<float>(x), static_cast<float>(y));
    ground_pts.emplace_back(static_cast<float>(p.x() / kGroundGsd + kGroundPx / 2.0),
                            static_cast<float>(kGroundPx / 2.0 - p.y() / kGroundGsd));
  }
  const cv::Mat h = cv::getPerspectiveTransform(image_pts, ground_pts);  // image → texture
  cv::Mat photo;
  cv::warpPerspective(ground, photo, h, cv::Size(camera.width(), camera.height()),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
  return photo;
}

Eigen::Quaterniond Nadir(double yaw_deg, double tilt_x_deg, double tilt_y_deg) {
  // Image top along yaw (clockwise from north), then small tilts about the camera axes.
  const double a = yaw_deg * M_PI / 180;
  const Eigen::Vector3d heading(std::sin(a), std::cos(a), 0);
  Eigen::Matrix3d r;
  r.col(1) = -heading;
  r.col(2) = -Eigen::Vector3d::UnitZ();
  r.col(0) = r.col(1).cross(r.col(2));
  return Eigen::Quaterniond(r) * Eigen::AngleAxisd(tilt_x_deg * M_PI / 180, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(tilt_y_deg * M_PI / 180, Eigen::Vector3d::UnitY());
}

double AngleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return Eigen::AngleAxisd(a.inverse() * b).angle() * 180 / M_PI;
}

TEST(PhotoAligner, AlignsANadirGridWithNoisyGpsAndAttitudeToTheImagesEvenWithALaneYawFlipped) {
  const cv::Mat ground = testing::SyntheticImage(kGroundPx, kGroundPx, 7);
  const Camera camera = Camera::Pinhole(800, 600, 700, 700, 399.5, 299.5);
  std::mt19937 rng(3);
  std::normal_distribution<double> gps_h(0, 1.0), gps_v(0, 1.5), attitude(0, 1.0), tilt(0, 2.0);

  // Three lanes of five photos, 50 m up: ~70 % forward and ~55 % side overlap; lanes alternate.
  std::vector<Rigid3d> truth;
  PhotoAlignerOptions options;
  options.num_features = 1500;
  PhotoAligner aligner(camera, options);
  double prior_sq = 0;
  for (int lane = 0; lane < 3; ++lane) {
    for (int i = 0; i < 5; ++i) {
      const int along = lane % 2 == 0 ? i : 4 - i;
      const Eigen::Vector3d c(-19.0 + 19.0 * lane, -26.0 + 13.0 * along, 50.0);
      const Rigid3d pose(Nadir(lane % 2 == 0 ? 0 : 180, tilt(rng), tilt(rng)), c);
      truth.push_back(pose);
      PhotoPrior prior;
      prior.id = static_cast<int64_t>(truth.size()) - 1;
      prior.position = c + Eigen::Vector3d(gps_h(rng), gps_h(rng), gps_v(rng));
      prior.sigma_h_m = 1.0;
      prior.sigma_v_m = 1.5;
      prior.world_from_cam_rotation =
          pose.rotation * Eigen::AngleAxisd(attitude(rng) * M_PI / 180, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(attitude(rng) * M_PI / 180, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(attitude(rng) * M_PI / 180, Eigen::Vector3d::UnitZ());
      // The middle lane's attitude says the camera turned with the drone; it did not (DJI grids
      // report such yaws): only its tilt may be trusted.
      if (lane == 1) *prior.world_from_cam_rotation = *prior.world_from_cam_rotation * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ());
      prior_sq += (prior.position - c).squaredNorm();
      cv::Mat bgr;
      cv::cvtColor(Photograph(ground, camera, pose), bgr, cv::COLOR_GRAY2BGR);
      ASSERT_TRUE(aligner.AddPhoto(bgr, prior));
    }
  }
  const PhotoAlignment a = aligner.Solve();
  SCOPED_TRACE(a.summary.BriefReport());
  ASSERT_EQ(a.photos.size(), truth.size());
  EXPECT_EQ(a.summary.photos_aligned, 15);
  EXPECT_LT(a.summary.final_rms_px, 1.0);
  EXPECT_GT(a.summary.points, 1000);

  // The block is rigid: photo-to-photo rotations match the truth far better than the 1-degree
  // attitude priors, and its shape (centres after a similarity fit to the truth) to
  // centimetres; its absolute placement is only as good as 15 averaged fixes.
  Eigen::Matrix3Xd est_c(3, truth.size()), true_c(3, truth.size());
  double centre_sq = 0, worst_relative_deg = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    est_c.col(static_cast<long>(i)) = a.photos[i].world_from_cam.translation;
    true_c.col(static_cast<long>(i)) = truth[i].translation;
    centre_sq += (a.photos[i].world_from_cam.translation - truth[i].translation).squaredNorm();
    for (size_t j = i + 1; j < truth.size(); ++j) {
      const Eigen::Quaterniond est = a.photos[i].world_from_cam.rotation.inverse() * a.photos[j].world_from_cam.rotation;
      const Eigen::Quaterniond tru = truth[i].rotation.inverse() * truth[j].rotation;
      worst_relative_deg = std::max(worst_relative_deg, AngleDeg(est, tru));
    }
  }
  const double centre_rms = std::sqrt(centre_sq / truth.size());
  const double prior_rms = std::sqrt(prior_sq / truth.size());
  const Eigen::Matrix4d fit = Eigen::umeyama(est_c, true_c, true);
  const Eigen::Matrix3Xd fitted = (fit.topLeftCorner<3, 3>() * est_c).colwise() + fit.topRightCorner<3, 1>();
  const double shape_rms = std::sqrt((fitted - true_c).colwise().squaredNorm().mean());
  EXPECT_LT(worst_relative_deg, 0.3);
  EXPECT_LT(shape_rms, 0.1);
  EXPECT_LT(centre_rms, 2.0 * prior_rms);
  RecordProperty("centre_rms_m", std::to_string(centre_rms));
  RecordProperty("shape_rms_m", std::to_string(shape_rms));
  std::printf("centres: %.3f m RMS from the truth (priors %.3f m), shape %.3f m, worst relative rotation %.3f deg\n",
              centre_rms, prior_rms, shape_rms, worst_relative_deg);
  // The points lie on the ground plane (up to the block's absolute placement).
  double z_sum = 0;
  int z_n = 0;
  for (const auto& pts : a.points) {
    for (const Eigen::Vector3d& p : pts) z_sum += p.z(), ++z_n;
  }
  ASSERT_GT(z_n, 0);
  EXPECT_NEAR(z_sum / z_n, 0.0, 1.5);
}

TEST(PhotoAligner, PhotosThatShareNothingKeepTheirPriorAndAreNotAligned) {
  const cv::Mat ground = testing::SyntheticImage(kGroundPx, kGroundPx, 9);
  const Camera camera = Camera::Pinhole(800, 600, 700, 700, 399.5, 299.5);
  PhotoAligner aligner(camera, PhotoAlignerOptions{});
  std::vector<PhotoPrior> priors;
  for (int i = 0; i < 2; ++i) {
    PhotoPrior p;
    p.id = i;
    p.position = Eigen::Vector3d(-50.0 + 100.0 * i, 0, 40);  // footprints 100 m apart
    p.world_from_cam_rotation = Nadir(0, 0, 0);
    priors.push_back(p);
    cv::Mat bgr;
    cv::cvtColor(Photograph(ground, camera, Rigid3d(*p.world_from_cam_rotation, p.position)), bgr, cv::COLOR_GRAY2BGR);
    ASSERT_TRUE(aligner.AddPhoto(bgr, p));
  }
  EXPECT_FALSE(aligner.AddPhoto(cv::Mat(10, 10, CV_8UC3), priors[0]));  // wrong size: refused
  const PhotoAlignment a = aligner.Solve();
  EXPECT_EQ(a.summary.photos_aligned, 0);
  EXPECT_FALSE(a.summary.message.empty());
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_FALSE(a.photos[i].aligned);
    EXPECT_TRUE(a.photos[i].world_from_cam.translation.isApprox(priors[i].position));
  }
}

TEST(PhotoAligner, OptionsAreChecked) {
  PhotoAlignerOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why));
  o.min_pair_inliers = 3;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("min_pair_inliers"), std::string::npos);
  EXPECT_THROW(PhotoAligner(Camera::Pinhole(100, 100, 50, 50, 50, 50), o), std::invalid_argument);
}

}  // namespace
}  // namespace orthofuse
