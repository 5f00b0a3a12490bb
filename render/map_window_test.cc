// The map window (GLFW): under a display only — ctest runs it through xvfb-run when Debian's
// xvfb is installed, and it skips with a message otherwise. The screenshot is taken through
// the renderer (ReadPixels of the window's back buffer) and must show the mosaic, where the
// off-screen renderer draws it for the same view. The view control (drag, wheel, F, R) is
// plain logic and tested without a display.
#include "render/map_window.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdlib>

#include "render/glfw_window.h"
#include "render/offline_render.h"
#include "render/test_session.h"

namespace orthofuse {
namespace {

using testing::MakeTempDir;
using testing::MakeTestSession;

class MapWindowTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("map_window");
    session_ = MakeTestSession(dir_, 1, {1, 19531, 201171}, 5, 4);
    const TileBoundsM& b = session_.bounds;
    testing::WriteKeyframesCsv(dir_, {{b.x_min_m + 10, b.y_min_m + 10}, {b.x_max_m - 20, b.y_max_m - 30}});
    scene_ = std::make_unique<MapScene>(LoadSession(dir_, false));
  }
  std::string dir_;
  testing::TestSession session_;
  std::unique_ptr<MapScene> scene_;
};

TEST_F(MapWindowTest, ScreenshotShowsTheMosaicWhereTheOffscreenRendererDrawsIt) {
  if (std::getenv("DISPLAY") == nullptr) {
    GTEST_SKIP() << "no display: this test runs under xvfb-run (Debian package xvfb), which is absent";
  }
  MapWindowOptions o;
  o.width_px = 640, o.height_px = 480;
  o.overlays = OverlayFlags::None();
  o.frames = 3;
  o.screenshot_path = dir_ + "/window.png";
  const MapWindowSummary s = RunMapWindow(scene_.get(), o);
  ASSERT_EQ(s.screenshot, o.screenshot_path) << s.BriefReport();
  EXPECT_GE(s.settled_frames, 3);
  EXPECT_GE(s.settled_after_s, 0.0);
  const cv::Mat shot = cv::imread(o.screenshot_path, cv::IMREAD_COLOR);
  ASSERT_EQ(shot.size(), cv::Size(640, 480));

  // The same view (the session fitted with a 3 % margin) off screen, same background.
  const MapView view = MapView::Fit(session_.bounds, 640, 480);
  OfflineRenderOptions off;
  off.overlays = OverlayFlags::None();
  off.bbox = TileBoundsM{view.x_min_m(), view.y_min_m(), view.x_max_m(), view.y_max_m()};
  off.width_px = 640, off.height_px = 480;
  cv::Mat expected;
  cv::cvtColor(RenderMapImage(scene_.get(), off), expected, cv::COLOR_BGRA2BGR);
  EXPECT_GE(cv::PSNR(shot, expected), 35.0);
  // ... and that is the mosaic: textured where it is, the background around it.
  cv::Scalar mean, stddev;
  const Eigen::Vector2d nw = view.ToScreen({session_.bounds.x_min_m, session_.bounds.y_max_m});
  const cv::Rect inside(static_cast<int>(nw.x()) + 200, static_cast<int>(nw.y()) + 150, 100, 100);
  cv::meanStdDev(shot(inside), mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 30.0);
  EXPECT_EQ(shot.at<cv::Vec3b>(2, 2), cv::Vec3b(40, 40, 40));  // the margin: background
}

TEST_F(MapWindowTest, DragPansWheelZoomsAboutTheCursorFFollowsRFits) {
  MapViewControl control;
  WindowInput none;
  control.Apply(none, scene_.get(), 640, 480);
  const MapView fit = control.view();
  EXPECT_EQ(control.mode(), MapViewControl::Mode::kFit);
  EXPECT_NEAR(fit.centre_x_m, 0.5 * (session_.bounds.x_min_m + session_.bounds.x_max_m), 1e-9);

  WindowInput drag;
  drag.drag_dx_px = 100, drag.drag_dy_px = -50;  // cursor moved right and up: the map with it
  control.Apply(drag, scene_.get(), 640, 480);
  EXPECT_EQ(control.mode(), MapViewControl::Mode::kFree);
  EXPECT_NEAR(control.view().centre_x_m, fit.centre_x_m - 100 * fit.m_per_px, 1e-9);
  EXPECT_NEAR(control.view().centre_y_m, fit.centre_y_m - 50 * fit.m_per_px, 1e-9);

  WindowInput wheel;
  wheel.scroll = 2, wheel.cursor_x_px = 100, wheel.cursor_y_px = 400;
  const Eigen::Vector2d under = control.view().ToMap({100, 400});
  control.Apply(wheel, scene_.get(), 640, 480);
  EXPECT_NEAR(control.view().m_per_px, fit.m_per_px / (1.25 * 1.25), 1e-12);
  EXPECT_NEAR((control.view().ToMap({100, 400}) - under).norm(), 0, 1e-6);  // stays under the cursor

  WindowInput f;
  f.keys = {'F'};
  control.Apply(f, scene_.get(), 640, 480);
  Eigen::Vector2d drone;
  ASSERT_TRUE(scene_->DronePosition(&drone));
  EXPECT_NEAR(control.view().centre_x_m, drone.x(), 1e-9);
  EXPECT_NEAR(control.view().centre_y_m, drone.y(), 1e-9);

  WindowInput r;
  r.keys = {'R'};
  control.Apply(r, scene_.get(), 800, 600);  // the window was resized meanwhile
  EXPECT_EQ(control.mode(), MapViewControl::Mode::kFit);
  EXPECT_EQ(control.view().width_px, 800);
  EXPECT_NEAR(control.view().m_per_px, MapView::Fit(session_.bounds, 800, 600).m_per_px, 1e-12);
}

}  // namespace
}  // namespace orthofuse
