#include "app/sim/ground_view.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <iostream>

namespace orthofuse {
namespace {

// A dark texture with Gaussian blobs (sigma 3 texels) on a regular grid of known centres.
GroundTexture BlobTexture(std::vector<Eigen::Vector2d>* centres_px) {
  GroundTexture t;
  t.gsd_m = 0.05;
  t.heading_deg = 17.0;  // not axis-aligned: exercises the texture's georeference
  t.image = cv::Mat(3000, 3000, CV_8UC3, cv::Scalar::all(20));
  cv::Mat acc(t.image.size(), CV_32F, cv::Scalar(0));
  for (int r = 60; r < 3000 - 60; r += 75) {
    for (int c = 60; c < 3000 - 60; c += 75) {
      const Eigen::Vector2d centre(c + 0.3, r + 0.6);  // off the pixel grid on purpose
      centres_px->push_back(centre);
      for (int y = r - 12; y <= r + 12; ++y)
        for (int x = c - 12; x <= c + 12; ++x) {
          const double d2 = std::pow(x - centre.x(), 2) + std::pow(y - centre.y(), 2);
          acc.at<float>(y, x) += static_cast<float>(220.0 * std::exp(-d2 / (2 * 9.0)));
        }
    }
  }
  cv::Mat grey;
  acc.convertTo(grey, CV_8U, 1.0, 20.0);
  cv::cvtColor(grey, t.image, cv::COLOR_GRAY2BGR);
  return t;
}

Camera DistortedCamera() {
  return Camera::BrownConrady(960, 540, 700, 700, 479.5, 269.5, {-0.06, 0.015, 0.0002, -0.0001, 0});
}

// Intensity-weighted centroid (background removed) in a window around `guess`.
bool Centroid(const cv::Mat& grey, const Eigen::Vector2d& guess, Eigen::Vector2d* centroid) {
  const int cx = static_cast<int>(std::lround(guess.x())), cy = static_cast<int>(std::lround(guess.y()));
  constexpr int kR = 6;
  if (cx - kR < 0 || cy - kR < 0 || cx + kR >= grey.cols || cy + kR >= grey.rows) return false;
  double sum = 0, sx = 0, sy = 0;
  for (int y = cy - kR; y <= cy + kR; ++y)
    for (int x = cx - kR; x <= cx + kR; ++x) {
      const double w = std::max(0.0, grey.at<uchar>(y, x) - 25.0);
      sum += w, sx += w * x, sy += w * y;
    }
  if (sum <= 0) return false;
  *centroid = Eigen::Vector2d(sx / sum, sy / sum);
  return true;
}

// Every blob seen in a rendered frame sits where the lens model projects its ground
// position, within 0.5 px (asserted 0.25), for a nadir and for a tilted, rolled camera with distortion.
TEST(GroundRenderer, BlobsProjectWhereTheCameraModelSaysWithinHalfAPixel) {
  std::vector<Eigen::Vector2d> centres;
  const GroundTexture texture = BlobTexture(&centres);
  const Camera camera = DistortedCamera();
  const GroundRenderer renderer(texture, camera);
  const Eigen::Matrix3d enu_from_px = texture.EnuFromPixel();
  const Rigid3d poses[] = {
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())),
              Eigen::Vector3d(3, -2, 40)),
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ())),
              Eigen::Vector3d(-5, 4, 35))};
  for (const Rigid3d& world_from_cam : poses) {
    cv::Mat valid, grey;
    cv::cvtColor(renderer.Render(world_from_cam, &valid), grey, cv::COLOR_BGR2GRAY);
    const Rigid3d cam_from_world = world_from_cam.Inverse();
    int checked = 0;
    double worst = 0;
    for (const Eigen::Vector2d& c : centres) {
      const Eigen::Vector3d enu = enu_from_px * Eigen::Vector3d(c.x(), c.y(), 1);
      const Eigen::Vector2d predicted = camera.Project(cam_from_world * Eigen::Vector3d(enu.x(), enu.y(), 0));
      if (!(predicted.x() > 10 && predicted.y() > 10 && predicted.x() < 950 && predicted.y() < 530)) continue;
      Eigen::Vector2d found;
      ASSERT_TRUE(Centroid(grey, predicted, &found)) << predicted.transpose();
      worst = std::max(worst, (found - predicted).norm());
      ++checked;
    }
    EXPECT_GT(checked, 40);
    EXPECT_LT(worst, 0.25) << "worst blob offset, px (measured 0.03 nadir, 0.11 tilted)";
    EXPECT_EQ(cv::countNonZero(valid), 960 * 540);  // all ground, all inside the texture
  }
}

// Mip-mapping: a 1-texel checkerboard seen from far away is grey, not aliased noise.
TEST(GroundRenderer, AntiAliasesFineTexture) {
  GroundTexture t;
  t.gsd_m = 0.02;
  t.image = cv::Mat(4000, 4000, CV_8UC3);
  for (int r = 0; r < 4000; ++r)
    for (int c = 0; c < 4000; ++c) t.image.at<cv::Vec3b>(r, c) = cv::Vec3b::all((r + c) % 2 ? 230 : 20);
  const GroundRenderer renderer(t, Camera::Pinhole(320, 240, 300, 300, 159.5, 119.5));
  const Rigid3d nadir(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())),
                      Eigen::Vector3d(0, 0, 50));  // ~8 texels per pixel
  cv::Mat grey;
  cv::cvtColor(renderer.Render(nadir), grey, cv::COLOR_BGR2GRAY);
  cv::Scalar mean, stddev;
  cv::meanStdDev(grey, mean, stddev);
  EXPECT_NEAR(mean[0], 125, 3);
  EXPECT_LT(stddev[0], 4.0);
}

TEST(GroundRenderer, OutsideTheTextureIsBlackAndInvalid) {
  GroundTexture t;
  t.gsd_m = 0.1;
  t.image = cv::Mat(100, 100, CV_8UC3, cv::Scalar::all(200));  // 10 m x 10 m
  const GroundRenderer renderer(t, Camera::Pinhole(200, 100, 100, 100, 99.5, 49.5));
  const Rigid3d nadir(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())),
                      Eigen::Vector3d(0, 0, 10));  // sees 20 m x 10 m
  cv::Mat valid;
  const cv::Mat view = renderer.Render(nadir, &valid);
  EXPECT_EQ(view.at<cv::Vec3b>(50, 100), cv::Vec3b::all(200));
  EXPECT_EQ(view.at<cv::Vec3b>(50, 5), cv::Vec3b::all(0));
  EXPECT_EQ(valid.at<uchar>(50, 5), 0);
  EXPECT_NEAR(cv::countNonZero(valid), 100 * 100, 300);
  // Looking at the sky: nothing.
  const Rigid3d up(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 10));
  renderer.Render(up, &valid);
  EXPECT_EQ(cv::countNonZero(valid), 0);
}

// An "ID" texture: texel (u, v) is coded in colour so that its position can be read back from
// a rendered pixel to a small fraction of a texel despite mip filtering: two channels hold
// sin and cos of the coordinate at a 24-texel period (filtering keeps the phase), the third a
// coarse ramp that picks the period. `along_u` codes u (columns), else v (rows).
constexpr double kIdPeriod = 24.0;
GroundTexture IdTexture(bool along_u) {
  GroundTexture t;
  t.gsd_m = 0.25;
  t.heading_deg = 23.0;
  t.image = cv::Mat(1200, 1200, CV_8UC3);
  for (int r = 0; r < t.image.rows; ++r)
    for (int c = 0; c < t.image.cols; ++c) {
      const double x = along_u ? c : r, phase = 2 * M_PI * x / kIdPeriod;
      t.image.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<uchar>(255.0 * x / (t.image.cols - 1)),
                                              cv::saturate_cast<uchar>(128 + 100 * std::cos(phase)),
                                              cv::saturate_cast<uchar>(128 + 100 * std::sin(phase)));
    }
  return t;
}

// Decodes a coordinate from an ID pixel; false when mip filtering has washed the code out.
bool DecodeId(const cv::Vec3b& bgr, int size, double* x) {
  const double s = bgr[2] - 128.0, co = bgr[1] - 128.0;
  if (std::hypot(s, co) < 40) return false;
  const double fine = std::fmod(std::atan2(s, co) / (2 * M_PI) * kIdPeriod + kIdPeriod, kIdPeriod);
  const double coarse = bgr[0] / 255.0 * (size - 1);
  *x = fine + kIdPeriod * std::round((coarse - fine) / kIdPeriod);
  return true;
}

// First crossing of a ray with the relief, by brute force (5 cm steps, then bisection), and
// whether the ray crosses the surface again farther on (i.e. something behind is occluded).
bool FirstHit(const HeightField& hf, const Eigen::Vector3d& o, const Eigen::Vector3d& unit, double* t_hit,
              bool* crosses_again) {
  double prev = 0;
  for (double t = 0; t < 800; t += 0.05) {
    const Eigen::Vector3d p = o + t * unit;
    if (p.z() < hf.min_height_m() - 1) return false;
    if (p.z() - hf.HeightAt(p.x(), p.y()) <= 0) {
      double a = prev, b = t;
      for (int i = 0; i < 30; ++i) {
        const double m = 0.5 * (a + b);
        const Eigen::Vector3d q = o + m * unit;
        (q.z() - hf.HeightAt(q.x(), q.y()) > 0 ? a : b) = m;
      }
      *t_hit = b;
      *crosses_again = false;
      bool above = false;
      for (double s = b + 0.05; s < 800; s += 0.25) {
        const Eigen::Vector3d q = o + s * unit;
        if (q.z() < hf.min_height_m() || q.head<2>().cwiseAbs().maxCoeff() > 140) break;
        const bool now_above = q.z() > hf.HeightAt(q.x(), q.y());
        if (above && !now_above) *crosses_again = true;
        above = above || now_above;
      }
      return true;
    }
    prev = t;
  }
  return false;
}

// The test: every pixel where the ground is visible shows the texel of the true
// ground point that projects there (truth texture position -> ENU (x, y, H(x, y)) -> truth
// pose -> lens), within 0.5 px, flat and hilly; and on hills that texel is the nearest
// surface along the pixel's ray (hills occlude what is behind them).
void ExpectIdTexturesProjectWithinHalfAPixel(const HeightField& relief, const Rigid3d& world_from_cam,
                                             int* occluding_pixels) {
  const Camera camera = Camera::BrownConrady(320, 240, 260, 260, 159.5, 119.5, {-0.08, 0.02, 0.0003, -0.0002, 0});
  const GroundTexture tu = IdTexture(true), tv = IdTexture(false);
  const GroundRenderer ru(tu, camera, relief), rv(tv, camera, relief);
  cv::Mat valid_u, valid_v;
  const cv::Mat iu = ru.Render(world_from_cam, &valid_u), iv = rv.Render(world_from_cam, &valid_v);
  ASSERT_EQ(cv::countNonZero(valid_u != valid_v), 0);
  const Eigen::Matrix3d enu_from_px = tu.EnuFromPixel();
  const Rigid3d cam_from_world = world_from_cam.Inverse();
  int visible = 0, checked = 0, far_surface = 0;
  double worst_px = 0, sum_px = 0;
  *occluding_pixels = 0;
  for (int r = 0; r < camera.height(); ++r) {
    for (int c = 0; c < camera.width(); ++c) {
      if (!valid_u.at<uchar>(r, c)) continue;
      ++visible;
      double u = 0, v = 0;
      if (!DecodeId(iu.at<cv::Vec3b>(r, c), tu.image.cols, &u) || !DecodeId(iv.at<cv::Vec3b>(r, c), tv.image.rows, &v))
        continue;
      if (u < 20 || v < 20 || u > tu.image.cols - 21 || v > tu.image.rows - 21) continue;  // border filtering
      const Eigen::Vector3d en = enu_from_px * Eigen::Vector3d(u, v, 1);
      const Eigen::Vector3d truth(en.x(), en.y(), relief.empty() ? 0.0 : relief.HeightAt(en.x(), en.y()));
      const Eigen::Vector2d predicted = camera.Project(cam_from_world * truth);
      const double err = (predicted - Eigen::Vector2d(c, r)).norm();
      worst_px = std::max(worst_px, err), sum_px += err;
      ++checked;
      if (relief.empty() || (r % 2) || (c % 2)) continue;
      // Nearest surface: the shown point is the first crossing of the pixel's ray.
      const Eigen::Vector3d unit = (world_from_cam.rotation * camera.Unproject(Eigen::Vector2d(c, r))).normalized();
      double t_hit = 0;
      bool again = false;
      ASSERT_TRUE(FirstHit(relief, world_from_cam.translation, unit, &t_hit, &again)) << c << "," << r;
      if (again) ++*occluding_pixels;
      // A surface behind the nearest one would be metres farther; the decoded point itself is
      // good to ~0.02 texel (a few cm at grazing incidence).
      if ((world_from_cam.translation + t_hit * unit - truth).norm() > 0.5) ++far_surface;
    }
  }
  EXPECT_GT(visible, camera.width() * camera.height() / 2);
  EXPECT_GT(checked, 0.9 * visible) << "pixels whose code survived the filtering (grazing views wash it out)";
  EXPECT_LT(worst_px, 0.5) << "mean " << sum_px / checked << " px";
  EXPECT_EQ(far_surface, 0) << "pixels that show a surface behind the nearest one";
  std::cout << "ID texture: " << checked << "/" << visible << " pixels checked, mean " << sum_px / checked
            << " px, worst " << worst_px << " px\n";
}

Rigid3d TiltedCamera(double pitch_rad, const Eigen::Vector3d& centre) {
  // Looking north, tilted up from nadir by pitch, slightly rolled.
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(-pitch_rad, Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ())),
                 centre);
}

TEST(GroundRenderer, FlatFramesProjectOntoTruthWithinHalfAPixelAtEveryPixel) {
  int occluding = 0;
  ExpectIdTexturesProjectWithinHalfAPixel(HeightField(), TiltedCamera(0.5, {-10, -40, 45}), &occluding);
}

TEST(GroundRenderer, HillyFramesProjectOntoTruthWithinHalfAPixelAndHillsOcclude) {
  HillsOptions o;
  o.amplitude_m = 22;
  o.wavelength_m = 90;
  o.seed = 4;
  const HeightField hills = MakeProceduralHills(o, {-160, -160}, {160, 160});
  int occluding = 0;
  ExpectIdTexturesProjectWithinHalfAPixel(hills, TiltedCamera(0.0, {5, -8, 60}), &occluding);  // nadir
  ExpectIdTexturesProjectWithinHalfAPixel(hills, TiltedCamera(0.95, {0, 70, 38}), &occluding);  // oblique
  EXPECT_GT(occluding, 50) << "(every 4th pixel) the oblique view must look over hills at hidden ground";
}

// Render time of the simulator's default camera over the default world, flat against the
// default hills (world.relief=hills: ±15 m, 250 m wavelength), single thread. A measurement,
// not a test (no timing assertion): run with --gtest_also_run_disabled_tests.
TEST(GroundRendererTiming, DISABLED_FlatVersusHills) {
  GroundTexture t;
  t.gsd_m = 0.1;
  t.image = cv::Mat(4000, 4000, CV_8UC3);
  cv::randu(t.image, cv::Scalar::all(0), cv::Scalar::all(255));
  const Camera camera = DistortedCamera();  // = config/cameras/sim_960x540.yaml
  HillsOptions o;  // the scenario defaults
  const HeightField hills = MakeProceduralHills(o, {-200, -200}, {200, 200});
  const GroundRenderer flat(t, camera), hilly(t, camera, hills);
  for (const auto& [name, renderer] : {std::pair<const char*, const GroundRenderer*>{"flat", &flat}, {"hills", &hilly}}) {
    const auto t0 = std::chrono::steady_clock::now();
    constexpr int kFrames = 20;
    for (int i = 0; i < kFrames; ++i) {
      renderer->Render(Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI + 0.02 * i, Eigen::Vector3d::UnitX())),
                               Eigen::Vector3d(-40 + 4 * i, 10, 100)));
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::cout << name << ": " << ms / kFrames << " ms per 960x540 frame\n";
  }
}

}  // namespace
}  // namespace orthofuse
