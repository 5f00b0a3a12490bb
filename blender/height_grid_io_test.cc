#include "blender/height_grid_io.h"

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>

#include "blender/gdal_env.h"
#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

// A Float32 DEM in UTM 32N around the ENU origin: 450 m above the ellipsoid plus 0.05 m per
// metre eastwards, with a nodata block in the north-west quarter.
std::string WriteDem(const std::string& dir, const UtmProjection& utm, const Geodetic& origin) {
  EnsureGdalRegistered();
  const Eigen::Vector2d o = utm.Forward(origin.lat_deg, origin.lon_deg);
  const int n = 200;
  const double gsd = 1.0, x0 = std::floor(o.x()) - 100, y1 = std::floor(o.y()) + 100;
  const std::string path = dir + "/dem.tif";
  GDALDatasetUniquePtr ds(GetGDALDriverManager()->GetDriverByName("GTiff")->Create(path.c_str(), n, n, 1, GDT_Float32, nullptr));
  double gt[6] = {x0, gsd, 0, y1, 0, -gsd};
  ds->SetGeoTransform(gt);
  OGRSpatialReference srs;
  srs.importFromEPSG(utm.epsg());
  ds->SetSpatialRef(&srs);
  std::vector<float> data(n * n);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) data[r * n + c] = (r < 60 && c < 60) ? -9999.0f : static_cast<float>(450.0 + 0.05 * (c + 0.5));
  }
  ds->GetRasterBand(1)->SetNoDataValue(-9999.0);
  EXPECT_EQ(ds->GetRasterBand(1)->RasterIO(GF_Write, 0, 0, n, n, data.data(), n, n, GDT_Float32, 0, 0), CE_None);
  return path;
}

TEST(HeightGridIo, DemHeightsBecomeExactEnuHeights) {
  const Geodetic origin{46.5191, 6.5668, 400.0};
  const LocalEnu enu(origin);
  const UtmProjection utm = UtmProjection::ForFirstFix(origin.lat_deg, origin.lon_deg);
  const std::string path = WriteDem(testing::MakeTempDir("dem"), utm, origin);
  HeightGridOptions options;
  options.fill_radius_cells = 0;
  const HeightGrid grid = HeightGridFromDem(path, enu, GroundPlane(), options);
  EXPECT_GT(grid.num_known_cells(), 1000);
  const Eigen::Vector2d o = utm.Forward(origin.lat_deg, origin.lon_deg);
  const double x0 = std::floor(o.x()) - 100;
  for (const Eigen::Vector2d& cell : {Eigen::Vector2d(2.5, 2.5), Eigen::Vector2d(-47.5, -62.5), Eigen::Vector2d(72.5, 22.5)}) {
    const double z = grid.HeightAt(cell.x(), cell.y());
    const Geodetic g = enu.Reverse(Eigen::Vector3d(cell.x(), cell.y(), z));
    const Eigen::Vector2d en = utm.Forward(g.lat_deg, g.lon_deg);
    const double dem = 450.0 + 0.05 * (en.x() - x0);  // the raster's surface, continuous
    EXPECT_NEAR(g.alt_m, dem, 0.002) << "cell " << cell.transpose();
    EXPECT_NEAR(z, dem - origin.alt_m, 0.2) << "about the DEM height above the origin";
  }
  // Nodata (north-west) and outside: the fallback plane.
  EXPECT_EQ(grid.HeightAt(-80, 80), 0.0);
  EXPECT_EQ(grid.HeightAt(500, 0), 0.0);
}

TEST(HeightGridIo, BadFilesNameThemselves) {
  const std::string dir = testing::MakeTempDir("dem");
  const LocalEnu enu(Geodetic{46.5, 6.5, 0});
  try {
    HeightGridFromDem(dir + "/missing.tif", enu, GroundPlane());
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.tif"), std::string::npos) << e.what();
  }
  RasterGrid grid;
  EXPECT_THROW(ReadDemBand(testing::WriteFile(dir + "/x.tif", "not a tiff"), &grid), InputError);
}

}  // namespace
}  // namespace orthofuse
