#include "blender/geotiff_io.h"

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <vector>

#include "blender/gdal_env.h"
#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

cv::Mat Pattern(int w, int h, int channels) {
  cv::Mat m(h, w, CV_8UC(channels));
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      for (int k = 0; k < channels; ++k) m.ptr<uchar>(r)[c * channels + k] = static_cast<uchar>((r * 7 + c * 3 + k * 50) % 256);
  return m;
}

// The file's geotransform is exactly the grid's, its CRS the EPSG code, PixelIsArea.
void ExpectGeoTiffGeoreference(const std::string& path, int epsg, const RasterGrid& grid) {
  EnsureGdalRegistered();
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER));
  ASSERT_TRUE(ds);
  double gt[6];
  ASSERT_EQ(ds->GetGeoTransform(gt), CE_None);
  EXPECT_EQ(gt[0], grid.x_min_m);
  EXPECT_EQ(gt[1], grid.gsd_m);
  EXPECT_EQ(gt[3], grid.y_max_m);
  EXPECT_EQ(gt[5], -grid.gsd_m);
  EXPECT_EQ(gt[2], 0.0);
  EXPECT_EQ(gt[4], 0.0);
  EXPECT_STREQ(ds->GetMetadataItem("AREA_OR_POINT"), "Area");
  ASSERT_NE(ds->GetSpatialRef(), nullptr);
  EXPECT_EQ(std::atoi(ds->GetSpatialRef()->GetAuthorityCode(nullptr)), epsg);
}

void ExpectGeoTiff(const std::string& path, int epsg, const RasterGrid& grid, int bands) {
  ExpectGeoTiffGeoreference(path, epsg, grid);
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER));
  ASSERT_TRUE(ds);
  EXPECT_EQ(ds->GetRasterCount(), bands);
  EXPECT_EQ(ds->GetRasterBand(1)->GetColorInterpretation(), GCI_RedBand);
  if (bands == 4) {
    EXPECT_EQ(ds->GetRasterBand(4)->GetColorInterpretation(), GCI_AlphaBand);
  }
}

TEST(GeoTiffIo, RoundTripBothHemispheres) {
  const std::string dir = testing::MakeTempDir("geotiff");
  for (const int epsg : {32649, 32756}) {
    RasterGrid grid{epsg, 500000.0, epsg == 32649 ? 2996000.0 : 6250000.0, 0.25, 300, 200};
    const cv::Mat image = Pattern(300, 200, 4);
    const std::string path = dir + "/t" + std::to_string(epsg) + ".tif";
    WriteGeoTiff(path, image, grid);
    ExpectGeoTiff(path, epsg, grid, 4);
    RasterGrid back;
    const cv::Mat read = ReadGeoRaster(path, &back);
    EXPECT_EQ(back.epsg, epsg);
    EXPECT_EQ(back.x_min_m, grid.x_min_m);
    EXPECT_EQ(back.y_max_m, grid.y_max_m);
    EXPECT_EQ(back.gsd_m, grid.gsd_m);
    EXPECT_EQ(cv::norm(read, image, cv::NORM_INF), 0.0);
  }
}

TEST(GeoTiffIo, RgbWithoutAlpha) {
  const std::string path = testing::MakeTempDir("geotiff") + "/rgb.tif";
  RasterGrid grid{32630, 699000.0, 5634000.0, 0.1, 64, 48};
  WriteGeoTiff(path, Pattern(64, 48, 3), grid);
  ExpectGeoTiff(path, 32630, grid, 3);
}

TEST(GeoTiffIo, ErrorsNameTheFile) {
  RasterGrid grid{32630, 0, 0, 0.1, 10, 10};
  try {
    WriteGeoTiff("/nonexistent/dir/x.tif", Pattern(10, 10, 3), grid);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/x.tif"), std::string::npos);
  }
  const std::string plain = testing::WriteFile(testing::MakeTempDir("geotiff") + "/x.txt", "hello");
  EXPECT_THROW(ReadGeoRaster(plain, &grid), InputError);
}

// A CV_32F pattern with nodata (-9999) in the top-left 3x3 corner.
cv::Mat FloatPattern(int w, int h) {
  cv::Mat m(h, w, CV_32F);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) m.at<float>(r, c) = (r < 3 && c < 3) ? -9999.0f : 400.0f + 0.25f * c - 0.125f * r;
  return m;
}

TEST(GeoTiffIo, FloatRoundTripKeepsGeoreferenceAndNodata) {
  const std::string path = testing::MakeTempDir("geotiff") + "/dem.tif";
  const RasterGrid grid{32632, 310000.0, 5155000.0, 2.0, 70, 50};
  const cv::Mat values = FloatPattern(70, 50);
  FloatGeoTiffWriteOptions options;
  options.nodata = -9999.0;
  options.unit = "m";
  options.description = "height above the WGS84 ellipsoid";
  WriteFloatGeoTiff(path, values, grid, options);
  {
    EnsureGdalRegistered();
    GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER));
    ASSERT_TRUE(ds);
    ASSERT_EQ(ds->GetRasterCount(), 1);
    GDALRasterBand* band = ds->GetRasterBand(1);
    EXPECT_EQ(band->GetRasterDataType(), GDT_Float32);
    int has_nodata = 0;
    EXPECT_EQ(band->GetNoDataValue(&has_nodata), -9999.0);
    EXPECT_TRUE(has_nodata);
    EXPECT_STREQ(band->GetUnitType(), "m");
    EXPECT_STREQ(band->GetDescription(), "height above the WGS84 ellipsoid");
    EXPECT_STREQ(ds->GetMetadataItem("COMPRESSION", "IMAGE_STRUCTURE"), "DEFLATE");
    EXPECT_STREQ(ds->GetMetadataItem("PREDICTOR", "IMAGE_STRUCTURE"), "3");
    int block_x = 0, block_y = 0;
    band->GetBlockSize(&block_x, &block_y);
    EXPECT_EQ(block_x, 256);
    EXPECT_EQ(block_y, 256);
  }
  ExpectGeoTiffGeoreference(path, 32632, grid);
  const FloatRaster back = ReadFloatRaster(path);
  EXPECT_EQ(back.grid.epsg, grid.epsg);
  EXPECT_EQ(back.grid.x_min_m, grid.x_min_m);
  EXPECT_EQ(back.grid.y_max_m, grid.y_max_m);
  EXPECT_EQ(back.grid.gsd_m, grid.gsd_m);
  EXPECT_EQ(back.grid.width_px, grid.width_px);
  EXPECT_EQ(back.grid.height_px, grid.height_px);
  EXPECT_EQ(back.geotransform[1], 2.0);
  EXPECT_FALSE(back.crs_wkt.empty());
  ASSERT_EQ(back.values.type(), CV_32F);
  for (int r = 0; r < values.rows; ++r)
    for (int c = 0; c < values.cols; ++c) {
      if (r < 3 && c < 3) {
        EXPECT_TRUE(std::isnan(back.values.at<float>(r, c))) << c << "," << r;
      } else {
        EXPECT_EQ(back.values.at<float>(r, c), values.at<float>(r, c)) << c << "," << r;
      }
    }
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

// A raster GDAL writes without our writer: `bands` Float32 bands, geotransform `gt`, CRS
// `epsg` (none when 0), band 1 with scale 0.5 and offset 100.
std::string WriteRawFloat(const std::string& path, int bands, const double gt[6], int epsg) {
  EnsureGdalRegistered();
  GDALDatasetUniquePtr ds(GetGDALDriverManager()->GetDriverByName("GTiff")->Create(path.c_str(), 8, 6, bands, GDT_Float32, nullptr));
  ds->SetGeoTransform(const_cast<double*>(gt));
  if (epsg != 0) {
    OGRSpatialReference srs;
    srs.importFromEPSG(epsg);
    ds->SetSpatialRef(&srs);
  }
  std::vector<float> data(8 * 6, 10.0f);
  data[0] = -1.0f;
  GDALRasterBand* band = ds->GetRasterBand(1);
  band->SetNoDataValue(-1.0);
  band->SetScale(0.5);
  band->SetOffset(100.0);
  EXPECT_EQ(band->RasterIO(GF_Write, 0, 0, 8, 6, data.data(), 8, 6, GDT_Float32, 0, 0), CE_None);
  return path;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(GeoTiffIo, FloatRasterInAnyCrs) {
  const std::string dir = testing::MakeTempDir("geotiff");
  const double rotated[6] = {6.5, 0.001, 0.0002, 46.5, 0.0002, -0.001};
  const std::string path = WriteRawFloat(dir + "/rotated.tif", 2, rotated, 4326);
  FloatRasterReadOptions any;
  any.north_up = false;
  any.context = "world.dem: ";
  const FloatRaster r = ReadFloatRaster(path, any);
  EXPECT_EQ(r.values.cols, 8);
  EXPECT_EQ(r.values.rows, 6);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(r.geotransform[k], rotated[k]);
  EXPECT_EQ(r.grid.epsg, 4326);
  EXPECT_NE(r.crs_wkt.find("WGS 84"), std::string::npos) << r.crs_wkt;
  EXPECT_TRUE(std::isnan(r.values.at<float>(0, 0)));  // nodata
  EXPECT_EQ(r.values.at<float>(5, 7), 105.0f);        // 10 · 0.5 + 100
  // The north-up reader refuses it, naming the file.
  const std::string two_bands = ErrorOf([&] { ReadFloatRaster(path); });
  EXPECT_NE(two_bands.find(path + ": a DEM needs exactly 1 band, found 2"), std::string::npos) << two_bands;
  const std::string single = WriteRawFloat(dir + "/rotated1.tif", 1, rotated, 4326);
  const std::string not_north_up = ErrorOf([&] { ReadFloatRaster(single); });
  EXPECT_NE(not_north_up.find(single + ": is not a north-up raster with square pixels"), std::string::npos) << not_north_up;
  const double north_up[6] = {500000, 1, 0, 5000000, 0, -1};
  const std::string no_crs = WriteRawFloat(dir + "/nocrs.tif", 1, north_up, 0);
  EXPECT_EQ(ReadFloatRaster(no_crs).grid.epsg, 0);  // north-up: the CRS is optional
  const std::string refused = ErrorOf([&] { ReadFloatRaster(no_crs, any); });
  EXPECT_NE(refused.find(no_crs + ": world.dem: the raster has no CRS"), std::string::npos) << refused;
  const std::string missing = ErrorOf([&] { ReadFloatRaster(dir + "/missing.tif", any); });
  EXPECT_NE(missing.find(dir + "/missing.tif: world.dem: GDAL cannot open it"), std::string::npos) << missing;
}

TEST(GeoTiffIo, FloatWriterRefusesBadInput) {
  const std::string dir = testing::MakeTempDir("geotiff");
  const RasterGrid grid{32632, 0, 0, 1.0, 10, 10};
  EXPECT_THROW(WriteFloatGeoTiff(dir + "/a.tif", Pattern(10, 10, 3), grid), InputError);
  EXPECT_THROW(WriteFloatGeoTiff(dir + "/b.tif", FloatPattern(9, 10), grid), InputError);
  const std::string e = ErrorOf([&] { WriteFloatGeoTiff("/nonexistent/dir/x.tif", FloatPattern(10, 10), grid); });
  EXPECT_NE(e.find("/nonexistent/dir/x.tif"), std::string::npos) << e;
}

}  // namespace
}  // namespace orthofuse
