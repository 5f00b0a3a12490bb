#include "blender/mosaic_export.h"

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <set>
#include <tuple>

#include "blender/gdal_env.h"
#include "blender/geotiff_io.h"
#include "blender/tile_writer.h"
#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

using WebTile = std::tuple<int, int, int>;  // z, x, y

struct Site {
  int epsg;
  double x_m, y_m;  // the red feature's centre, map metres
};

// A 4 × 3 tile (51.2 m × 38.4 m) session at level 0, fully covered, grey with a 2 m red
// square centred on the site's point. Returns the covered rectangle in map metres.
TileBoundsM MakeSession(const std::string& dir, const Site& s) {
  const TileGrid grid;
  TileWriter writer(dir, s.epsg, grid);
  const TileId o = grid.TileOf(0, s.x_m - 20.0, s.y_m - 15.0);
  for (int dc = 0; dc < 4; ++dc) {
    for (int dr = 0; dr < 3; ++dr) {
      const TileId t{0, o.col + dc, o.row + dr};
      cv::Mat bgra(256, 256, CV_8UC4, cv::Scalar(100, 110, 120, 255));
      for (int r = 0; r < 256; ++r) {
        for (int c = 0; c < 256; ++c) {
          const Eigen::Vector2d p = grid.PointOfPixel(t, c + 0.5, r + 0.5);
          if (std::fabs(p.x() - s.x_m) < 1.0 && std::fabs(p.y() - s.y_m) < 1.0) {
            bgra.at<cv::Vec4b>(r, c) = cv::Vec4b(0, 0, 255, 255);
          }
        }
      }
      writer.WriteTile(t, bgra);
    }
  }
  writer.UpdateVrt();
  const TileBoundsM lo = grid.TileBounds(o), hi = grid.TileBounds(TileId{0, o.col + 3, o.row + 2});
  return TileBoundsM{lo.x_min_m, lo.y_min_m, hi.x_max_m, hi.y_max_m};
}

// The standard slippy-map formulas: tile (x,y) and the pixel inside it at zoom z.
WebTile WebTileOf(const LatLon& ll, int z, cv::Point* px) {
  const double n = std::ldexp(1.0, z);
  const double lat = ll.lat_deg * M_PI / 180.0;
  const double fx = (ll.lon_deg + 180.0) / 360.0 * n;
  const double fy = (1.0 - std::log(std::tan(lat) + 1.0 / std::cos(lat)) / M_PI) / 2.0 * n;
  if (px) *px = cv::Point(static_cast<int>((fx - std::floor(fx)) * 256), static_cast<int>((fy - std::floor(fy)) * 256));
  return {z, static_cast<int>(std::floor(fx)), static_cast<int>(std::floor(fy))};
}

std::set<WebTile> WrittenTiles(const std::string& xyz) {
  std::set<WebTile> tiles;
  for (const auto& f : std::filesystem::recursive_directory_iterator(xyz)) {
    if (f.path().extension() != ".png") continue;
    tiles.insert({std::stoi(f.path().parent_path().parent_path().filename().string()),
                  std::stoi(f.path().parent_path().filename().string()), std::stoi(f.path().stem().string())});
  }
  return tiles;
}

// Web tiles at zooms [z0,z1] meeting a dense sample of the rectangle grown by `margin_m`.
std::set<WebTile> SampledTiles(const MapProjection& map, const TileBoundsM& b, double margin_m, int z0, int z1) {
  std::set<WebTile> tiles;
  for (double x = b.x_min_m - margin_m; x <= b.x_max_m + margin_m; x += 0.5) {
    for (double y = b.y_min_m - margin_m; y <= b.y_max_m + margin_m; y += 0.5) {
      for (int z = z0; z <= z1; ++z) tiles.insert(WebTileOf(map.Reverse(x, y), z, nullptr));
    }
  }
  return tiles;
}

class MosaicExportTest : public ::testing::TestWithParam<Site> {};

TEST_P(MosaicExportTest, CogIsValidWithOverviewsAndSamePixels) {
  const std::string dir = testing::MakeTempDir("mosaic_export");
  MakeSession(dir, GetParam());
  ExportCog(dir, dir + "/mosaic.tif");
  EnsureGdalRegistered();
  GDALDatasetUniquePtr ds(GDALDataset::Open((dir + "/mosaic.tif").c_str(), GDAL_OF_RASTER));
  ASSERT_TRUE(ds);
  EXPECT_STREQ(ds->GetMetadataItem("LAYOUT", "IMAGE_STRUCTURE"), "COG");
  EXPECT_STREQ(ds->GetMetadataItem("COMPRESSION", "IMAGE_STRUCTURE"), "DEFLATE");
  EXPECT_EQ(ds->GetRasterCount(), 4);
  EXPECT_EQ(ds->GetRasterBand(4)->GetColorInterpretation(), GCI_AlphaBand);
  ASSERT_GE(ds->GetRasterBand(1)->GetOverviewCount(), 1);  // 1024 px > one 512 px block
  EXPECT_EQ(ds->GetRasterBand(1)->GetOverview(0)->GetXSize(), 512);
  ds.reset();
  RasterGrid cog, vrt;
  const cv::Mat a = ReadGeoRaster(dir + "/mosaic.tif", &cog);
  const cv::Mat b = ReadGeoRaster(dir + "/mosaic.vrt", &vrt);
  EXPECT_EQ(cog.epsg, GetParam().epsg);
  EXPECT_EQ(cog.width_px, 1024);
  EXPECT_EQ(cog.height_px, 768);
  EXPECT_EQ(cog.x_min_m, vrt.x_min_m);
  EXPECT_EQ(cog.y_max_m, vrt.y_max_m);
  EXPECT_EQ(cog.gsd_m, 0.05);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);  // lossless
  EXPECT_FALSE(std::filesystem::exists(dir + "/mosaic.tif.tmp"));
}

TEST_P(MosaicExportTest, XyzTilesWhereTheFormulasPutThem) {
  const Site s = GetParam();
  const std::string dir = testing::MakeTempDir("mosaic_export");
  const TileBoundsM covered = MakeSession(dir, s);
  const XyzExportSummary summary = ExportXyz(dir, dir + "/xyz", 17, 20);
  const std::set<WebTile> written = WrittenTiles(dir + "/xyz");
  EXPECT_EQ(summary.tiles_written, static_cast<int>(written.size()));
  const auto map = MapProjectionFromEpsg(s.epsg);
  // Every web tile that surely holds covered ground is written; none is written that does
  // not come within 1 m of the coverage.
  const std::set<WebTile> must = SampledTiles(*map, TileBoundsM{covered.x_min_m + 0.5, covered.y_min_m + 0.5,
                                                                covered.x_max_m - 0.5, covered.y_max_m - 0.5}, 0.0, 17, 20);
  const std::set<WebTile> may = SampledTiles(*map, covered, 1.0, 17, 20);
  for (const WebTile& t : must) EXPECT_TRUE(written.count(t)) << std::get<0>(t) << "/" << std::get<1>(t) << "/" << std::get<2>(t);
  for (const WebTile& t : written) EXPECT_TRUE(may.count(t)) << std::get<0>(t) << "/" << std::get<1>(t) << "/" << std::get<2>(t);
  EXPECT_GE(written.size(), 4u);  // at least one tile per zoom
  // The red square lands on the pixel the formulas give, at zooms 18..20 (≤ 0.6 m pixels).
  for (int z = 18; z <= 20; ++z) {
    cv::Point px;
    const auto [tz, tx, ty] = WebTileOf(map->Reverse(s.x_m, s.y_m), z, &px);
    const std::string path = dir + "/xyz/" + std::to_string(tz) + "/" + std::to_string(tx) + "/" + std::to_string(ty) + ".png";
    const cv::Mat png = cv::imread(path, cv::IMREAD_UNCHANGED);
    ASSERT_EQ(png.type(), CV_8UC4) << path;
    const cv::Vec4b red = png.at<cv::Vec4b>(px);
    EXPECT_GT(red[2], 200) << path << " " << px;
    EXPECT_LT(red[1], 60) << path << " " << px;
    EXPECT_EQ(red[3], 255);
    // 6 m east of the feature is grey, in whichever tile that is.
    cv::Point px2;
    const auto [z2, x2, y2] = WebTileOf(map->Reverse(s.x_m + 6.0, s.y_m), z, &px2);
    const cv::Mat png2 = cv::imread(dir + "/xyz/" + std::to_string(z2) + "/" + std::to_string(x2) + "/" + std::to_string(y2) + ".png", cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(png2.empty());
    EXPECT_NEAR(png2.at<cv::Vec4b>(px2)[2], 120, 2);
  }
}

INSTANTIATE_TEST_SUITE_P(BothHemispheres, MosaicExportTest,
                         ::testing::Values(Site{32649, 578123.37, 2996041.91},
                                           Site{32756, 334017.25, 6251904.6}));

TEST(MosaicExport, EmptyWebTilesAreNotWritten) {
  // Two tiles 115.2 m apart: at zoom 20 (~34 m web tiles) the gap holds empty web tiles.
  const std::string dir = testing::MakeTempDir("mosaic_export");
  const TileGrid grid;
  {
    TileWriter writer(dir, 32649, grid);
    const TileId o = grid.TileOf(0, 578123.37, 2996041.91);
    for (const TileId& t : {o, TileId{0, o.col + 10, o.row}}) {
      writer.WriteTile(t, cv::Mat(256, 256, CV_8UC4, cv::Scalar(10, 20, 30, 255)));
    }
    writer.UpdateVrt();
  }
  const XyzExportSummary summary = ExportXyz(dir, dir + "/xyz", 20, 20);
  EXPECT_GE(summary.tiles_empty, 1);
  EXPECT_GE(summary.tiles_written, 2);
  EXPECT_EQ(static_cast<int>(WrittenTiles(dir + "/xyz").size()), summary.tiles_written);
  for (const WebTile& t : WrittenTiles(dir + "/xyz")) {
    const cv::Mat png = cv::imread(dir + "/xyz/20/" + std::to_string(std::get<1>(t)) + "/" +
                                   std::to_string(std::get<2>(t)) + ".png", cv::IMREAD_UNCHANGED);
    ASSERT_EQ(png.type(), CV_8UC4);
    std::vector<cv::Mat> bands;
    cv::split(png, bands);
    EXPECT_GT(cv::countNonZero(bands[3]), 0);
  }
}

TEST(MosaicExport, BadInputNamesThePath) {
  const std::string dir = testing::MakeTempDir("mosaic_export");
  try {
    ExportCog(dir, dir + "/mosaic.tif");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/mosaic.vrt"), std::string::npos) << e.what();
  }
  MakeSession(dir, Site{32649, 578123.37, 2996041.91});
  try {
    ExportCog(dir, dir + "/no/such/folder/mosaic.tif");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/no/such/folder/mosaic.tif"), std::string::npos) << e.what();
  }
  const std::string file = testing::WriteFile(dir + "/file", "x");
  EXPECT_THROW(ExportXyz(dir, file + "/xyz", 18, 18), InputError);
  EXPECT_THROW(ExportXyz(dir, dir + "/xyz", 5, 3), std::invalid_argument);
  EXPECT_THROW(ExportXyz(dir, dir + "/xyz", 18, 18, XyzExportOptions{"JPEG", "bilinear"}), std::invalid_argument);
}

}  // namespace
}  // namespace orthofuse
