// SessionWatcher: a session folder growing under a viewer (new and rewritten tiles, the
// track appearing), pushed into the scene without any GL.
#include "render/session_watcher.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "blender/tile_writer.h"
#include "render/test_session.h"

namespace orthofuse {
namespace {

using testing::MakeTempDir;
using testing::MakeTestSession;

constexpr int kLevel = 1;
const TileId kFirst{kLevel, 19531, 201171};

SessionWatcher::Options NoThread() {
  SessionWatcher::Options o;
  o.thread = false;
  o.read_gps = false;
  return o;
}

TEST(SessionWatcherTest, PushesNewAndRewrittenTilesAndTheTrack) {
  const std::string dir = MakeTempDir("session_watcher");
  MakeTestSession(dir, kLevel, kFirst, 2, 2);
  MapScene scene(LoadSession(dir, false));
  SessionWatcher watcher(dir, &scene, NoThread());
  EXPECT_EQ(watcher.Scan().tiles_changed, 0);  // what the scene was loaded from is seen
  TileBoundsM before;
  ASSERT_TRUE(scene.Bounds(&before));

  // The run goes on: one tile east of the mosaic is new, one is blended again.
  TileWriter writer(dir, 32632, TileGrid());
  const TileId fresh{kLevel, kFirst.col + 2, kFirst.row};
  const TileId again{kLevel, kFirst.col, kFirst.row + 1};
  writer.WriteTile(fresh, cv::Mat(256, 256, CV_8UC4, cv::Scalar(0, 0, 255, 255)));
  writer.WriteTile(again, cv::Mat(256, 256, CV_8UC4, cv::Scalar(255, 0, 0, 255)));
  testing::WriteKeyframesCsv(dir, {{500000.0, 5150010.0}, {500020.0, 5150030.0}});
  const SessionWatcher::ScanSummary s = watcher.Scan();
  EXPECT_EQ(s.tiles_changed, 2);
  EXPECT_TRUE(s.files_changed);
  EXPECT_EQ(watcher.Scan().tiles_changed, 0);  // nothing new since

  EXPECT_EQ(scene.source().Version(again), 0);
  EXPECT_TRUE(scene.Drain());
  EXPECT_EQ(scene.source().Version(again), 1);
  EXPECT_EQ(scene.source().Version(fresh), 1);
  EXPECT_EQ(scene.source().Version({kLevel + 1, fresh.col / 2, fresh.row / 2}), 1);  // its parent
  EXPECT_EQ(cv::mean(scene.source().Get(again))[0], 255);  // re-read from the file
  EXPECT_EQ(cv::mean(scene.source().Get(fresh))[2], 255);
  TileBoundsM after;
  ASSERT_TRUE(scene.Bounds(&after));
  EXPECT_NEAR(after.x_max_m - before.x_max_m, TileGrid().TileSizeM(kLevel), 1e-9);
  EXPECT_EQ(scene.content().track.size(), 2u);
  EXPECT_EQ(scene.content().epsg, 32632);
}

// `view` opened on a run's folder before its first tile: everything arrives by the watcher.
TEST(SessionWatcherTest, AnEmptySessionFillsIn) {
  const std::string dir = MakeTempDir("session_watcher_empty");
  MapScene scene(dir, -1, 0);
  SessionWatcher watcher(dir, &scene, NoThread(), /*seen_now=*/false);
  EXPECT_EQ(watcher.Scan().tiles_changed, 0);
  EXPECT_FALSE(scene.Drain());
  TileBoundsM b;
  EXPECT_FALSE(scene.Bounds(&b));
  MakeTestSession(dir, kLevel, kFirst, 3, 2);
  testing::WriteKeyframesCsv(dir, {{500000.0, 5150010.0}});
  EXPECT_EQ(watcher.Scan().tiles_changed, 6);
  EXPECT_TRUE(scene.Drain());
  EXPECT_EQ(scene.source().base_level(), kLevel);
  ASSERT_TRUE(scene.Bounds(&b));
  EXPECT_NEAR(b.x_max_m - b.x_min_m, 3 * TileGrid().TileSizeM(kLevel), 1e-9);
  EXPECT_EQ(scene.content().epsg, 32632);
  EXPECT_EQ(scene.content().track.size(), 1u);
  EXPECT_FALSE(scene.source().Get({kLevel, kFirst.col + 2, kFirst.row + 1}).empty());
}

// A keyframes.csv caught mid-line is retried, never thrown out of the watcher.
TEST(SessionWatcherTest, APartialFileIsRetriedNextScan) {
  const std::string dir = MakeTempDir("session_watcher_partial");
  MakeTestSession(dir, kLevel, kFirst, 1, 1);
  MapScene scene(LoadSession(dir, false));
  SessionWatcher watcher(dir, &scene, NoThread());
  testing::WriteFile(dir + "/keyframes.csv", "time,lat,lon,alt,qw,qx,qy,qz\n0,46.4,9.");
  EXPECT_FALSE(watcher.Scan().files_changed);
  testing::WriteKeyframesCsv(dir, {{500000.0, 5150010.0}, {500020.0, 5150030.0}, {500040.0, 5150050.0}});
  EXPECT_TRUE(watcher.Scan().files_changed);
  scene.Drain();
  EXPECT_EQ(scene.content().track.size(), 3u);
}

// With its own thread: a tile written now is in the scene within a few intervals.
TEST(SessionWatcherTest, ItsThreadPicksUpTilesByItself) {
  const std::string dir = MakeTempDir("session_watcher_thread");
  MakeTestSession(dir, kLevel, kFirst, 1, 1);
  MapScene scene(LoadSession(dir, false));
  SessionWatcher::Options o;
  o.interval_s = 0.02;
  o.read_gps = false;
  SessionWatcher watcher(dir, &scene, o);
  TileWriter(dir, 32632, TileGrid()).WriteTile({kLevel, kFirst.col + 1, kFirst.row},
                                              cv::Mat(256, 256, CV_8UC4, cv::Scalar::all(255)));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!scene.source().Exists({kLevel, kFirst.col + 1, kFirst.row}) && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    scene.Drain();
  }
  EXPECT_TRUE(scene.source().Exists({kLevel, kFirst.col + 1, kFirst.row}));
  EXPECT_GT(watcher.scans(), 0);
  SessionWatcher::Options bad;
  bad.interval_s = 0;
  EXPECT_THROW(SessionWatcher(dir, &scene, bad), std::invalid_argument);
}

}  // namespace
}  // namespace orthofuse
