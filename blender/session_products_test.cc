#include "blender/session_products.h"

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogrsf_frmts.h>

#include <cmath>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "blender/gdal_env.h"
#include "blender/geotiff_io.h"
#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

const Geodetic kOrigin{27.082665, 112.780393, 120.0};

// Hills: ellipsoidal height of the surface at ENU (x, y), metres.
double Surface(double x, double y) {
  return kOrigin.alt_m - 5.0 + 8.0 * std::sin(x / 40.0) * std::cos(y / 55.0) + 0.02 * x;
}

// Points on the surface (ENU z = surface height − origin height), 0.3 m noise, 3 % outliers.
std::vector<Eigen::Vector3d> HillPoints(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-150.0, 150.0);
  std::normal_distribution<double> noise(0.0, 0.3);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    const double x = u(rng), y = u(rng);
    double z = Surface(x, y) - kOrigin.alt_m + noise(rng);
    if (i % 33 == 0) z += 25.0;  // a bad triangulation
    pts.emplace_back(x, y, z);
  }
  pts.emplace_back(std::nan(""), 0.0, 0.0);  // skipped
  return pts;
}

TEST(SessionProducts, DsmMatchesTheSurfaceWithinItsNoise) {
  const std::string dir = testing::MakeTempDir("dsm");
  const LocalEnu enu(kOrigin);
  const int epsg = UtmProjection::ForFirstFix(kOrigin.lat_deg, kOrigin.lon_deg).epsg();
  DsmOptions options;
  options.cell_m = 4.0;
  options.min_points = 3;
  const DsmSummary s = WriteDsm(HillPoints(60000, 7), enu, epsg, options, dir + "/dsm.tif");
  EXPECT_EQ(s.epsg, 32649);
  EXPECT_EQ(s.points_used, 60000);
  EXPECT_NEAR(s.width_px, 300 / 4, 3);
  const FloatRaster r = ReadFloatRaster(dir + "/dsm.tif");
  EXPECT_EQ(r.grid.epsg, 32649);
  EXPECT_DOUBLE_EQ(r.grid.gsd_m, 4.0);
  const UtmProjection utm = UtmProjection::FromEpsg(epsg);
  double sum2 = 0;
  int known = 0, unknown = 0;
  for (int row = 0; row < r.values.rows; ++row) {
    for (int col = 0; col < r.values.cols; ++col) {
      const float z = r.values.at<float>(row, col);
      if (std::isnan(z)) {
        ++unknown;
        continue;
      }
      const LatLon ll = utm.Reverse(r.grid.ColToX(col), r.grid.RowToY(row));
      const Eigen::Vector3d p = enu.Forward(Geodetic{ll.lat_deg, ll.lon_deg, 0.0});
      const double truth = Surface(p.x(), p.y());
      sum2 += (z - truth) * (z - truth);
      ++known;
    }
  }
  ASSERT_GT(known, 4000);
  EXPECT_EQ(known, s.cells_known);
  const double rmse = std::sqrt(sum2 / known);
  EXPECT_LT(rmse, 0.5) << "median of ~10 points per 4 m cell, 0.3 m noise, 3 % outliers";
  EXPECT_GT(unknown, 0) << "the raster's corners outside the rotated (UTM vs ENU) square are nodata";
  // Band metadata: nodata, unit, the resolution in the description.
  GDALDatasetUniquePtr ds(GDALDataset::Open((dir + "/dsm.tif").c_str(), GDAL_OF_RASTER));
  int has_nodata = 0;
  EXPECT_EQ(ds->GetRasterBand(1)->GetNoDataValue(&has_nodata), -9999.0);
  EXPECT_TRUE(has_nodata);
  EXPECT_STREQ(ds->GetRasterBand(1)->GetUnitType(), "m");
  EXPECT_NE(std::string(ds->GetRasterBand(1)->GetDescription()).find("4 m cell"), std::string::npos);
  // The hillshade: as large as the DSM, transparent exactly where it has no value.
  WriteHillshadePng(dir + "/dsm.tif", dir + "/hillshade.png", 2.0);
  const cv::Mat shade = cv::imread(dir + "/hillshade.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(shade.type(), CV_8UC4);
  EXPECT_EQ(shade.cols, r.values.cols);
  cv::Mat alpha;
  cv::extractChannel(shade, alpha, 3);
  EXPECT_EQ(cv::countNonZero(alpha), known);
  // For the report: holes filled (more cells opaque), enlarged to 600 px; the file unchanged.
  WriteHillshadePng(dir + "/dsm.tif", dir + "/hillshade-filled.png", 2.0, 4, 600);
  const cv::Mat filled = cv::imread(dir + "/hillshade-filled.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(filled.type(), CV_8UC4);
  EXPECT_EQ(filled.cols, 600);
  cv::extractChannel(filled, alpha, 3);
  EXPECT_GT(cv::countNonZero(alpha) * static_cast<double>(r.values.cols * r.values.cols) / (600.0 * 600.0), known);
  EXPECT_EQ(cv::countNonZero(ReadFloatRaster(dir + "/dsm.tif").values == r.values), r.values.rows * r.values.cols - unknown)
      << "dsm.tif itself is not filled";
}

TEST(SessionProducts, DsmRejectsNoPointsAndBadOptions) {
  const std::string dir = testing::MakeTempDir("dsm-bad");
  const LocalEnu enu(kOrigin);
  EXPECT_THROW(WriteDsm({}, enu, 32649, DsmOptions{}, dir + "/dsm.tif"), InputError);
  DsmOptions bad;
  bad.cell_m = -1;
  EXPECT_THROW(WriteDsm(HillPoints(10, 1), enu, 32649, bad, dir + "/dsm.tif"), InputError);
  EXPECT_THROW(WriteDsm(HillPoints(10, 1), enu, 4326, DsmOptions{}, dir + "/dsm.tif"), InputError);
}

TEST(SessionProducts, PlyHoldsEveryPointInUtmWithItsOffset) {
  const std::string dir = testing::MakeTempDir("ply");
  const LocalEnu enu(kOrigin);
  std::vector<Eigen::Vector3d> pts = {{0, 0, 0}, {10, 20, -3}, {std::nan(""), 1, 1}, {-50, 5, 2}};
  std::vector<std::array<uint8_t, 3>> rgb = {{255, 0, 0}, {0, 255, 0}, {1, 2, 3}, {0, 0, 255}};
  const PlySummary s = WritePointsPly(pts, rgb, enu, 32649, dir + "/points.ply");
  EXPECT_EQ(s.points, 3);
  std::ifstream in(dir + "/points.ply", std::ios::binary);
  std::string line, header;
  while (std::getline(in, line) && line != "end_header") header += line + "\n";
  EXPECT_NE(header.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(header.find("comment crs EPSG:32649"), std::string::npos);
  EXPECT_NE(header.find("element vertex 3\n"), std::string::npos);
  std::istringstream hs(header);
  double off_e = 0, off_n = 0;
  while (std::getline(hs, line)) {
    if (line.rfind("comment offset_e_m ", 0) == 0) off_e = std::stod(line.substr(19));
    if (line.rfind("comment offset_n_m ", 0) == 0) off_n = std::stod(line.substr(19));
  }
  EXPECT_EQ(off_e, s.offset_e_m);
  EXPECT_EQ(off_n, s.offset_n_m);
  const UtmProjection utm = UtmProjection::FromEpsg(32649);
  const int src[3] = {0, 1, 3};
  for (int i = 0; i < 3; ++i) {
    float xyz[3];
    uint8_t c[3];
    in.read(reinterpret_cast<char*>(xyz), 12);
    in.read(reinterpret_cast<char*>(c), 3);
    ASSERT_TRUE(in);
    const Geodetic g = enu.Reverse(pts[src[i]]);
    const Eigen::Vector2d en = utm.Forward(g.lat_deg, g.lon_deg);
    EXPECT_NEAR(xyz[0] + off_e, en.x(), 0.002);
    EXPECT_NEAR(xyz[1] + off_n, en.y(), 0.002);
    EXPECT_NEAR(xyz[2], g.alt_m, 0.001);
    EXPECT_EQ(c[0], rgb[src[i]][0]);
    EXPECT_EQ(c[2], rgb[src[i]][2]);
  }
  EXPECT_EQ(in.peek(), EOF);
}

TEST(SessionProducts, GeoJsonLayersOpenInOgrWithTheirProperties) {
  const std::string dir = testing::MakeTempDir("geojson");
  const LocalEnu enu(kOrigin);
  std::vector<TrackKeyframe> kfs;
  for (int i = 0; i < 5; ++i) kfs.push_back({i, 0.5 * i, i < 3 ? 0 : 1, Eigen::Vector3d(10.0 * i, 0, 80)});
  std::vector<TrackFix> fixes = {{100.0, {0, 1, 80}, true, 0.4}, {100.2, {5, 1, 80}, false, -1}};
  WriteTrackGeoJson(kfs, fixes, enu, dir + "/track.geojson");
  std::vector<FootprintRecord> fps;
  // Clockwise in ENU (east-north): written counter-clockwise.
  fps.push_back({7, 1.25, 0, 0, {{0, 0, 0}, {0, 30, 0}, {40, 30, 0}, {40, 0, 0}}});
  fps.push_back({8, 1.5, 1, 0, {{0, 0, 0}, {1, 1, 0}}});  // degenerate: skipped
  WriteFootprintsGeoJson(fps, enu, dir + "/footprints.geojson");

  EnsureGdalRegistered();
  GDALDatasetUniquePtr track(GDALDataset::Open((dir + "/track.geojson").c_str(), GDAL_OF_VECTOR));
  ASSERT_TRUE(track);
  OGRLayer* layer = track->GetLayer(0);
  int lines = 0, points = 0, gps = 0;
  for (const auto& f : *layer) {
    const std::string kind = f->GetFieldAsString("kind");
    if (kind == "track") {
      ++lines;
      EXPECT_EQ(wkbFlatten(f->GetGeometryRef()->getGeometryType()), wkbLineString);
    }
    if (kind == "keyframe") ++points;
    if (kind == "gps_fix") {
      ++gps;
      if (f->GetFieldAsDouble("t_g_s") == 100.0) {
        EXPECT_EQ(f->GetFieldAsInteger("used"), 1);
        EXPECT_DOUBLE_EQ(f->GetFieldAsDouble("residual_m"), 0.4);
      } else {
        EXPECT_TRUE(f->IsFieldNull(f->GetFieldIndex("residual_m")));
      }
    }
  }
  EXPECT_EQ(lines, 2);
  EXPECT_EQ(points, 5);
  EXPECT_EQ(gps, 2);

  GDALDatasetUniquePtr fp(GDALDataset::Open((dir + "/footprints.geojson").c_str(), GDAL_OF_VECTOR));
  ASSERT_TRUE(fp);
  ASSERT_EQ(fp->GetLayer(0)->GetFeatureCount(), 1);
  OGRFeatureUniquePtr f(fp->GetLayer(0)->GetNextFeature());
  EXPECT_EQ(f->GetFieldAsInteger64("id"), 7);
  EXPECT_DOUBLE_EQ(f->GetFieldAsDouble("t_v_s"), 1.25);
  EXPECT_EQ(f->GetFieldAsInteger("order"), 0);
  const OGRPolygon* poly = f->GetGeometryRef()->toPolygon();
  const OGRLinearRing* ring = poly->getExteriorRing();
  ASSERT_EQ(ring->getNumPoints(), 5);
  EXPECT_FALSE(ring->isClockwise());
  // Corner (40, 30) m east-north of the origin.
  const Geodetic g = enu.Reverse(Eigen::Vector3d(40, 30, 0));
  bool found = false;
  for (int i = 0; i < 4; ++i) {
    found |= std::abs(ring->getX(i) - g.lon_deg) < 1e-7 && std::abs(ring->getY(i) - g.lat_deg) < 1e-7;
  }
  EXPECT_TRUE(found);
  // The text is RFC 7946: no "crs" member.
  std::ifstream in(dir + "/footprints.geojson");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find("\"crs\""), std::string::npos);
  EXPECT_NE(text.find("\"FeatureCollection\""), std::string::npos);
}

TEST(SessionProducts, OverviewPngKeepsTheAspectAndTheColours) {
  const std::string dir = testing::MakeTempDir("overview");
  cv::Mat bgra(300, 600, CV_8UC4, cv::Scalar(255, 0, 0, 255));  // blue
  bgra(cv::Rect(300, 0, 300, 300)).setTo(cv::Scalar(0, 0, 255, 0));  // red, transparent
  WriteGeoTiff(dir + "/m.tif", bgra, RasterGrid{32649, 400000, 3000000, 0.5, 600, 300});
  const OverviewPng info = WriteOverviewPng(dir + "/m.tif", dir + "/o.png", 200);
  EXPECT_EQ(info.width_px, 200);
  EXPECT_EQ(info.height_px, 100);
  EXPECT_EQ(info.epsg, 32649);
  EXPECT_DOUBLE_EQ(info.x_max_m, 400300.0);
  EXPECT_DOUBLE_EQ(info.y_min_m, 2999850.0);
  const cv::Mat o = cv::imread(dir + "/o.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(o.type(), CV_8UC4);
  EXPECT_EQ(o.at<cv::Vec4b>(50, 20), cv::Vec4b(255, 0, 0, 255));
  EXPECT_EQ(o.at<cv::Vec4b>(50, 180)[3], 0);
  EXPECT_THROW(WriteOverviewPng(dir + "/none.tif", dir + "/x.png", 100), InputError);
}

}  // namespace
}  // namespace orthofuse
