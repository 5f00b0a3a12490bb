// The renderer's two tile caches: TileSource (CPU: files, coarse levels, versions, budget)
// and TileTextureCache (GPU layers, LRU, a frame's layers protected).
#include "render/tile_source.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "render/gl_context.h"
#include "render/test_session.h"
#include "render/tile_texture_cache.h"

namespace orthofuse {
namespace {

using testing::MakeTempDir;
using testing::MakeTestSession;

double MaxDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  double m = 0;
  cv::minMaxLoc(d.reshape(1), nullptr, &m);
  return m;
}

TEST(TileSourceTest, BaseTilesAreTheFilesAndCoarseTilesTheirAverage) {
  const std::string dir = MakeTempDir("tile_source");
  // 4 × 4 tiles at level 0 from tile (8, 12): level 2's tile (2, 3) covers all of them.
  const auto s = MakeTestSession(dir, 0, {0, 8, 12}, 4, 4);
  std::vector<TileId> tiles;
  for (int c = 0; c < 4; ++c) for (int r = 0; r < 4; ++r) tiles.push_back({0, 8 + c, 12 + r});
  TileSource source(dir, 0, tiles, TileGrid(), {});
  // The north-west base tile is the top-left of the image.
  EXPECT_EQ(MaxDiff(source.Get({0, 8, 15}), s.mosaic(cv::Rect(0, 0, 256, 256))), 0);
  cv::Mat expected;
  cv::resize(s.mosaic, expected, cv::Size(256, 256), 0, 0, cv::INTER_AREA);
  const cv::Mat top = source.Get({2, 2, 3});
  ASSERT_FALSE(top.empty());
  EXPECT_LE(MaxDiff(top, expected), 2);  // two 2×2 averages, each rounded, vs one 4×4 average
  EXPECT_TRUE(source.Exists({5, 0, 0}));
  EXPECT_FALSE(source.Exists({0, 7, 12}));
  EXPECT_TRUE(source.Get({0, 7, 12}).empty());
  EXPECT_TRUE(source.Get({1, 3, 6}).empty());  // no data under it (level-0 columns 6, 7)
}

TEST(TileSourceTest, UpdateBumpsTheTileAndItsAncestorsAndRebuildsThem) {
  const std::string dir = MakeTempDir("tile_source_update");
  MakeTestSession(dir, 0, {0, 8, 12}, 2, 2);
  TileSource source(dir, 0, {{0, 8, 12}, {0, 9, 12}, {0, 8, 13}, {0, 9, 13}}, TileGrid(), {});
  const cv::Mat before = source.Get({1, 4, 6}).clone();
  source.Update({0, 9, 13}, cv::Mat(256, 256, CV_8UC4, cv::Scalar(0, 0, 255, 255)));
  EXPECT_EQ(source.Version({0, 9, 13}), 1);
  EXPECT_EQ(source.Version({1, 4, 6}), 1);
  EXPECT_EQ(source.Version({0, 8, 13}), 0);
  int64_t version = -1;
  const cv::Mat after = source.Get({1, 4, 6}, &version);
  EXPECT_EQ(version, 1);
  // North-east quarter is the new red tile; the rest unchanged.
  EXPECT_EQ(cv::mean(after(cv::Rect(128, 0, 128, 128)))[2], 255);
  EXPECT_EQ(MaxDiff(after(cv::Rect(0, 0, 128, 256)), before(cv::Rect(0, 0, 128, 256))), 0);
  // A new tile (live) makes its ancestors exist.
  source.Update({0, 40, 40}, cv::Mat(256, 256, CV_8UC4, cv::Scalar::all(255)));
  EXPECT_TRUE(source.Exists({3, 5, 5}));
}

TEST(TileSourceTest, StaysWithinItsByteBudget) {
  const std::string dir = MakeTempDir("tile_source_budget");
  MakeTestSession(dir, 0, {0, 0, 0}, 4, 2);
  std::vector<TileId> tiles;
  for (int c = 0; c < 4; ++c) for (int r = 0; r < 2; ++r) tiles.push_back({0, c, r});
  TileSource::Options o;
  o.budget_bytes = 3 * 256 * 256 * 4;
  TileSource source(dir, 0, tiles, TileGrid(), o);
  for (const TileId& t : tiles) EXPECT_FALSE(source.Get(t).empty());
  EXPECT_EQ(source.bytes(), o.budget_bytes);
  TileSource::Options bad;
  bad.budget_bytes = 1000;
  EXPECT_THROW(TileSource(dir, 0, tiles, TileGrid(), bad), std::invalid_argument);
}

TEST(TileTextureCacheTest, LeastRecentlyUsedLayerIsReusedButNotOneDrawnThisFrame) {
  auto ctx = MakeOffscreenContext(16, 16);
  TileTextureCache cache(ctx->gl(), 16 * 256 * 256 * 4, 256);
  ASSERT_EQ(cache.capacity(), 16);
  const cv::Mat image(256, 256, CV_8UC4, cv::Scalar(1, 2, 3, 255));
  cache.BeginFrame();
  for (int i = 0; i < 16; ++i) EXPECT_EQ(cache.Upload({0, i, 0}, 0, image), i);
  EXPECT_EQ(cache.Upload({0, 99, 0}, 0, image), -1);  // all 16 are on screen in this frame
  cache.BeginFrame();
  EXPECT_EQ(cache.Find({0, 0, 0}, 0), 0);   // touched: most recent now
  EXPECT_EQ(cache.Find({0, 1, 0}, 7), -1);  // other version
  EXPECT_EQ(cache.Upload({0, 99, 0}, 0, image), 1);  // tile 1 was the least recently used
  EXPECT_EQ(cache.FindAny({0, 1, 0}), -1);
  EXPECT_EQ(cache.Upload({0, 5, 0}, 3, image), 5);  // a new version reuses its own layer
  EXPECT_EQ(cache.Find({0, 5, 0}, 3), 5);
  EXPECT_EQ(cache.uploads(), 18);
  EXPECT_THROW(TileTextureCache(ctx->gl(), 1 << 20, 256), std::runtime_error);
}

}  // namespace
}  // namespace orthofuse
