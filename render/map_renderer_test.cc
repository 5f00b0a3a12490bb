// The map renderer off screen (OSMesa: no display needed, runs in CI): fidelity against a
// GDAL resample of the session's mosaic.vrt, levels of detail, the time-lapse mask and the
// window mode's placeholders.
#include "render/map_renderer.h"

#include <gdal.h>
#include <cpl_string.h>
#include <gdal_utils.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <chrono>
#include <thread>

#include "render/gl_context.h"
#include "render/map_scene.h"
#include "render/offline_render.h"
#include "render/test_session.h"

namespace orthofuse {
namespace {

using testing::MakeTempDir;
using testing::MakeTestSession;
using testing::TestSession;

// gdalwarp of the VRT onto the box at w × h (EPSG unchanged), as premultiplied BGRA.
cv::Mat GdalResample(const std::string& vrt, const TileBoundsM& box, int w, int h, const char* resampling) {
  GDALAllRegister();
  GDALDatasetH src = GDALOpen(vrt.c_str(), GA_ReadOnly);
  EXPECT_NE(src, nullptr) << vrt;
  const std::vector<std::string> args = {"-of", "MEM", "-te", std::to_string(box.x_min_m), std::to_string(box.y_min_m),
                                         std::to_string(box.x_max_m), std::to_string(box.y_max_m), "-ts",
                                         std::to_string(w), std::to_string(h), "-r", resampling};
  char** argv = nullptr;
  for (const std::string& a : args) argv = CSLAddString(argv, a.c_str());
  GDALWarpAppOptions* options = GDALWarpAppOptionsNew(argv, nullptr);
  int error = 0;
  GDALDatasetH dst = GDALWarp("", nullptr, 1, &src, options, &error);
  GDALWarpAppOptionsFree(options);
  CSLDestroy(argv);
  EXPECT_NE(dst, nullptr);
  std::vector<cv::Mat> bands;
  for (int b : {3, 2, 1, 4}) {
    cv::Mat band(h, w, CV_8U);
    EXPECT_EQ(GDALRasterIO(GDALGetRasterBand(dst, b), GF_Read, 0, 0, w, h, band.data, w, h, GDT_Byte, 0, 0), CE_None);
    bands.push_back(band);
  }
  GDALClose(dst);
  GDALClose(src);
  for (int c = 0; c < 3; ++c) cv::multiply(bands[c], bands[3], bands[c], 1.0 / 255.0);
  cv::Mat out;
  cv::merge(bands, out);
  return out;
}

OfflineRenderOptions PlainOptions() {
  OfflineRenderOptions o;
  o.overlays = OverlayFlags::None();
  o.renderer.background_bgra = cv::Scalar::all(0);
  return o;
}

class MapRendererTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("map_renderer");
    // 5 × 4 tiles at level 1 (0.1 m): 128 m × 102.4 m near 500 km E, 5150 km N (UTM 32N).
    session_ = MakeTestSession(dir_, 1, {1, 19531, 201171}, 5, 4);
    data_ = LoadSession(dir_, false);
    scene_ = std::make_unique<MapScene>(data_);
  }
  std::string dir_;
  TestSession session_;
  SessionData data_;
  std::unique_ptr<MapScene> scene_;
};

TEST_F(MapRendererTest, SessionIsReadBack) {
  EXPECT_EQ(data_.level, 1);
  EXPECT_EQ(data_.epsg, 32632);
  EXPECT_EQ(data_.tiles.size(), 20u);
  EXPECT_NEAR(data_.bounds.x_min_m, session_.bounds.x_min_m, 1e-9);
  EXPECT_NEAR(data_.bounds.y_max_m, session_.bounds.y_max_m, 1e-9);
}

// At the mosaic's own resolution, on its pixel grid, across tile seams.
TEST_F(MapRendererTest, MatchesGdalAtTheMosaicResolution) {
  OfflineRenderOptions o = PlainOptions();
  const double gsd = 0.1;
  o.bbox = TileBoundsM{session_.bounds.x_min_m + 37 * gsd, session_.bounds.y_min_m + 61 * gsd,
                       session_.bounds.x_min_m + (37 + 700) * gsd, session_.bounds.y_min_m + (61 + 500) * gsd};
  RenderStats stats;
  const cv::Mat render = RenderMapImage(scene_.get(), o, &stats);
  ASSERT_EQ(render.cols, 700);
  ASSERT_EQ(render.rows, 500);
  EXPECT_EQ(stats.level, 1);
  EXPECT_EQ(stats.tiles_exact, 9);  // the box spans tile columns 0-2 and rows 0-2
  const cv::Mat ref = GdalResample(dir_ + "/mosaic.vrt", *o.bbox, 700, 500, "bilinear");
  const double psnr = cv::PSNR(render, ref);
  EXPECT_GE(psnr, 40.0);
  // The same pixels as the source image (the tiles were cut from it).
  const cv::Mat src = session_.mosaic(cv::Rect(37, session_.mosaic.rows - 61 - 500, 700, 500));
  EXPECT_GE(cv::PSNR(render, src), 40.0);
  RecordProperty("psnr_db", std::to_string(psnr));
}

// Zoomed in (0.6 × the mosaic's GSD) at a fractional offset: bilinear on both sides.
TEST_F(MapRendererTest, MatchesGdalZoomedInOffGrid) {
  OfflineRenderOptions o = PlainOptions();
  const double m_per_px = 0.06;
  const double x0 = session_.bounds.x_min_m + 23.437, y0 = session_.bounds.y_min_m + 17.291;
  o.bbox = TileBoundsM{x0, y0, x0 + 640 * m_per_px, y0 + 480 * m_per_px};
  o.width_px = 640, o.height_px = 480;
  const cv::Mat render = RenderMapImage(scene_.get(), o);
  ASSERT_EQ(render.size(), cv::Size(640, 480));
  const cv::Mat ref = GdalResample(dir_ + "/mosaic.vrt", *o.bbox, 640, 480, "bilinear");
  EXPECT_GE(cv::PSNR(render, ref), 40.0);
}

// The whole session at a quarter of its resolution: drawn from level 3, the 4 × 4 average.
TEST_F(MapRendererTest, CoarseLevelsAreTheAverageOfTheMosaic) {
  OfflineRenderOptions o = PlainOptions();
  o.bbox = session_.bounds;
  o.width_px = 5 * 64, o.height_px = 4 * 64;
  RenderStats stats;
  const cv::Mat render = RenderMapImage(scene_.get(), o, &stats);
  EXPECT_EQ(stats.level, 3);
  const cv::Mat ref = GdalResample(dir_ + "/mosaic.vrt", session_.bounds, o.width_px, o.height_px, "average");
  cv::Mat area;
  cv::resize(session_.mosaic, area, render.size(), 0, 0, cv::INTER_AREA);
  EXPECT_GE(cv::PSNR(render, area), 40.0);  // the 4 x 4 box average of the source
  // GDAL's "average" weighs colours by alpha but gives partly covered pixels another
  // alpha than the box average: compare the pixels fully covered in both.
  std::vector<cv::Mat> rc, gc;
  cv::split(render, rc);
  cv::split(ref, gc);
  const cv::Mat full = (rc[3] == 255) & (gc[3] == 255);
  EXPECT_GT(cv::countNonZero(full), 0.8 * full.total());
  cv::Mat r_full = cv::Mat::zeros(render.size(), render.type()), g_full = r_full.clone();
  render.copyTo(r_full, full);
  ref.copyTo(g_full, full);
  EXPECT_GE(cv::PSNR(r_full, g_full), 40.0);
}

// A mask (the time-lapse) leaves the mosaic outside the union of its rings undrawn.
TEST_F(MapRendererTest, MaskShowsOnlyTheUnionOfTheRings) {
  auto ctx = MakeOffscreenContext(320, 256);
  MapRenderer::Options ro;
  ro.background_bgra = cv::Scalar::all(0);
  ro.texture_layers = 64;
  MapRenderer renderer(ctx->gl(), &scene_->source(), ro);
  const MapView view = MapView::Box(session_.bounds, 320, 256);
  const TileBoundsM& b = session_.bounds;
  const double xm = 0.5 * (b.x_min_m + b.x_max_m);
  const std::vector<std::vector<Eigen::Vector2d>> mask = {
      {{b.x_min_m, b.y_min_m}, {xm, b.y_min_m}, {xm, b.y_max_m}, {b.x_min_m, b.y_max_m}}};
  renderer.Draw(view, nullptr, &mask, OverlayGeometry());
  const cv::Mat image = ctx->ReadPixels();
  std::vector<cv::Mat> ch;
  cv::split(image, ch);
  const double left = cv::mean(ch[3](cv::Rect(0, 0, 158, 256)))[0];
  const double right = cv::mean(ch[3](cv::Rect(162, 0, 158, 256)))[0];
  EXPECT_GT(left, 150);   // mostly covered (the test mosaic has holes)
  EXPECT_EQ(right, 0.0);  // nothing east of the mask
}

// Window mode: the first frame asks the loader and draws nothing exact; once the tiles have
// come, a zoomed-in frame shows coarser tiles as placeholders until its own arrive.
TEST_F(MapRendererTest, WindowModeUsesPlaceholdersAndNeverWaits) {
  auto ctx = MakeOffscreenContext(320, 256);
  MapRenderer::Options ro;
  ro.texture_layers = 64;
  MapRenderer renderer(ctx->gl(), &scene_->source(), ro);
  TileLoader loader(&scene_->source());
  const MapView fit = MapView::Box(session_.bounds, 320, 256);
  RenderStats first = renderer.Draw(fit, &loader, nullptr, OverlayGeometry());
  EXPECT_EQ(first.tiles_exact, 0);
  EXPECT_EQ(first.missing, first.tiles_visible);
  RenderStats s;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    s = renderer.Draw(fit, &loader, nullptr, OverlayGeometry());
  } while (s.tiles_exact < s.tiles_visible && std::chrono::steady_clock::now() < deadline);
  EXPECT_EQ(s.tiles_exact, s.tiles_visible);
  MapView zoom = fit;
  zoom.m_per_px = 0.1;  // the mosaic's level
  const RenderStats z = renderer.Draw(zoom, &loader, nullptr, OverlayGeometry());
  EXPECT_EQ(z.level, 1);
  EXPECT_GT(z.placeholders, 0);
  EXPECT_EQ(z.missing, 0);
  EXPECT_EQ(z.tiles_exact + z.placeholders, z.tiles_visible);
}

// A live tile update re-uploads that tile only, and the frame shows the new content.
TEST_F(MapRendererTest, LiveTileUpdateIsUploadedAndDrawn) {
  auto ctx = MakeOffscreenContext(256, 256);
  MapRenderer::Options ro;
  ro.background_bgra = cv::Scalar::all(0);
  ro.texture_layers = 64;
  MapRenderer renderer(ctx->gl(), &scene_->source(), ro);
  const TileId tile{1, 19531 + 2, 201171 + 1};
  const MapView view = MapView::Box(TileGrid().TileBounds(tile), 256, 256);
  RenderStats s = renderer.Draw(view, nullptr, nullptr, OverlayGeometry());
  EXPECT_EQ(s.uploads, 1);
  s = renderer.Draw(view, nullptr, nullptr, OverlayGeometry());
  EXPECT_EQ(s.uploads, 0);  // resident at its version
  scene_->OnTile(tile, cv::Mat(256, 256, CV_8UC4, cv::Scalar(10, 200, 30, 255)));
  EXPECT_TRUE(scene_->Drain());
  s = renderer.Draw(view, nullptr, nullptr, OverlayGeometry());
  EXPECT_EQ(s.uploads, 1);
  const cv::Scalar mean = cv::mean(ctx->ReadPixels());
  EXPECT_NEAR(mean[0], 10, 1);
  EXPECT_NEAR(mean[1], 200, 1);
  EXPECT_NEAR(mean[2], 30, 1);
}

// Share of a BGR frame that is not the background (40, 40, 40), give or take the codec.
double Covered(const cv::Mat& bgr) {
  cv::Mat diff;
  cv::absdiff(bgr, cv::Scalar(40, 40, 40), diff);
  cv::Mat grey;
  cv::cvtColor(diff, grey, cv::COLOR_BGR2GRAY);
  return cv::countNonZero(grey > 12) / static_cast<double>(grey.total());
}

// The time-lapse grows the mosaic keyframe by keyframe (footprints in blend order), then
// holds the finished map; it is an H.264 MP4 OpenCV reads back.
TEST_F(MapRendererTest, TimelapseGrowsTheMosaicFootprintByFootprint) {
  const TileBoundsM& b = session_.bounds;
  std::vector<Eigen::Vector2d> centres;
  for (int i = 0; i < 4; ++i) centres.push_back({b.x_min_m + 16 + 32 * i, 0.5 * (b.y_min_m + b.y_max_m)});
  testing::WriteFootprintsGeoJson(dir_, centres, 16.0);
  testing::WriteKeyframesCsv(dir_, centres);
  MapScene scene(LoadSession(dir_, false));
  TimelapseOptions o;
  o.width_px = 320, o.height_px = 256;
  o.fps = 10, o.duration_s = 0.4, o.hold_s = 0.2;  // one frame per keyframe, two held
  o.overlays = OverlayFlags::None();
  const std::string mp4 = dir_ + "/flight.mp4";
  const TimelapseSummary s = RenderTimelapse(&scene, mp4, o);
  EXPECT_EQ(s.keyframes_per_frame, 1);
  EXPECT_EQ(s.frames, 6) << s.BriefReport();
  EXPECT_TRUE(s.from_footprints);
  cv::VideoCapture video(mp4);
  ASSERT_TRUE(video.isOpened()) << mp4;
  std::vector<double> covered;
  for (cv::Mat frame; video.read(frame);) covered.push_back(Covered(frame));
  ASSERT_EQ(covered.size(), 6u);
  for (size_t i = 1; i < 4; ++i) EXPECT_GT(covered[i], covered[i - 1] + 0.05) << "frame " << i;
  EXPECT_NEAR(covered[4], covered[3], 0.01);  // held
  // The first footprint is 32 m × 32 m of the 128 m × 102.4 m session (7.8 %), partly over
  // the test mosaic's round hole.
  EXPECT_GT(covered[0], 0.02);
  EXPECT_LT(covered[0], 32.0 * 32.0 / (128.0 * 102.4) + 0.005);

  // No encoder: a clear error, not a crash.
  o.ffmpeg = "/nonexistent/ffmpeg";
  EXPECT_THROW(RenderTimelapse(&scene, dir_ + "/none.mp4", o), std::runtime_error);
}

}  // namespace
}  // namespace orthofuse
