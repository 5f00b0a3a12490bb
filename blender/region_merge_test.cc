// The regional merge (issue 24) on synthetic sessions: tiles of one known world written as
// two or three "flights", each with its own offset (a GPS bias) and exposure gain.
#include "blender/region_merge.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <functional>
#include <map>

#include "blender/geotiff_io.h"
#include "blender/image_shift.h"
#include "blender/tile_writer.h"
#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

constexpr int kLevel = 2;          // 0.2 m/px
constexpr int kEpsg = 32631;
constexpr int kCol0 = 9766;        // world pixel (0, 0) is the top-left corner of this tile column
constexpr int kKeyRow0 = -101564;  // and of this raster tile row (grid row 101563 northwards)

// The world: a colour texture, world px (u, v) at region global px (kCol0·256 + u, kKeyRow0·256 + v).
const cv::Mat& World() {
  static const cv::Mat world = [] {
    std::vector<cv::Mat> ch{testing::SyntheticImage(1536, 1024, 11), testing::SyntheticImage(1536, 1024, 12),
                            testing::SyntheticImage(1536, 1024, 13)};
    cv::Mat bgr;
    cv::merge(ch, bgr);
    return bgr;
  }();
  return world;
}

// A session showing the world inside `area` (world px), its content moved by `offset_px`
// (x east, y south: the pixel at p shows the world at p − offset) and rotated by `rot_deg`
// about the world centre, colours × gain.
std::string WriteSession(const std::string& dir, const cv::Rect& area, cv::Point2d offset_px, double gain,
                         int epsg = kEpsg, double rot_deg = 0) {
  const TileGrid grid;
  TileWriter writer(dir, epsg, grid);
  const int n = grid.tile_px();
  const cv::Mat& world = World();
  const double c = std::cos(rot_deg * M_PI / 180), s = std::sin(rot_deg * M_PI / 180);
  const cv::Point2d centre(world.cols / 2.0, world.rows / 2.0);
  for (int tr = area.y / n; tr <= (area.y + area.height - 1) / n; ++tr) {
    for (int tc = area.x / n; tc <= (area.x + area.width - 1) / n; ++tc) {
      cv::Mat mx(n, n, CV_32F), my(n, n, CV_32F);
      cv::Mat alpha(n, n, CV_8U, cv::Scalar(0));
      for (int y = 0; y < n; ++y) {
        for (int x = 0; x < n; ++x) {
          const double u = tc * n + x, v = tr * n + y;
          const double du = u - offset_px.x - centre.x, dv = v - offset_px.y - centre.y;
          mx.at<float>(y, x) = static_cast<float>(centre.x + c * du - s * dv);
          my.at<float>(y, x) = static_cast<float>(centre.y + s * du + c * dv);
          if (area.contains(cv::Point(static_cast<int>(u), static_cast<int>(v)))) alpha.at<uchar>(y, x) = 255;
        }
      }
      cv::Mat bgr;
      cv::remap(world, bgr, mx, my, cv::INTER_LINEAR, cv::BORDER_REFLECT);
      bgr.convertTo(bgr, CV_8UC3, gain);
      cv::Mat bgra;
      cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
      std::vector<cv::Mat> chans;
      cv::split(bgra, chans);
      chans[3] = alpha;
      cv::merge(chans, bgra);
      bgra.setTo(cv::Scalar::all(0), alpha == 0);
      writer.WriteTile(TileId{kLevel, kCol0 + tc, -(kKeyRow0 + tr) - 1}, bgra);
    }
  }
  writer.UpdateVrt();
  return dir;
}

cv::Mat ReadTile(const std::string& dir, const TileId& t) {
  RasterGrid g;
  return ReadGeoRaster(dir + "/tiles/L" + std::to_string(t.level) + "/" + std::to_string(t.col) + "_" +
                           std::to_string(t.row) + ".tif",
                       &g);
}

// The world under region tile t (BGR), as a perfectly registered flight shows it.
cv::Mat WorldUnder(const TileId& t) {
  const cv::Rect r((t.col - kCol0) * 256, (-t.row - 1 - kKeyRow0) * 256, 256, 256);
  return World()(r & cv::Rect(0, 0, World().cols, World().rows)).clone();
}

struct Flights {
  std::string a, b, c;
};

// A west, B east (overlapping 512 px), C two tiles in the north of the overlap; B 3.6 px east / 2.2 px north of the
// truth with 13 % less exposure, C 1.5 px west.
const Flights& MakeFlights() {
  static const Flights flights = [] {
    Flights f;
    const std::string root = testing::MakeTempDir("region_sessions");
    f.a = WriteSession(root + "/flight_a", cv::Rect(0, 0, 1024, 1024), {0, 0}, 1.0);
    f.b = WriteSession(root + "/flight_b", cv::Rect(512, 0, 1024, 1024), {3.6, -2.2}, 0.87);
    f.c = WriteSession(root + "/flight_c", cv::Rect(512, 0, 512, 256), {-1.5, 0.0}, 1.0);
    return f;
  }();
  return flights;
}

TEST(RegionMerge, ParsesTileRanges) {
  int k = -1, n = -1;
  ParseTileRange("2/5", &k, &n);
  EXPECT_EQ(k, 2);
  EXPECT_EQ(n, 5);
  for (const char* bad : {"5/5", "-1/3", "1/0", "1-3", "a/b", "1/3x", ""}) {
    EXPECT_THROW(ParseTileRange(bad, &k, &n), InputError) << bad;
  }
}

TEST(RegionMerge, SimilarityComposesAndInverts) {
  Similarity2d s = Similarity2d::Identity({500000, 5200000});
  s.a = 1.001 * std::cos(0.01);
  s.b = 1.001 * std::sin(0.01);
  s.tx = 0.7;
  s.ty = -1.2;
  const Eigen::Vector2d p(500123.4, 5199876.5);
  EXPECT_LT((s.ApplyInverse(s.Apply(p)) - p).norm(), 1e-9);
  const Similarity2d t = Similarity2d::Translation({500000, 5200000}, 2, 3);
  EXPECT_LT((t.After(s).Apply(p) - t.Apply(s.Apply(p))).norm(), 1e-9);
  EXPECT_NEAR(s.Scale(), 1.001, 1e-12);
}

TEST(RegionMerge, CoRegistersGainMatchesAndBlendsTwoFlights) {
  const Flights& f = MakeFlights();
  const std::string region = testing::MakeTempDir("region_ab");
  RegionMergeOptions options;
  RegionMerger merger(region, {f.a, f.b}, options);
  const RegionPlan& plan = merger.Plan();
  ASSERT_EQ(plan.sessions.size(), 2u);
  EXPECT_EQ(plan.epsg, kEpsg);
  EXPECT_EQ(plan.level, kLevel);
  EXPECT_EQ(plan.weights, "coverage");
  EXPECT_EQ(plan.sessions[0].registered_to, "reference");
  EXPECT_TRUE(plan.sessions[0].region_from_session.IsIdentity());
  // B is moved back by its offset: 3.6 px west, 2.2 px south.
  const Similarity2d& sb = plan.sessions[1].region_from_session;
  const double g = 0.2;
  EXPECT_NEAR(sb.tx, -3.6 * g, 0.1 * g) << sb.BriefReport();
  EXPECT_NEAR(sb.ty, -2.2 * g, 0.1 * g) << sb.BriefReport();
  EXPECT_EQ(plan.sessions[1].registered_to, "flight_a");
  EXPECT_NEAR(plan.sessions[1].before_px, std::hypot(3.6, 2.2), 0.3);
  EXPECT_LT(plan.sessions[1].after_px, 0.2);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(plan.sessions[1].gain[c], 1 / 0.87, 0.03) << c;
  EXPECT_TRUE(fs::exists(f.b + "/registration.json"));
  EXPECT_TRUE(fs::exists(region + "/region.json"));

  const AgreementReport before = merger.MeasureAgreement(false), after = merger.MeasureAgreement(true);
  EXPECT_NEAR(before.median_px, std::hypot(3.6, 2.2), 0.3) << before.BriefReport();
  EXPECT_LT(after.median_px, 0.2) << after.BriefReport();

  const TileRangeSummary s = merger.MergeRange(0, 1);
  // 6 × 4 tiles, plus the row south of them that B's tiles reach once moved 2.2 px south
  // (and 3.6 px west: 5 tiles).
  EXPECT_GE(s.tiles, 24);
  EXPECT_LE(s.tiles, 29);
  EXPECT_GE(s.written, 24);
  EXPECT_GE(s.blended, 12);  // the columns where both flights meet the window
  EXPECT_LE(s.cache_peak_bytes, (256u << 19) + 512u * 1024);
  // Every merged tile shows the world where it is (B's offset undone: < 0.25 px) with the
  // world's exposure (B's gain undone: mean within 2 %); A alone is copied bit for bit.
  int checked = 0;
  for (const TileId& t : merger.Tiles()) {
    const cv::Mat tile = ReadTile(region, t);
    if (tile.empty()) continue;
    const cv::Mat truth = WorldUnder(t);
    if (truth.size() != cv::Size(256, 256)) continue;
    cv::Mat grey, truth_grey, alpha;
    cv::cvtColor(tile, grey, cv::COLOR_BGRA2GRAY);
    cv::cvtColor(truth, truth_grey, cv::COLOR_BGR2GRAY);
    cv::extractChannel(tile, alpha, 3);
    grey.convertTo(grey, CV_32F);
    truth_grey.convertTo(truth_grey, CV_32F);
    cv::Mat mask = alpha == 255;
    cv::erode(mask, mask, cv::Mat(), cv::Point(-1, -1), 4);
    if (cv::countNonZero(mask) < 200 * 200) continue;
    double response = 0;
    const cv::Point2d d = MaskedPhaseShift(truth_grey, grey, mask, 256, &response);
    EXPECT_LT(std::hypot(d.x, d.y), 0.25) << t.ToString() << " " << d;
    EXPECT_NEAR(cv::mean(grey, mask)[0] / cv::mean(truth_grey, mask)[0], 1.0, 0.02) << t.ToString();
    if (t.col == kCol0) {
      EXPECT_EQ(cv::norm(tile, ReadTile(f.a, t), cv::NORM_INF), 0) << t.ToString();
    }
    ++checked;
  }
  EXPECT_GE(checked, 20);
  bool skipped = true;
  const std::string cog = merger.Finish(&skipped);
  EXPECT_FALSE(skipped);
  EXPECT_TRUE(fs::exists(cog));
  EXPECT_TRUE(fs::exists(region + "/mosaic.vrt"));

  // Idempotent: a second run writes nothing, a second finish is skipped.
  RegionMerger again(region, {f.a, f.b}, options);
  const TileRangeSummary s2 = again.MergeRange(0, 1);
  EXPECT_EQ(s2.written, 0);
  EXPECT_EQ(s2.skipped + s2.empty, s2.tiles);
  again.Finish(&skipped);
  EXPECT_TRUE(skipped);
}

TEST(RegionMerge, TileRangesTogetherAreTheWholeMergeAndFinishWaitsForThem) {
  const Flights& f = MakeFlights();
  const std::string whole = testing::MakeTempDir("region_whole"), split = testing::MakeTempDir("region_split");
  RegionMergeOptions options;
  RegionMerger one(whole, {f.a, f.b}, options);
  one.MergeRange(0, 1);
  int64_t tiles = 0;
  for (int k = 0; k < 3; ++k) {
    // Each range as its own process would: a new merger on the same folder, plan read back.
    RegionMerger part(split, {f.a, f.b}, options);
    if (k == 1) {
      EXPECT_THROW(part.Finish(), InputError);  // ranges 1 and 2 are missing
    }
    tiles += part.MergeRange(k, 3).tiles;
  }
  EXPECT_EQ(tiles, static_cast<int64_t>(one.Tiles().size()));
  for (const TileId& t : one.Tiles()) {
    const cv::Mat a = ReadTile(whole, t), b = ReadTile(split, t);
    ASSERT_EQ(a.size(), b.size()) << t.ToString();
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0) << t.ToString();
  }
  RegionMerger finish(split, {}, options);  // the sessions from region.json
  EXPECT_NO_THROW(finish.Finish());
}

TEST(RegionMerge, AddingAFlightReMergesOnlyTheTilesItTouches) {
  const Flights& f = MakeFlights();
  const std::string region = testing::MakeTempDir("region_add");
  RegionMergeOptions options;
  {
    RegionMerger merger(region, {f.a, f.b}, options);
    merger.MergeRange(0, 1);
  }
  const std::string far_tile = region + "/tiles/L2/" + std::to_string(kCol0) + "_" + std::to_string(-(kKeyRow0 + 3) - 1) + ".tif";
  ASSERT_TRUE(fs::exists(far_tile));
  const auto far_time = fs::last_write_time(far_tile);
  RegionMerger merger(region, {f.c}, options);
  const RegionPlan& plan = merger.Plan();
  ASSERT_EQ(plan.sessions.size(), 3u);
  // A and B keep their corrections; C is registered onto them.
  EXPECT_EQ(plan.sessions[0].registered_to, "reference");
  EXPECT_NE(plan.sessions[2].registered_to.find("flight_a"), std::string::npos);
  EXPECT_NEAR(plan.sessions[2].region_from_session.tx, 1.5 * 0.2, 0.03);
  const TileRangeSummary s = merger.MergeRange(0, 1);
  // C is two tiles of the top row: their neighbours (the apron) at most, far fewer than all.
  EXPECT_GT(s.written, 0);
  EXPECT_LE(s.written, 10);
  EXPECT_EQ(s.written + s.skipped + s.empty, s.tiles);
  EXPECT_EQ(fs::last_write_time(far_tile), far_time);
}

TEST(RegionMerge, RefusesASessionInAnotherUtmZone) {
  const Flights& f = MakeFlights();
  const std::string other = WriteSession(testing::MakeTempDir("zone32") + "/flight_z32", cv::Rect(0, 0, 256, 256),
                                         {0, 0}, 1.0, 32632);
  const std::string region = testing::MakeTempDir("region_zones");
  RegionMerger merger(region, {f.a, other}, RegionMergeOptions());
  try {
    merger.Plan();
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("flight_z32"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("EPSG:32632"), std::string::npos) << e.what();
  }
  EXPECT_THROW(RegionMerger(region, {region + "/nothing"}, RegionMergeOptions()).Plan(), InputError);
}

TEST(RegionMerge, FitsARotationWhenTheOverlapIsWide) {
  const Flights& f = MakeFlights();
  const std::string rotated =
      WriteSession(testing::MakeTempDir("rot") + "/flight_r", cv::Rect(128, 0, 1280, 1024), {1.0, 0.5}, 1.0, kEpsg, 0.15);
  const std::string region = testing::MakeTempDir("region_rot");
  RegionMerger merger(region, {f.a, rotated}, RegionMergeOptions());
  const RegionPlan& plan = merger.Plan();
  const Similarity2d& s = plan.sessions[1].region_from_session;
  EXPECT_NEAR(std::fabs(s.AngleDeg()), 0.15, 0.03) << s.BriefReport();
  EXPECT_LT(plan.sessions[1].after_px, 0.3);
  EXPECT_LT(merger.MeasureAgreement(true).median_px, 0.3);
}

// Three GCPs picked in the reference flight's tiles (ODM gcp_list.txt) pin the region: the
// reference is 2 px east / 1 px south of the truth, B is registered onto it, and both end
// where the truth is.
TEST(RegionMerge, GroundControlPointsPinTheWholeRegion) {
  const Flights& f = MakeFlights();
  const std::string root = testing::MakeTempDir("gcp");
  const cv::Point2d offset(2.0, 1.0);
  const std::string a = WriteSession(root + "/flight_off", cv::Rect(0, 0, 1024, 1024), offset, 1.0);
  const double g = 0.2;
  std::string text = "EPSG:32631\n# geo_x geo_y geo_z im_x im_y image_name gcp_name\n";
  int i = 0;
  for (const cv::Point2d w : {cv::Point2d(200.5, 150.5), cv::Point2d(800.25, 300.5), cv::Point2d(400.5, 900.75)}) {
    const cv::Point2d shown = w + offset;  // where A shows the point, world px (corner convention)
    const int tc = static_cast<int>(shown.x) / 256, tr = static_cast<int>(shown.y) / 256;
    const std::string tile = "flight_off/tiles/L2/" + std::to_string(kCol0 + tc) + "_" +
                             std::to_string(-(kKeyRow0 + tr) - 1) + ".tif";
    char line[512];
    std::snprintf(line, sizeof(line), "%.4f %.4f 400.0 %.4f %.4f %s gcp%d\n", (kCol0 * 256 + w.x) * g,
                  -(kKeyRow0 * 256.0 + w.y) * g, shown.x - tc * 256, shown.y - tr * 256, tile.c_str(), i++);
    text += line;
  }
  const std::string gcp = testing::WriteFile(root + "/gcp_list.txt", text);
  RegionMergeOptions options;
  options.gcp_file = gcp;
  const std::string region = testing::MakeTempDir("region_gcp");
  RegionMerger merger(region, {a, f.b}, options);
  const RegionPlan& plan = merger.Plan();
  EXPECT_EQ(plan.gcp_points, 3);
  EXPECT_LT(plan.gcp_rms_m, 0.01);
  const Similarity2d& sa = plan.sessions[0].region_from_session;
  const Similarity2d& sb = plan.sessions[1].region_from_session;
  EXPECT_NEAR(sa.tx, -offset.x * g, 0.01) << sa.BriefReport();
  EXPECT_NEAR(sa.ty, offset.y * g, 0.01) << sa.BriefReport();
  EXPECT_NEAR(sb.tx, -3.6 * g, 0.02) << sb.BriefReport();
  EXPECT_NEAR(sb.ty, -2.2 * g, 0.02) << sb.BriefReport();
  // A tile of A alone now shows the world where it is.
  const TileId t{kLevel, kCol0, -(kKeyRow0 + 1) - 1};
  const cv::Mat tile = merger.MergeTile(t);
  ASSERT_FALSE(tile.empty());
  cv::Mat grey, truth_grey;
  cv::cvtColor(tile, grey, cv::COLOR_BGRA2GRAY);
  cv::cvtColor(WorldUnder(t), truth_grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(grey, CV_32F);
  truth_grey.convertTo(truth_grey, CV_32F);
  cv::Mat mask(256, 256, CV_8U, cv::Scalar(0));
  mask(cv::Rect(8, 8, 240, 240)).setTo(255);
  double response = 0;
  const cv::Point2d d = MaskedPhaseShift(truth_grey, grey, mask, 256, &response);
  EXPECT_LT(std::hypot(d.x, d.y), 0.1) << d;
  // A broken line is named.
  const std::string bad = testing::WriteFile(root + "/bad_gcp.txt", "EPSG:32631\n1 2 3\n");
  options.gcp_file = bad;
  try {
    RegionMerger(testing::MakeTempDir("region_bad_gcp"), {a}, options).Plan();
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad_gcp.txt:2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace orthofuse
