// Overlays (geometry in screen pixels) and the session files they read.
#include "render/overlay_geometry.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/base/input_error.h"
#include "render/test_session.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using testing::MakeTempDir;

TEST(OverlayTest, NiceStepIsOneTwoOrFiveTimesAPowerOfTen) {
  EXPECT_DOUBLE_EQ(NiceStep(0.7), 1.0);
  EXPECT_DOUBLE_EQ(NiceStep(1.0), 1.0);
  EXPECT_DOUBLE_EQ(NiceStep(1.3), 2.0);
  EXPECT_DOUBLE_EQ(NiceStep(37), 50.0);
  EXPECT_DOUBLE_EQ(NiceStep(501), 1000.0);
  EXPECT_DOUBLE_EQ(NiceStep(0.0021), 0.005);
}

TEST(OverlayTest, FlagsParseAndRejectUnknownWords) {
  const OverlayFlags f = OverlayFlags::Parse("track,grid");
  EXPECT_TRUE(f.track && f.grid);
  EXPECT_FALSE(f.gps || f.status || f.scale_bar);
  EXPECT_FALSE(OverlayFlags::Parse("none").any());
  EXPECT_TRUE(OverlayFlags::Parse("all").status);
  try {
    OverlayFlags::Parse("track,compass");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("compass"), std::string::npos);
  }
}

TEST(OverlayTest, StatusTextHasTheFiguresTheSessionGives) {
  SessionStatus s;
  s.frames = 406, s.frames_lost = 2, s.tracking = "tracking", s.keyframes = 398, s.t_vg_s = 1.50012;
  s.t_vg_sigma_s = 0.0021, s.georef = "published", s.fps = 11.43;
  EXPECT_EQ(StatusText(s), "frames 406 (2 lost) | tracking | keyframes 398 | 11.4 fps | t_vg 1.5001 +/- 0.0021 s | "
                           "georef published");
  EXPECT_EQ(StatusText(SessionStatus()), "");
}

// The scale bar's label is the ground length of its bar (UTM scale factor applied), and the
// grid's labels name the lines they stand by.
TEST(OverlayTest, ScaleBarLengthMatchesItsLabelAndGridLinesTheirCoordinates) {
  MapView v = MapView::Follow({500000.0 + 300000, 5150000.0}, 0.5, 1000, 800);  // 3° east of the meridian
  OverlayContent c;
  c.epsg = 32632;
  OverlayFlags only_scale = OverlayFlags::None();
  only_scale.scale_bar = true;
  const OverlayGeometry g = BuildOverlays(v, c, only_scale, 1.0);
  ASSERT_EQ(g.labels.size(), 1u);
  EXPECT_EQ(g.labels[0].text, "100 m");
  // The bar: the white rectangle 4 px high; its width in map metres / k = 100 ground metres.
  double x_min = 1e9, x_max = -1e9;
  for (size_t i = 6; i < 12; ++i) x_min = std::min<double>(x_min, g.triangles[i].x_px), x_max = std::max<double>(x_max, g.triangles[i].x_px);
  const UtmProjection utm = UtmProjection::FromEpsg(32632);
  double k = 0, gamma = 0;
  ASSERT_TRUE(utm.ScaleAndConvergence(utm.Reverse(v.centre_x_m, v.centre_y_m), &k, &gamma));
  EXPECT_GT(k, 1.0005);
  EXPECT_NEAR((x_max - x_min) * v.m_per_px / k, 100.0, 1e-3);

  OverlayFlags only_grid = OverlayFlags::None();
  only_grid.grid = true;
  const OverlayGeometry grid = BuildOverlays(v, c, only_grid, 1.0);
  int utm_labels = 0;
  for (const TextLabel& l : grid.labels) {
    if (l.text == "800000E") {
      EXPECT_NEAR(l.origin_px.x() - 3, v.ToScreen({800000.0, 0}).x(), 1e-9);
      ++utm_labels;
    }
    if (l.text.find("5150000N") == 0) ++utm_labels;
  }
  EXPECT_EQ(utm_labels, 2);
}

TEST(SessionDataTest, ReadsKeyframesFootprintsStatsAndSync) {
  const std::string dir = MakeTempDir("session_data");
  testing::MakeTestSession(dir, 1, {1, 19531, 201171}, 2, 2);
  const Eigen::Vector2d a(500000.0, 5150010.0), b(500020.0, 5150030.0);
  testing::WriteKeyframesCsv(dir, {a, b});
  testing::WriteFootprintsGeoJson(dir, {b, a}, 8.0);
  // The files as app/pipeline's SessionRecord writes them (stats.json: orthofuse-stats-1).
  testing::WriteFile(dir + "/frames.csv", "index,t_v_s,state,map_id\n0,0.0,tracking,0\n1,0.2,lost,0\n2,0.4,tracking,1\n");
  testing::WriteFile(dir + "/stats.json", R"({"format": "orthofuse-stats-1", "frames": 400,
      "frames_by_state": {"lost": 10, "tracking": 390}, "maps": 2, "keyframes": 60, "keyframes_in_mosaic": 55,
      "georeferenced": true, "t_vg_s": 1.5, "t_vg_sigma_s": null, "frames_per_s": 10.0})");
  // sync.json (the published georeference, rewritten during the run) wins over stats.json.
  testing::WriteFile(dir + "/sync.json", R"({"status": "published", "t_vg_s": 1.25, "t_vg_sigma_s": null})");
  const SessionData s = LoadSession(dir, false);
  ASSERT_EQ(s.keyframes.size(), 2u);
  EXPECT_NEAR((s.keyframes[1].xy_m - b).norm(), 0, 1e-3);
  EXPECT_DOUBLE_EQ(s.keyframes[1].t_s, 1.0);
  ASSERT_EQ(s.footprints.size(), 2u);
  EXPECT_EQ(s.footprints[0].id, 100);
  EXPECT_EQ(s.footprints[0].ring_m.size(), 4u);  // the closing vertex dropped
  EXPECT_NEAR((s.footprints[0].ring_m[0] - (b - Eigen::Vector2d(8, 8))).norm(), 0, 1e-3);
  // Blend order, not file order: `b` was written first with order 0.
  EXPECT_EQ(s.footprints[0].order, 0);
  EXPECT_EQ(s.footprints[1].order, 1);
  EXPECT_EQ(s.status.frames, 400);
  EXPECT_EQ(s.status.frames_lost, 10);
  EXPECT_EQ(s.status.tracking, "tracking");
  EXPECT_EQ(s.status.keyframes, 55);
  EXPECT_DOUBLE_EQ(s.status.fps, 10.0);
  EXPECT_DOUBLE_EQ(s.status.t_vg_s, 1.25);
  EXPECT_TRUE(std::isnan(s.status.t_vg_sigma_s));
  EXPECT_EQ(s.status.georef, "published");
  EXPECT_EQ(StatusText(s.status), "frames 400 (10 lost) | tracking | keyframes 55 | 10.0 fps | t_vg 1.2500 s | "
                                  "georef published");

  // Before sync.json and stats.json exist (a run still going): frames.csv alone.
  fs::remove(dir + "/sync.json");
  fs::remove(dir + "/stats.json");
  const SessionData early = LoadSession(dir, false);
  EXPECT_EQ(early.status.frames, 3);
  EXPECT_EQ(early.status.frames_lost, 1);
  EXPECT_EQ(early.status.keyframes, 2);  // the footprints
  EXPECT_TRUE(std::isnan(early.status.t_vg_s));
  testing::WriteFile(dir + "/frames.csv", "index,t_v_s,state,map_id\n0,0.0\n");
  try {
    LoadSession(dir, false);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("frames.csv:2"), std::string::npos) << e.what();
  }
  fs::remove(dir + "/frames.csv");

  testing::WriteFile(dir + "/keyframes.csv", "time,lat,lon,alt\n0,46.5,x,400\n");
  try {
    LoadSession(dir, false);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("keyframes.csv:2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(LoadSession(MakeTempDir("not_a_session"), false), InputError);
}

}  // namespace
}  // namespace orthofuse
