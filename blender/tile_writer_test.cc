#include "blender/tile_writer.h"

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>

#include <filesystem>

#include "blender/gdal_env.h"
#include "blender/geotiff_io.h"
#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

// A BGRA tile whose pixels encode the tile and the pixel; alpha 0 in the NE 16×16 corner.
cv::Mat Pattern(const TileId& t, int seed = 0) {
  cv::Mat m(256, 256, CV_8UC4);
  for (int r = 0; r < 256; ++r) {
    for (int c = 0; c < 256; ++c) {
      const bool covered = !(r < 16 && c >= 240);
      m.at<cv::Vec4b>(r, c) = cv::Vec4b(static_cast<uchar>(c + t.col * 31 + seed),
                                        static_cast<uchar>(r + t.row * 17),
                                        static_cast<uchar>((r ^ c) + seed), covered ? 255 : 0);
    }
  }
  return m;
}

void ExpectTileGeoTiff(const std::string& path, const RasterGrid& grid) {
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER));
  ASSERT_TRUE(ds) << path;
  EXPECT_EQ(ds->GetRasterCount(), 4);
  EXPECT_EQ(ds->GetRasterXSize(), 256);
  double gt[6];
  ASSERT_EQ(ds->GetGeoTransform(gt), CE_None);
  EXPECT_EQ(gt[0], grid.x_min_m);  // exact, bit for bit
  EXPECT_EQ(gt[3], grid.y_max_m);
  EXPECT_EQ(gt[1], grid.gsd_m);
  EXPECT_EQ(gt[5], -grid.gsd_m);
  EXPECT_STREQ(ds->GetMetadataItem("AREA_OR_POINT"), "Area");
  EXPECT_STREQ(ds->GetMetadataItem("COMPRESSION", "IMAGE_STRUCTURE"), "DEFLATE");
  ASSERT_NE(ds->GetSpatialRef(), nullptr);
  EXPECT_EQ(std::atoi(ds->GetSpatialRef()->GetAuthorityCode(nullptr)), grid.epsg);
  EXPECT_EQ(ds->GetRasterBand(4)->GetColorInterpretation(), GCI_AlphaBand);
}

// Max |a − b| over alpha and over the colour of covered pixels (the VRT reads uncovered
// pixels' colour as 0: only coverage and covered colour are meaningful).
double CoveredDiff(const cv::Mat& a, const cv::Mat& b) {
  double worst = 0;
  for (int r = 0; r < a.rows; ++r) {
    for (int c = 0; c < a.cols; ++c) {
      const cv::Vec4b pa = a.at<cv::Vec4b>(r, c), pb = b.at<cv::Vec4b>(r, c);
      const int channels = pb[3] == 0 ? 1 : 4;
      for (int k = 4 - channels; k < 4; ++k) worst = std::max(worst, std::abs(pa[k] - pb[k]) * 1.0);
    }
  }
  return worst;
}

struct Hemisphere {
  int epsg;
  double x_m, y_m;  // a point of the flight, map metres
};

class TileWriterTest : public ::testing::TestWithParam<Hemisphere> {};

TEST_P(TileWriterTest, TilesAndVrtAgreeWithTheGrid) {
  EnsureGdalRegistered();
  const Hemisphere h = GetParam();
  const std::string dir = testing::MakeTempDir("tile_writer");
  const TileGrid grid;
  TileWriter writer(dir, h.epsg, grid);
  const TileId o = grid.TileOf(0, h.x_m, h.y_m);
  // An L-shape with a hole: (0,0) (1,0) (0,1) and (2,1), relative to o.
  const std::vector<TileId> ids{{0, o.col, o.row}, {0, o.col + 1, o.row},
                                {0, o.col, o.row + 1}, {0, o.col + 2, o.row + 1}};
  for (const TileId& t : ids) writer.WriteTile(t, Pattern(t));
  EXPECT_TRUE(writer.UpdateVrt());
  EXPECT_FALSE(writer.UpdateVrt());  // nothing new

  for (const TileId& t : ids) {
    const std::string path = dir + "/tiles/L0/" + std::to_string(t.col) + "_" +
                             std::to_string(t.row) + ".tif";
    ASSERT_TRUE(std::filesystem::exists(path));
    ExpectTileGeoTiff(path, grid.TileRaster(t, h.epsg));
    RasterGrid back;
    EXPECT_EQ(cv::norm(ReadGeoRaster(path, &back), Pattern(t), cv::NORM_INF), 0.0);
  }
  // The VRT: 3 × 2 tiles, top-left corner at (o.col·S, (o.row+2)·S), the session's CRS.
  RasterGrid vg;
  const cv::Mat mosaic = ReadGeoRaster(dir + "/mosaic.vrt", &vg);
  EXPECT_EQ(vg.epsg, h.epsg);
  EXPECT_EQ(vg.width_px, 3 * 256);
  EXPECT_EQ(vg.height_px, 2 * 256);
  EXPECT_NEAR(vg.x_min_m, o.col * 12.8, 1e-6);
  EXPECT_NEAR(vg.y_max_m, (o.row + 2) * 12.8, 1e-6);
  EXPECT_DOUBLE_EQ(vg.gsd_m, 0.05);
  for (const TileId& t : ids) {
    const cv::Rect r((t.col - o.col) * 256, (o.row + 1 - t.row) * 256, 256, 256);
    EXPECT_EQ(CoveredDiff(mosaic(r), Pattern(t)), 0.0) << t.ToString();
  }
  // The missing tile (1,1) reads as uncovered.
  cv::Mat hole_alpha;
  cv::extractChannel(mosaic(cv::Rect(256, 0, 256, 256)), hole_alpha, 3);
  EXPECT_EQ(cv::countNonZero(hole_alpha), 0);

  // Rewriting a tile shows through the (unchanged) VRT.
  writer.WriteTile(ids[1], Pattern(ids[1], 77));
  EXPECT_FALSE(writer.UpdateVrt());
  const cv::Mat again = ReadGeoRaster(dir + "/mosaic.vrt", &vg);
  EXPECT_EQ(CoveredDiff(again(cv::Rect(256, 256, 256, 256)), Pattern(ids[1], 77)), 0.0);
  EXPECT_FALSE(std::filesystem::exists(dir + "/mosaic.vrt.tmp"));
}

INSTANTIATE_TEST_SUITE_P(BothHemispheres, TileWriterTest,
                         ::testing::Values(Hemisphere{32649, 578123.37, 2996041.91},
                                           Hemisphere{32756, 334017.25, 6251904.6}));

TEST(TileWriter, ResumedSessionKeepsItsTilesInTheVrt) {
  const std::string dir = testing::MakeTempDir("tile_writer");
  const TileGrid grid;
  {
    TileWriter writer(dir, 32649, grid);
    writer.WriteTile(TileId{0, 100, 200}, Pattern(TileId{0, 100, 200}));
    writer.WriteTile(TileId{1, 50, 100}, Pattern(TileId{1, 50, 100}));  // coarser level
    writer.UpdateVrt();
  }
  TileWriter resumed(dir, 32649, grid);
  EXPECT_EQ(resumed.tiles().size(), 2u);
  EXPECT_EQ(resumed.VrtLevel(), 0);
  resumed.WriteTile(TileId{0, 101, 200}, Pattern(TileId{0, 101, 200}));
  EXPECT_TRUE(resumed.UpdateVrt());
  RasterGrid vg;
  ReadGeoRaster(dir + "/mosaic.vrt", &vg);
  EXPECT_EQ(vg.width_px, 512);
  EXPECT_EQ(vg.height_px, 256);
  EXPECT_NEAR(vg.x_min_m, 1280.0, 1e-9);
}

TEST(TileWriter, ChosenVrtLevel) {
  const std::string dir = testing::MakeTempDir("tile_writer");
  TileWriter::Options options;
  options.vrt_level = 1;
  TileWriter writer(dir, 32756, TileGrid(), options);
  writer.WriteTile(TileId{0, 100, 200}, Pattern(TileId{0, 100, 200}));
  writer.WriteTile(TileId{1, 50, 100}, Pattern(TileId{1, 50, 100}));
  writer.UpdateVrt();
  RasterGrid vg;
  ReadGeoRaster(dir + "/mosaic.vrt", &vg);
  EXPECT_DOUBLE_EQ(vg.gsd_m, 0.1);
  EXPECT_NEAR(vg.y_max_m, 101 * 25.6, 1e-9);
}

TEST(TileWriter, BadInputNamesThePath) {
  const std::string dir = testing::MakeTempDir("tile_writer");
  const std::string file = testing::WriteFile(dir + "/not_a_folder", "x");
  try {
    TileWriter writer(file + "/session", 32649, TileGrid());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(file + "/session"), std::string::npos) << e.what();
  }
  TileWriter writer(dir, 32649, TileGrid());
  try {
    writer.WriteTile(TileId{0, 1, 2}, cv::Mat(10, 10, CV_8UC4));
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tiles/L0/1_2.tif"), std::string::npos) << e.what();
  }
  // The level folder becomes unwritable (replaced by a file): the tile write names the file.
  std::filesystem::create_directories(dir + "/tiles");
  testing::WriteFile(dir + "/tiles/L3", "x");
  try {
    writer.WriteTile(TileId{3, 1, 2}, Pattern(TileId{3, 1, 2}));
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tiles/L3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(TileWriter(dir, 12345678, TileGrid()), std::invalid_argument);
}

// Many tiles on two threads: each is the tile WriteTile writes; a tile that cannot be written
// (a folder in its place) is named, and the others are written and known.
TEST(TileWriter, WriteTilesOnTwoThreadsWritesEveryTileItCan) {
  const std::string dir = testing::MakeTempDir("tile_writer");
  TileWriter one(dir + "/one", 32649, TileGrid());
  TileWriter many(dir + "/many", 32649, TileGrid());
  std::vector<std::pair<TileId, cv::Mat>> tiles;
  for (int k = 0; k < 9; ++k) {
    const TileId t{0, 100 + k % 3, 200 + k / 3};
    tiles.push_back({t, Pattern(t, k)});
    one.WriteTile(t, tiles.back().second);
  }
  many.WriteTiles(tiles, 2);
  EXPECT_EQ(many.tiles(), one.tiles());
  for (const auto& [t, bgra] : tiles) {
    RasterGrid a, b;
    const cv::Mat ta = ReadGeoRaster(one.TilePath(t), &a), tb = ReadGeoRaster(many.TilePath(t), &b);
    EXPECT_EQ(cv::norm(ta, tb, cv::NORM_INF), 0.0) << t.ToString();
    EXPECT_EQ(a.x_min_m, b.x_min_m);
    EXPECT_EQ(a.y_max_m, b.y_max_m);
  }
  TileWriter blocked(dir + "/blocked", 32649, TileGrid());
  std::filesystem::create_directories(blocked.TilePath(tiles[4].first));
  testing::WriteFile(blocked.TilePath(tiles[4].first) + "/x", "x");
  try {
    blocked.WriteTiles(tiles, 2);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("L0/101_201.tif"), std::string::npos) << e.what();
  }
  EXPECT_EQ(blocked.tiles().size(), 8u);
  EXPECT_EQ(blocked.tiles().count(tiles[4].first), 0u);
}

}  // namespace
}  // namespace orthofuse
