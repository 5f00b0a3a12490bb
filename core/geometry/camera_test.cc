#include "core/geometry/camera.h"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <random>
#include <string>
#include <vector>

namespace orthofuse {
namespace {

// Realistic lenses: a strong wide-angle Brown–Conrady (barrel, ~13% at the corners), a mild
// one like a drone camera, and a GoPro-like fisheye with ~145 degree diagonal view.
Camera StrongBrown() {
  return Camera::BrownConrady(1920, 1080, 1400.0, 1395.0, 962.3, 538.1,
                              {-0.28, 0.09, 0.0008, -0.0005, -0.01});
}
Camera MildBrown() {
  return Camera::BrownConrady(4000, 3000, 2340.0, 2340.0, 2003.0, 1497.0,
                              {-0.12, 0.10, 0.001, 0.001, -0.03});
}
Camera Fisheye() {
  return Camera::Fisheye(1920, 1080, 820.0, 821.0, 959.0, 541.0, {0.05, -0.02, 0.004, -0.0005});
}
Camera Pinhole() { return Camera::Pinhole(960, 540, 610.0, 610.0, 480.0, 270.0); }
std::vector<Camera> AllCameras() { return {Pinhole(), MildBrown(), StrongBrown(), Fisheye()}; }

// Pixels on a grid covering the whole image, edges (-0.5, size - 0.5) included.
std::vector<Eigen::Vector2d> PixelGrid(const Camera& cam, int steps) {
  std::vector<Eigen::Vector2d> px;
  for (int i = 0; i <= steps; ++i) {
    for (int j = 0; j <= steps; ++j) {
      px.emplace_back(-0.5 + cam.width() * i / static_cast<double>(steps),
                      -0.5 + cam.height() * j / static_cast<double>(steps));
    }
  }
  return px;
}

TEST(Camera, ProfilesOfTheTestAreValid) {
  for (const Camera& cam : AllCameras()) {
    std::string reason;
    EXPECT_TRUE(cam.Check(&reason)) << ToString(cam.model()) << ": " << reason;
  }
}

TEST(Camera, ProjectUnprojectRoundTripOverWholeImage) {
  for (const Camera& cam : AllCameras()) {
    double worst = 0.0;
    for (const Eigen::Vector2d& px : PixelGrid(cam, 60)) {
      const Eigen::Vector3d ray = cam.Unproject(px);
      EXPECT_NEAR(ray.norm(), 1.0, 1e-12);
      worst = std::max(worst, (cam.Project(ray) - px).norm());
      worst = std::max(worst, (cam.Project(7.5 * ray) - px).norm());  // any depth
    }
    EXPECT_LT(worst, 1e-6) << ToString(cam.model());
  }
}

TEST(Camera, UnprojectProjectRoundTripOnRays) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  for (const Camera& cam : AllCameras()) {
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector3d ray = Eigen::Vector3d(u(rng), 0.6 * u(rng), 1.0).normalized();
      EXPECT_LT((cam.Unproject(cam.Project(ray)) - ray).norm(), 1e-10);
    }
  }
}

std::vector<cv::Point3d> RandomPointsInView(const Camera& cam, int n) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ux(0.0, cam.width() - 1.0), uy(0.0, cam.height() - 1.0),
      depth(0.5, 80.0);
  std::vector<cv::Point3d> points;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d ray = cam.Unproject(Eigen::Vector2d(ux(rng), uy(rng)));
    const Eigen::Vector3d p = ray * depth(rng);
    points.emplace_back(p.x(), p.y(), p.z());
  }
  return points;
}

void ExpectMatchesOpenCv(const Camera& cam, const std::vector<cv::Point2d>& cv_px,
                         const std::vector<cv::Point3d>& points) {
  ASSERT_EQ(cv_px.size(), points.size());
  double worst = 0.0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d px = cam.Project(Eigen::Vector3d(points[i].x, points[i].y, points[i].z));
    worst = std::max(worst, (px - Eigen::Vector2d(cv_px[i].x, cv_px[i].y)).norm());
  }
  EXPECT_LT(worst, 1e-9) << ToString(cam.model());
}

TEST(Camera, ProjectMatchesCvProjectPoints) {
  const cv::Mat zero = cv::Mat::zeros(3, 1, CV_64F);
  for (const Camera& cam : {Pinhole(), MildBrown(), StrongBrown()}) {
    const std::vector<cv::Point3d> points = RandomPointsInView(cam, 1000);
    std::vector<cv::Point2d> cv_px;
    cv::projectPoints(points, zero, zero, cam.CvK(), cam.CvDistortion(), cv_px);
    ExpectMatchesOpenCv(cam, cv_px, points);
  }
}

TEST(Camera, ProjectMatchesCvFisheyeProjectPoints) {
  const Camera cam = Fisheye();
  const std::vector<cv::Point3d> points = RandomPointsInView(cam, 1000);
  std::vector<cv::Point2d> cv_px;
  cv::fisheye::projectPoints(points, cv_px, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cam.CvK(),
                             cam.CvDistortion());
  ExpectMatchesOpenCv(cam, cv_px, points);
}

TEST(Camera, UndistortPixelMatchesCvUndistortPoints) {
  for (const Camera& cam : {MildBrown(), StrongBrown()}) {
    std::vector<cv::Point2d> src;
    for (const Eigen::Vector2d& px : PixelGrid(cam, 20)) src.emplace_back(px.x(), px.y());
    std::vector<cv::Point2d> dst;
    cv::undistortPoints(src, dst, cam.CvK(), cam.CvDistortion(), cv::noArray(), cam.CvK(),
                        cv::TermCriteria(cv::TermCriteria::COUNT, 500, 0.0));
    for (size_t i = 0; i < src.size(); ++i) {
      const Eigen::Vector2d ours = cam.UndistortPixel(Eigen::Vector2d(src[i].x, src[i].y));
      EXPECT_LT((ours - Eigen::Vector2d(dst[i].x, dst[i].y)).norm(), 1e-6);
    }
  }
  const Camera pin = Pinhole();
  EXPECT_LT(
      (pin.UndistortPixel(Eigen::Vector2d(12.25, 500.5)) - Eigen::Vector2d(12.25, 500.5)).norm(),
      1e-12);
}

TEST(Camera, UndistortPixelIsThePinholeProjectionOfTheRay) {
  for (const Camera& cam : AllCameras()) {
    const Camera pin = cam.PinholeEquivalent();
    for (const Eigen::Vector2d& px : PixelGrid(cam, 10)) {
      EXPECT_LT((cam.UndistortPixel(px) - pin.Project(cam.Unproject(px))).norm(), 1e-7);
    }
  }
}

TEST(Camera, UndistortMapsMatchOpenCv) {
  for (const Camera& cam : {MildBrown().Scaled(1000, 750), StrongBrown(), Fisheye()}) {
    cv::Mat map1, map2, cv1, cv2;
    cam.UndistortMaps(&map1, &map2);
    ASSERT_EQ(map1.type(), CV_32FC1);
    ASSERT_EQ(map1.size(), cv::Size(cam.width(), cam.height()));
    const cv::Size size(cam.width(), cam.height());
    if (cam.model() == CameraModel::kFisheye) {
      cv::fisheye::initUndistortRectifyMap(cam.CvK(), cam.CvDistortion(), cv::Matx33d::eye(),
                                           cam.CvK(), size, CV_32FC1, cv1, cv2);
    } else {
      cv::initUndistortRectifyMap(cam.CvK(), cam.CvDistortion(), cv::noArray(), cam.CvK(), size,
                                  CV_32FC1, cv1, cv2);
    }
    EXPECT_LT(cv::norm(map1, cv1, cv::NORM_INF), 2e-3) << ToString(cam.model());
    EXPECT_LT(cv::norm(map2, cv2, cv::NORM_INF), 2e-3) << ToString(cam.model());
  }
  cv::Mat map1, map2;
  Pinhole().UndistortMaps(&map1, &map2);
  EXPECT_FLOAT_EQ(map1.at<float>(17, 33), 33.0f);
  EXPECT_FLOAT_EQ(map2.at<float>(17, 33), 17.0f);
}

TEST(Camera, ScaledFollowsCvResizePixelCentres) {
  // An image whose value is its own x (or y) coordinate: after cv::resize, each pixel holds
  // the source coordinate it was sampled from. The scaled camera must project every point
  // to the pixel whose source coordinate is the original projection.
  cv::Mat xs(1080, 1920, CV_32F), ys(1080, 1920, CV_32F);
  for (int v = 0; v < xs.rows; ++v) {
    for (int u = 0; u < xs.cols; ++u) {
      xs.at<float>(v, u) = static_cast<float>(u);
      ys.at<float>(v, u) = static_cast<float>(v);
    }
  }
  for (const cv::Size& new_size : {cv::Size(960, 540), cv::Size(1280, 720), cv::Size(640, 270)}) {
    cv::Mat xs_small, ys_small;
    cv::resize(xs, xs_small, new_size, 0, 0, cv::INTER_LINEAR);
    cv::resize(ys, ys_small, new_size, 0, 0, cv::INTER_LINEAR);
    for (const Camera& cam : {StrongBrown(), Fisheye()}) {
      const Camera small = cam.Scaled(new_size.width, new_size.height);
      std::string reason;
      EXPECT_TRUE(small.Check(&reason)) << reason;
      for (int v = 10; v < new_size.height - 10; v += 37) {
        for (int u = 10; u < new_size.width - 10; u += 41) {
          const Eigen::Vector3d ray = small.Unproject(Eigen::Vector2d(u, v));
          const Eigen::Vector2d src = cam.Project(ray);
          EXPECT_NEAR(src.x(), xs_small.at<float>(v, u), 2e-3);
          EXPECT_NEAR(src.y(), ys_small.at<float>(v, u), 2e-3);
        }
      }
    }
  }
}

TEST(Camera, ScaledNumbersAndRoundTrip) {
  const Camera cam = Camera::Pinhole(4000, 3000, 2340.0, 2340.0, 1999.5, 1499.5);
  const Camera half = cam.Scaled(2000, 1500);
  EXPECT_DOUBLE_EQ(half.fx(), 1170.0);
  EXPECT_DOUBLE_EQ(half.cx(), 999.5);  // the centre stays the centre
  EXPECT_DOUBLE_EQ(half.cy(), 749.5);
  const Camera back = half.Scaled(4000, 3000);
  EXPECT_DOUBLE_EQ(back.cx(), cam.cx());
  EXPECT_DOUBLE_EQ(back.fy(), cam.fy());
  EXPECT_EQ(StrongBrown().Scaled(960, 540).distortion(), StrongBrown().distortion());
  const Camera crop = cam.Cropped(0, 375, 4000, 2250);  // 16:9 out of 4:3
  EXPECT_DOUBLE_EQ(crop.cy(), 1124.5);
  EXPECT_EQ(crop.height(), 2250);
}

TEST(Camera, FisheyeSeesBeyondNinetyDegrees) {
  const Camera wide = Camera::Fisheye(1000, 1000, 250.0, 250.0, 499.5, 499.5, {0.0, 0.0, 0.0, 0.0});
  std::string reason;
  ASSERT_TRUE(wide.Check(&reason)) << reason;  // corners at theta = 2.83 rad
  const double theta = 100.0 / 180.0 * 3.14159265358979323846;
  const Eigen::Vector3d ray(std::sin(theta), 0.0, std::cos(theta));
  const Eigen::Vector2d px = wide.Project(ray);
  EXPECT_NEAR(px.x(), 499.5 + 250.0 * theta, 1e-9);
  EXPECT_LT((wide.Unproject(px) - ray).norm(), 1e-12);
  EXPECT_TRUE(std::isnan(wide.UndistortPixel(px).x()));
}

TEST(Camera, BehindTheCameraIsNaN) {
  EXPECT_TRUE(std::isnan(StrongBrown().Project(Eigen::Vector3d(0.1, 0.1, -1.0)).x()));
  EXPECT_TRUE(std::isnan(Pinhole().Project(Eigen::Vector3d(0.1, 0.1, 0.0)).y()));
}

std::string Reason(const Camera& cam) {
  std::string reason;
  EXPECT_FALSE(cam.Check(&reason));
  return reason;
}

TEST(Camera, CheckRejectsBadCameras) {
  EXPECT_EQ(Reason(Camera::Pinhole(0, 540, 610, 610, 480, 270)).rfind("width:", 0), 0u);
  EXPECT_EQ(Reason(Camera::Pinhole(960, -1, 610, 610, 480, 270)).rfind("height:", 0), 0u);
  EXPECT_EQ(Reason(Camera::Pinhole(960, 540, 0, 610, 480, 270)).rfind("fx:", 0), 0u);
  EXPECT_EQ(Reason(Camera::Pinhole(960, 540, 610, NAN, 480, 270)).rfind("fy:", 0), 0u);
  EXPECT_EQ(Reason(Camera::Pinhole(960, 540, 610, 610, 960, 270)).rfind("cx:", 0), 0u);
  EXPECT_EQ(Reason(Camera::Pinhole(960, 540, 610, 610, 480, -3)).rfind("cy:", 0), 0u);
  EXPECT_EQ(Reason(Camera::BrownConrady(960, 540, 610, 610, 480, 270, {0.1, 0.2}))
                .rfind("distortion: model brown_conrady takes 5 coefficients, got 2", 0),
            0u);
  EXPECT_EQ(Reason(Camera(CameraModel::kPinhole, 960, 540, 610, 610, 480, 270, {0.1}))
                .rfind("distortion:", 0),
            0u);
  // Strong barrel distortion on a wide view folds back before the corners.
  const std::string fold =
      Reason(Camera::BrownConrady(1920, 1080, 700, 700, 960, 540, {-0.5, 0.0, 0.0, 0.0, 0.0}));
  EXPECT_NE(fold.find("not invertible"), std::string::npos) << fold;
  const std::string fish =
      Reason(Camera::Fisheye(1920, 1080, 500, 500, 960, 540, {-0.3, 0.0, 0.0, 0.0}));
  EXPECT_EQ(fish.rfind("distortion:", 0), 0u) << fish;
}

TEST(Camera, ModelNames) {
  CameraModel m = CameraModel::kPinhole;
  EXPECT_TRUE(CameraModelFromString("fisheye", &m));
  EXPECT_EQ(m, CameraModel::kFisheye);
  EXPECT_FALSE(CameraModelFromString("Fisheye", &m));
  EXPECT_STREQ(ToString(CameraModel::kBrownConrady), "brown_conrady");
  EXPECT_EQ(NumDistortionParams(CameraModel::kFisheye), 4);
}

}  // namespace
}  // namespace orthofuse
