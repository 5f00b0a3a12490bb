#include "blender/orthorectifier.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "app/eval/raster_eval_metrics.h"
#include "app/sim/ground_view.h"
#include "app/sim/procedural_ground.h"

namespace orthofuse {
namespace {

// A simulated frame of a known ground, rectified with its true pose, reproduces the ground:
// the chain map pixel → WGS84 → ENU plane → lens → frame pixel is exact.
class OrthorectifierTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ProceduralGroundOptions o;
    o.width_px = 2400;
    o.height_px = 2400;
    o.gsd_m = 0.1;
    o.seed = 5;
    texture_.image = MakeProceduralGround(o);
    texture_.gsd_m = 0.1;
    texture_.heading_deg = 8.0;
  }

  // Mean |patch − truth| over the valid pixels, grey levels; truth read `shift_m` east.
  double MeanDifference(const OrthoPatch& patch, double shift_m) const {
    const Eigen::Matrix3d px_from_enu = texture_.EnuFromPixel().inverse();
    double sum = 0;
    int n = 0;
    for (int r = 0; r < patch.bgr.rows; r += 3) {
      for (int c = 0; c < patch.bgr.cols; c += 3) {
        if (!patch.valid.at<uchar>(r, c)) continue;
        const Eigen::Vector2d en = grid_.MapFromPixel(patch.offset_px.x + c, patch.offset_px.y + r);
        LatLon ll;
        if (!utm_.TryReverse(en + Eigen::Vector2d(shift_m, 0), &ll)) continue;
        const Eigen::Vector3d e = enu_.Forward(Geodetic{ll.lat_deg, ll.lon_deg, enu_.origin().alt_m});
        const Eigen::Vector3d t = px_from_enu * Eigen::Vector3d(e.x(), e.y(), 1);
        cv::Mat s;
        cv::getRectSubPix(texture_.image, cv::Size(1, 1), cv::Point2f(static_cast<float>(t.x()), static_cast<float>(t.y())), s);
        const cv::Vec3b a = s.at<cv::Vec3b>(0, 0), b = patch.bgr.at<cv::Vec3b>(r, c);
        for (int k = 0; k < 3; ++k) sum += std::abs(a[k] - b[k]);
        n += 3;
      }
    }
    return n ? sum / n : 1e9;
  }

  GroundTexture texture_;
  LocalEnu enu_{Geodetic{46.5191, 6.5668, 400.0}};
  UtmProjection utm_ = UtmProjection::ForFirstFix(46.5191, 6.5668);
  MapPixelGrid grid_{0.1};
  Camera camera_ = Camera::BrownConrady(960, 540, 700, 700, 479.5, 269.5, {-0.06, 0.015, 0.0002, -0.0001, 0});
};

TEST_F(OrthorectifierTest, TrueFrameReproducesTheGround) {
  const GroundRenderer renderer(texture_, camera_);
  const Rigid3d pose(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
                                        Eigen::AngleAxisd(0.12, Eigen::Vector3d::UnitX()) *
                                        Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())),
                     Eigen::Vector3d(4, -6, 70));
  const cv::Mat frame = renderer.Render(pose);
  const Orthorectifier ortho(camera_, enu_, utm_, grid_, GroundPlane(), OrthoOptions());
  const OrthoPatch patch = ortho.Rectify(frame, pose);
  ASSERT_TRUE(patch.rejected.empty()) << patch.rejected;
  EXPECT_GT(cv::countNonZero(patch.valid), 400000);  // ~96 m x 54 m at 0.1 m, most of it
  const double aligned = MeanDifference(patch, 0.0), off = MeanDifference(patch, 0.3);
  EXPECT_LT(aligned, 3.0) << "grey levels";
  EXPECT_GT(off, 2.0 * aligned) << "aligned " << aligned << " vs 0.3 m off " << off;
  // Geometry of the weights' inputs.
  double min_cos = 1;
  cv::minMaxLoc(patch.cos_incidence, &min_cos, nullptr, nullptr, nullptr, patch.valid);
  EXPECT_GT(min_cos, std::cos(50 * M_PI / 180));
  EXPECT_NEAR(patch.nadir_gsd_m, 0.1, 0.001);  // 70 m / 700 px
}

TEST_F(OrthorectifierTest, RejectsObliqueAndUndergroundViews) {
  const Orthorectifier ortho(camera_, enu_, utm_, grid_, GroundPlane(), OrthoOptions());
  const cv::Mat frame(540, 960, CV_8UC3, cv::Scalar::all(100));
  const Rigid3d horizon(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2 + 0.1, Eigen::Vector3d::UnitX())),
                        Eigen::Vector3d(0, 0, 50));  // looking almost level
  EXPECT_NE(ortho.Rectify(frame, horizon).rejected.find("too oblique"), std::string::npos);
  const Rigid3d below(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())),
                      Eigen::Vector3d(0, 0, -5));
  EXPECT_EQ(ortho.Rectify(frame, below).rejected, "camera is not above the ground plane");
  // A 40-degree tilt is kept, its far edge clipped at the 50-degree cone.
  const Rigid3d tilted(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI - 0.7, Eigen::Vector3d::UnitX())),
                       Eigen::Vector3d(0, 0, 50));
  const OrthoPatch patch = ortho.Rectify(frame, tilted);
  ASSERT_TRUE(patch.rejected.empty()) << patch.rejected;
  EXPECT_LT(patch.bgr.rows * 0.1, 2 * 50 * std::tan(50 * M_PI / 180) + 1);
}

// Relief: a 15 m hill (a 5 m height grid) 20 m east of the nadir point of a camera 80 m up.
// The frame is synthesised from the true surface by marching each pixel's ray (independent of
// the rectifier's intersection); rectified on the true grid, the hill lands where the truth
// ortho has it (< 0.5 px); rectified on the flat plane it is displaced by metres.
class ReliefTest : public OrthorectifierTest {
 protected:
  static double Hill(double x, double y) {
    const double r2 = (x - 20) * (x - 20) + y * y;
    return 15.0 * std::exp(-r2 / (2 * 12.0 * 12.0));
  }

  HeightGrid TrueGrid() const {
    HeightGrid grid;
    std::vector<HeightGrid::CellValue> cells;
    for (int i = -12; i < 16; ++i) {
      for (int j = -14; j < 14; ++j) cells.push_back({i, j, Hill((i + 0.5) * 5, (j + 0.5) * 5)});
    }
    grid.SetCellHeights(cells);
    return grid;
  }

  // Texture pixel coordinates (for cv::remap) of ENU ground points.
  void TextureCoords(double x, double y, float* u, float* v) const {
    const Eigen::Vector3d t = texture_.EnuFromPixel().inverse() * Eigen::Vector3d(x, y, 1);
    *u = static_cast<float>(t.x());
    *v = static_cast<float>(t.y());
  }

  // What the camera sees of the textured surface `grid`: ray marching (0.25 m steps from
  // above the hill top, then bisection) per pixel.
  cv::Mat Render(const Camera& camera, const Rigid3d& pose, const HeightGrid& grid) const {
    cv::Mat mu(camera.height(), camera.width(), CV_32F), mv(mu.size(), CV_32F);
    const Eigen::Vector3d c = pose.translation;
    for (int r = 0; r < camera.height(); ++r) {
      for (int col = 0; col < camera.width(); ++col) {
        const Eigen::Vector3d ray = pose.rotation * camera.Unproject(Eigen::Vector2d(col, r));
        double t0 = (c.z() - 16.0) / -ray.z(), t1 = t0;
        while ((c + t1 * ray).z() > grid.HeightAt((c + t1 * ray).x(), (c + t1 * ray).y())) t0 = t1, t1 += 0.25;
        for (int it = 0; it < 30; ++it) {
          const double m = 0.5 * (t0 + t1);
          const Eigen::Vector3d p = c + m * ray;
          (p.z() > grid.HeightAt(p.x(), p.y()) ? t0 : t1) = m;
        }
        const Eigen::Vector3d p = c + t0 * ray;
        TextureCoords(p.x(), p.y(), &mu.at<float>(r, col), &mv.at<float>(r, col));
      }
    }
    cv::Mat image;
    cv::remap(texture_.image, image, mu, mv, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    return image;
  }

  // Shift (mosaic px) of the patch against the truth ortho in a 240 px window on the hill.
  double HillShift(const OrthoPatch& patch) const {
    Eigen::Vector2d en;
    const Geodetic g = enu_.Reverse(Eigen::Vector3d(20, 0, 0));
    EXPECT_TRUE(utm_.TryForward(LatLon{g.lat_deg, g.lon_deg}, &en));
    const Eigen::Vector2d px = grid_.PixelFromMap(en);
    const cv::Rect window(static_cast<int>(px.x()) - 120 - patch.offset_px.x,
                          static_cast<int>(px.y()) - 120 - patch.offset_px.y, 240, 240);
    EXPECT_EQ(window & cv::Rect(0, 0, patch.bgr.cols, patch.bgr.rows), window) << "the hill is in the patch";
    cv::Mat mu(window.size(), CV_32F), mv(window.size(), CV_32F);
    for (int r = 0; r < window.height; ++r) {
      for (int c = 0; c < window.width; ++c) {
        LatLon ll;
        utm_.TryReverse(grid_.MapFromPixel(patch.offset_px.x + window.x + c, patch.offset_px.y + window.y + r), &ll);
        const Eigen::Vector3d e = enu_.Forward(Geodetic{ll.lat_deg, ll.lon_deg, enu_.origin().alt_m});
        TextureCoords(e.x(), e.y(), &mu.at<float>(r, c), &mv.at<float>(r, c));
      }
    }
    cv::Mat truth, a, b;
    cv::remap(texture_.image, truth, mu, mv, cv::INTER_LINEAR);
    cv::cvtColor(truth, a, cv::COLOR_BGR2GRAY);
    cv::cvtColor(patch.bgr(window), b, cv::COLOR_BGR2GRAY);
    a.convertTo(a, CV_32F);
    b.convertTo(b, CV_32F);
    double response = 0;
    const cv::Point2d d = MaskedPhaseShift(a, b, patch.valid(window), 512, &response);
    return std::hypot(d.x, d.y);
  }
};

TEST_F(ReliefTest, HeightGridRectifiesTheHillInPlace) {
  const Camera camera = Camera::Pinhole(640, 480, 400, 400, 319.5, 239.5);
  const Rigid3d pose(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())), Eigen::Vector3d(0, 0, 80));
  const HeightGrid grid = TrueGrid();
  const cv::Mat frame = Render(camera, pose, grid);
  const OrthoPatch on_grid = Orthorectifier(camera, enu_, utm_, grid_, grid, OrthoOptions()).Rectify(frame, pose);
  const OrthoPatch on_plane = Orthorectifier(camera, enu_, utm_, grid_, GroundPlane(), OrthoOptions()).Rectify(frame, pose);
  ASSERT_TRUE(on_grid.rejected.empty()) << on_grid.rejected;
  ASSERT_TRUE(on_plane.rejected.empty()) << on_plane.rejected;
  const double grid_shift = HillShift(on_grid), plane_shift = HillShift(on_plane);
  std::printf("hill: shift against truth %.2f px on the height grid, %.1f px on the plane\n", grid_shift, plane_shift);
  EXPECT_LT(grid_shift, 0.5);
  EXPECT_GT(plane_shift, 10.0) << "15 m of relief 20 m off-nadir from 80 m: ~3.7 m = 37 px";
  // The weights' incidence is the local surface's: the hill's flank that faces the camera
  // (west of its top) is seen more head-on than the plane there, the far flank less.
  const auto at = [&](const OrthoPatch& p, double x) {
    Eigen::Vector2d en;
    const Geodetic g = enu_.Reverse(Eigen::Vector3d(x, 0, Hill(x, 0)));
    utm_.TryForward(LatLon{g.lat_deg, g.lon_deg}, &en);
    const Eigen::Vector2d px = grid_.PixelFromMap(en);
    return p.cos_incidence.at<float>(static_cast<int>(px.y()) - p.offset_px.y, static_cast<int>(px.x()) - p.offset_px.x);
  };
  std::printf("cos incidence at x = 10 / 30 m: grid %.3f / %.3f, plane %.3f / %.3f\n", at(on_grid, 10), at(on_grid, 30),
              at(on_plane, 10), at(on_plane, 30));
  EXPECT_LT(at(on_grid, 10), at(on_plane, 10) - 0.05);
  EXPECT_LT(at(on_grid, 30), at(on_grid, 10) - 0.05);
}

}  // namespace
}  // namespace orthofuse
