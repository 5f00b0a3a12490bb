#include "blender/mosaic_session.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <map>
#include <set>

#include "blender/geotiff_io.h"
#include "core/base/input_error.h"
#include "app/sim/ground_view.h"
#include "app/sim/procedural_ground.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

// Three nadir keyframes 30 m above a textured flat ground, 18 m apart eastwards, seen by a
// small pinhole (0.1 m/px at the ground), mosaicked at level 1 (0.1 m) of the tile grid.
class MosaicSessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ProceduralGroundOptions o;
    o.width_px = 1400;
    o.height_px = 900;
    o.gsd_m = 0.1;
    o.seed = 3;
    texture_.image = MakeProceduralGround(o);
    texture_.gsd_m = 0.1;
    renderer_ = std::make_unique<GroundRenderer>(texture_, camera_);
    for (int k = 0; k < 3; ++k) {
      poses_.push_back(Nadir(Eigen::Vector3d(-18.0 + 18.0 * k, 2.0 * k, 30.0)));
      frames_.push_back(renderer_->Render(poses_.back()));
    }
  }

  static Rigid3d Nadir(const Eigen::Vector3d& centre) {
    return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())), centre);
  }

  MosaicSession::Options SessionOptions(bool reblend) const {
    MosaicSession::Options options;
    options.level = 1;
    options.enable_reblend = reblend;
    options.flush_every_keyframes = 0;
    options.gain.enabled = false;  // exposure is identical; keeps "from scratch" order-free
    return options;
  }

  std::unique_ptr<MosaicSession> MakeSession(const std::string& dir, bool reblend,
                                             const HeightGrid& ground = HeightGrid()) const {
    return std::make_unique<MosaicSession>(dir, camera_, enu_, utm_.epsg(), TileGrid(), ground,
                                           SessionOptions(reblend));
  }

  static int MaxDiff(const cv::Mat& a, const cv::Mat& b) {
    cv::Mat d;
    cv::absdiff(a, b, d);
    double m = 0;
    cv::minMaxLoc(d.reshape(1), nullptr, &m);
    return static_cast<int>(m);
  }

  // Largest difference of any tile of either session (the union of their tiles).
  static int MaxMosaicDiff(const MosaicSession& a, const MosaicSession& b) {
    std::vector<TileKey> keys = a.blender().Tiles();
    for (const TileKey& k : b.blender().Tiles()) keys.push_back(k);
    int worst = 0;
    for (const TileKey& k : keys) {
      worst = std::max(worst, MaxDiff(a.blender().CollapseTile(k.col, k.row), b.blender().CollapseTile(k.col, k.row)));
    }
    return worst;
  }

  GroundTexture texture_;
  Camera camera_ = Camera::Pinhole(480, 270, 300, 300, 239.5, 134.5);
  LocalEnu enu_{Geodetic{46.5191, 6.5668, 400.0}};
  UtmProjection utm_ = UtmProjection::ForFirstFix(46.5191, 6.5668);
  std::unique_ptr<GroundRenderer> renderer_;
  std::vector<Rigid3d> poses_;
  std::vector<cv::Mat> frames_;
};

TEST_F(MosaicSessionTest, AddFlushWritesEveryTileOnceWithEvents) {
  const std::string dir = testing::MakeTempDir("session");
  auto session = MakeSession(dir, false);
  std::vector<TileEvent> events;
  session->AddTileListener([&](const TileEvent& e) { events.push_back(e); });
  std::set<TileKey> touched;
  for (int k = 0; k < 3; ++k) {
    const KeyframeReport r = session->AddKeyframe(k, frames_[k], poses_[k]);
    ASSERT_EQ(r.status, KeyframeReport::Status::kBlended) << r.reason;
    touched.insert(r.tiles.begin(), r.tiles.end());
  }
  EXPECT_TRUE(events.empty()) << "nothing is written before the flush";
  EXPECT_EQ(session->Flush(), static_cast<int64_t>(touched.size()));
  ASSERT_EQ(events.size(), touched.size());
  for (const TileEvent& e : events) {
    EXPECT_EQ(e.kind, TileEvent::Kind::kWritten);
    EXPECT_EQ(e.version, 1);
    EXPECT_TRUE(fs::exists(e.path)) << e.path;
    EXPECT_EQ(e.bgra.type(), CV_8UC4);
  }
  EXPECT_TRUE(fs::exists(dir + "/mosaic.vrt"));
  EXPECT_EQ(session->summary().keyframes_added, 3);
  // `map` mode keeps nothing for re-blend: no cached patch, updates are refused.
  EXPECT_EQ(session->blender().keyframe_stats().peak_resident_bytes, 0u);
  EXPECT_EQ(session->source_stats().peak_resident_bytes, 0u);
  const KeyframeReport u = session->UpdateKeyframe(1, Nadir(Eigen::Vector3d(5, 0, 30)));
  EXPECT_EQ(u.status, KeyframeReport::Status::kUnchanged);
  EXPECT_NE(u.reason.find("enable_reblend"), std::string::npos);
  EXPECT_EQ(session->Flush(), 0);
}

// Issue 4's re-blend: a keyframe blended with a pose 5 m off is corrected; exactly the tiles
// under its old and new footprints are rewritten (events fire), others are untouched, and
// the mosaic equals a fresh session built with the corrected pose.
TEST_F(MosaicSessionTest, CorrectedKeyframeReblendsItsTilesAndEqualsAFreshSession) {
  const std::string dir = testing::MakeTempDir("session");
  auto session = MakeSession(dir, true);
  const Rigid3d wrong = Nadir(poses_[1].translation + Eigen::Vector3d(5.0, 0, 0));
  std::vector<TileKey> wrong_tiles;
  for (int k = 0; k < 3; ++k) {
    const KeyframeReport r = session->AddKeyframe(k, frames_[k], k == 1 ? wrong : poses_[k]);
    ASSERT_EQ(r.status, KeyframeReport::Status::kBlended) << r.reason;
    if (k == 1) wrong_tiles = r.tiles;
  }
  session->Flush();
  std::map<TileId, cv::Mat> before;
  for (const TileKey& k : session->blender().Tiles()) {
    before[session->GridTile(k)] = session->blender().CollapseTile(k.col, k.row).clone();
  }
  std::vector<TileEvent> events;
  session->AddTileListener([&](const TileEvent& e) { events.push_back(e); });

  // Below the threshold (0.2 px): nothing happens.
  const KeyframeReport tiny = session->UpdateKeyframe(1, Nadir(wrong.translation + Eigen::Vector3d(0.02, 0, 0)));
  EXPECT_EQ(tiny.status, KeyframeReport::Status::kUnchanged);
  EXPECT_NEAR(tiny.footprint_shift_px, 0.2, 0.02);
  EXPECT_TRUE(events.empty());

  const KeyframeReport r = session->UpdateKeyframe(1, poses_[1]);
  ASSERT_EQ(r.status, KeyframeReport::Status::kBlended) << r.reason;
  EXPECT_NEAR(r.footprint_shift_px, 50.0, 0.5) << "5 m at 0.1 m/px";
  // Every tile under the old footprint (and the new) was rewritten, each once, as an update.
  std::set<TileKey> expected(r.tiles.begin(), r.tiles.end());
  for (const TileKey& k : wrong_tiles) EXPECT_TRUE(expected.count(k)) << "old footprint tile " << k.col << "," << k.row;
  std::set<TileId> written;
  for (const TileEvent& e : events) {
    EXPECT_EQ(e.kind, TileEvent::Kind::kUpdated) << e.tile.ToString();
    EXPECT_EQ(e.version, 2);
    EXPECT_TRUE(written.insert(e.tile).second) << "written twice: " << e.tile.ToString();
  }
  ASSERT_EQ(written.size(), expected.size());
  for (const TileKey& k : expected) EXPECT_TRUE(written.count(session->GridTile(k)));
  // Content changed where the keyframe moved; tiles it never touched are as before.
  int changed = 0, untouched = 0;
  for (const auto& [id, old_bgra] : before) {
    const cv::Mat now = session->blender().CollapseTile(id.col, -id.row - 1);
    if (written.count(id)) {
      changed += MaxDiff(old_bgra, now) > 20 ? 1 : 0;
    } else {
      ++untouched;
      EXPECT_EQ(MaxDiff(old_bgra, now), 0) << id.ToString();
    }
  }
  EXPECT_GE(changed, static_cast<int>(written.size()) / 2);
  EXPECT_GT(untouched, 0) << "the test needs tiles away from keyframe 1";
  // What is on disk is what the event carried.
  RasterGrid raster;
  const cv::Mat on_disk = ReadGeoRaster(events.front().path, &raster);
  EXPECT_EQ(MaxDiff(on_disk, events.front().bgra), 0);

  // Equal to a session that had the right pose from the start.
  auto fresh = MakeSession(testing::MakeTempDir("session"), true);
  for (int k = 0; k < 3; ++k) ASSERT_EQ(fresh->AddKeyframe(k, frames_[k], poses_[k]).status, KeyframeReport::Status::kBlended);
  EXPECT_EQ(session->blender().Tiles().size(), fresh->blender().Tiles().size());
  const int diff = MaxMosaicDiff(*session, *fresh);
  std::printf("re-blended vs fresh session: max difference %d; %d of %zu rewritten tiles changed\n", diff, changed,
              written.size());
  EXPECT_LE(diff, 1) << "grey levels";
  // ... and the comparison can fail: the uncorrected mosaic is far from the fresh one.
  auto uncorrected = MakeSession(testing::MakeTempDir("session"), true);
  for (int k = 0; k < 3; ++k) uncorrected->AddKeyframe(k, frames_[k], k == 1 ? wrong : poses_[k]);
  EXPECT_GT(MaxMosaicDiff(*uncorrected, *fresh), 50);
  EXPECT_EQ(session->summary().updates_reblended, 1);
  EXPECT_EQ(session->summary().updates_skipped, 1);
}

// The same re-blend under a 1 MiB budget: source images and patches spill (compactly) and
// come back exactly.
TEST_F(MosaicSessionTest, ReblendFromSpilledKeyframesEqualsAFreshSession) {
  const std::string dir = testing::MakeTempDir("session");
  MosaicSession::Options options = SessionOptions(true);
  options.memory_budget_mb = 1;
  MosaicSession tiny(dir, camera_, enu_, utm_.epsg(), TileGrid(), HeightGrid(), options);
  auto roomy = MakeSession(testing::MakeTempDir("session"), true);  // same steps, nothing spilled
  for (int k = 0; k < 3; ++k) {
    const Rigid3d pose = k == 1 ? Nadir(poses_[1].translation + Eigen::Vector3d(0, 5, 0)) : poses_[k];
    tiny.AddKeyframe(k, frames_[k], pose);
    roomy->AddKeyframe(k, frames_[k], pose);
  }
  EXPECT_GE(tiny.source_stats().spilled, 2);
  EXPECT_GE(tiny.blender().keyframe_stats().spilled, 1);
  ASSERT_EQ(tiny.UpdateKeyframe(1, poses_[1]).status, KeyframeReport::Status::kBlended);
  ASSERT_EQ(roomy->UpdateKeyframe(1, poses_[1]).status, KeyframeReport::Status::kBlended);
  EXPECT_EQ(MaxMosaicDiff(tiny, *roomy), 0) << "spill and restore are bit-exact";
  EXPECT_GE(tiny.source_stats().restored, 1);
  EXPECT_GE(tiny.blender().keyframe_stats().restored, 1);
  auto fresh = MakeSession(testing::MakeTempDir("session"), true);
  for (int k = 0; k < 3; ++k) fresh->AddKeyframe(k, frames_[k], poses_[k]);
  // Removal leaves float rounding where the old footprint's weight was large and the new one
  // is tiny (the fringe of the north shift): a few grey levels at most.
  EXPECT_LE(MaxMosaicDiff(tiny, *fresh), 3);
  EXPECT_GT(tiny.blender().keyframe_stats().bytes_written, 0);
  std::printf("spilled patches: %.0f bytes per keyframe file (raw would be ~%zu)\n",
              static_cast<double>(tiny.blender().keyframe_stats().bytes_written) / tiny.blender().keyframe_stats().spilled,
              fresh->blender().keyframe_stats().peak_resident_bytes / 3);
}

// A new ground model re-blends the keyframes whose footprint it moves, and only those.
TEST_F(MosaicSessionTest, GroundChangeReblendsOnlyTheKeyframesItMoves) {
  auto session = MakeSession(testing::MakeTempDir("session"), true);
  for (int k = 0; k < 3; ++k) session->AddKeyframe(k, frames_[k], poses_[k]);
  session->Flush();
  // A grid whose only cells are far from every footprint (500 m east): nothing moves.
  HeightGrid far_away;
  far_away.SetCellHeights({{100, 0, 8.0}, {101, 0, 8.0}});
  EXPECT_EQ(session->SetGroundModel(far_away), 0);
  // A 4 m terrace under the east keyframe's far edge (x 20..35 m): it moves (4 m at
  // ~14 m off-nadir from 30 m: ~2 m, 20 px); the west keyframe (x < -4 m) does not.
  HeightGrid terrace;
  std::vector<HeightGrid::CellValue> cells;
  for (int i = 4; i < 7; ++i) {
    for (int j = -3; j < 3; ++j) cells.push_back({i, j, 4.0});
  }
  terrace.SetCellHeights(cells);
  const int n = session->SetGroundModel(terrace);
  EXPECT_GE(n, 1);
  EXPECT_LE(n, 2);
  EXPECT_EQ(session->summary().updates_reblended, n);
}

TEST_F(MosaicSessionTest, GroundChangesAreMeasuredFromWhereAKeyframeWasBlended) {
  auto session = MakeSession(testing::MakeTempDir("session"), true);
  for (int k = 0; k < 3; ++k) session->AddKeyframe(k, frames_[k], poses_[k]);
  session->Flush();
  auto terrace = [](double height_m) {
    HeightGrid grid;
    std::vector<HeightGrid::CellValue> cells;
    for (int i = 4; i < 7; ++i) {
      for (int j = -3; j < 3; ++j) cells.push_back({i, j, height_m});
    }
    grid.SetCellHeights(cells);
    return grid;
  };
  // The terrace taken without re-blending (`run` during a flight): nothing is re-blended
  // now, and a later model equal to it still re-blends what it moved since the blend.
  EXPECT_EQ(session->SetGroundModel(terrace(4.0), {}, /*reblend=*/false), 0);
  EXPECT_EQ(session->summary().updates_reblended, 0);
  const int n = session->SetGroundModel(terrace(4.0));
  EXPECT_GE(n, 1);
  EXPECT_LE(n, 2);
  // The terrace growing in steps each below the threshold (0.5 px ~ 5 cm of footprint here)
  // adds up: the keyframes it moves are re-blended once the sum passes the threshold.
  auto fresh = MakeSession(testing::MakeTempDir("session"), true);
  for (int k = 0; k < 3; ++k) fresh->AddKeyframe(k, frames_[k], poses_[k]);
  int total = 0;
  for (double h = 0.02; h <= 0.4; h += 0.02) total += fresh->SetGroundModel(terrace(h));
  EXPECT_GE(total, 1);
  // UpdateKeyframe measures the pose's move alone: the same pose after a ground change
  // taken without re-blending is no move; the next SetGroundModel re-blends it.
  auto same = MakeSession(testing::MakeTempDir("session"), true);
  same->AddKeyframe(2, frames_[2], poses_[2]);
  same->SetGroundModel(terrace(4.0), {}, /*reblend=*/false);
  EXPECT_EQ(same->UpdateKeyframe(2, poses_[2]).status, KeyframeReport::Status::kUnchanged);
  EXPECT_EQ(same->SetGroundModel(terrace(4.0)), 1);
}

TEST_F(MosaicSessionTest, BadInputIsReportedNotCrashed) {
  auto session = MakeSession(testing::MakeTempDir("session"), true);
  EXPECT_EQ(session->AddKeyframe(0, cv::Mat(), poses_[0]).status, KeyframeReport::Status::kRejected);
  EXPECT_EQ(session->AddKeyframe(0, cv::Mat(10, 10, CV_8UC3), poses_[0]).reason, "image size differs from the camera's");
  const Rigid3d below = Nadir(Eigen::Vector3d(0, 0, -5));
  EXPECT_EQ(session->AddKeyframe(1, frames_[0], below).reason, "camera is not above the ground plane");
  EXPECT_EQ(session->summary().keyframes_rejected, 3);
  ASSERT_EQ(session->AddKeyframe(2, frames_[0], poses_[0]).status, KeyframeReport::Status::kBlended);
  EXPECT_EQ(session->AddKeyframe(2, frames_[0], poses_[0]).status, KeyframeReport::Status::kUnknownId);
  EXPECT_EQ(session->UpdateKeyframe(9, poses_[0]).status, KeyframeReport::Status::kUnknownId);
  // An update whose pose is rejected takes the keyframe out of the mosaic.
  const KeyframeReport gone = session->UpdateKeyframe(2, below);
  EXPECT_EQ(gone.status, KeyframeReport::Status::kRejected);
  EXPECT_EQ(session->num_tiles(), 0u);
  MosaicSession::Options bad;
  bad.reblend_threshold_px = -1;
  EXPECT_THROW(MosaicSession(testing::MakeTempDir("session"), camera_, enu_, 32632, TileGrid(), HeightGrid(), bad),
               InputError);
  EXPECT_THROW(MosaicSession(testing::MakeTempDir("session"), camera_, enu_, 4326, TileGrid(), HeightGrid(),
                             MosaicSession::Options()),
               InputError);
}

}  // namespace
}  // namespace orthofuse
