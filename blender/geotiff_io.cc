#include "blender/geotiff_io.h"

#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "blender/gdal_env.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace {

// Creates `path`.tmp with the GTiff driver (the grid's size, `bands` of `type`), georeferences
// it (geotransform, EPSG CRS, PixelIsArea), lets `fill` write the pixels, closes it and renames
// it to `path`, so a reader never sees half a file.
void WriteGeoTiffAtomically(const std::string& path, const RasterGrid& grid, int bands, GDALDataType type,
                            std::vector<const char*> create_options,
                            const std::function<void(GDALDataset&)>& fill) {
  EnsureGdalRegistered();
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GTiff");
  if (driver == nullptr) throw InputError(path, "GDAL has no GTiff driver");
  create_options.push_back(nullptr);
  const std::string tmp = path + ".tmp";
  {
    GDALDatasetUniquePtr ds(driver->Create(tmp.c_str(), grid.width_px, grid.height_px, bands, type,
                                           const_cast<char**>(create_options.data())));
    if (!ds) throw InputError(path, std::string("GDAL cannot create it: ") + CPLGetLastErrorMsg());
    double geotransform[6] = {grid.x_min_m, grid.gsd_m, 0.0, grid.y_max_m, 0.0, -grid.gsd_m};
    ds->SetGeoTransform(geotransform);
    OGRSpatialReference srs;
    if (srs.importFromEPSG(grid.epsg) != OGRERR_NONE) {
      throw InputError(path, "unknown EPSG code " + std::to_string(grid.epsg));
    }
    ds->SetSpatialRef(&srs);
    ds->SetMetadataItem("AREA_OR_POINT", "Area");
    fill(*ds);
  }  // closing the dataset flushes it
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(path, "cannot rename the finished file into place");
  }
}

GDALDatasetUniquePtr OpenRaster(const std::string& path, const std::string& context) {
  EnsureGdalRegistered();
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  if (!ds) throw InputError(path, context + "GDAL cannot open it: " + CPLGetLastErrorMsg());
  return ds;
}

// The EPSG code of a CRS from its authority code, 0 without a CRS or code.
int EpsgOf(const OGRSpatialReference* srs) {
  if (srs == nullptr) return 0;
  const char* code = srs->GetAuthorityCode(nullptr);
  return code != nullptr ? std::atoi(code) : 0;
}

// The grid of a north-up raster with square pixels; throws otherwise.
RasterGrid NorthUpGrid(GDALDataset& ds, const std::string& path, const std::string& context) {
  double gt[6];
  if (ds.GetGeoTransform(gt) != CE_None) throw InputError(path, context + "has no geotransform");
  if (gt[2] != 0.0 || gt[4] != 0.0 || !(gt[1] > 0) || std::fabs(gt[1] + gt[5]) > 1e-9 * std::fabs(gt[1])) {
    throw InputError(path, context + "is not a north-up raster with square pixels");
  }
  RasterGrid grid;
  grid.x_min_m = gt[0];
  grid.y_max_m = gt[3];
  grid.gsd_m = gt[1];
  grid.width_px = ds.GetRasterXSize();
  grid.height_px = ds.GetRasterYSize();
  grid.epsg = EpsgOf(ds.GetSpatialRef());
  return grid;
}

// The CRS as WKT2 (WKT1 when it has no WKT2 form), "" without a CRS.
std::string WktOf(const OGRSpatialReference* srs) {
  if (srs == nullptr) return "";
  for (const char* format : {"FORMAT=WKT2_2018", "FORMAT=DEFAULT"}) {
    char* wkt = nullptr;
    const char* const options[] = {format, nullptr};
    const OGRErr err = srs->exportToWkt(&wkt, options);
    std::string text = (err == OGRERR_NONE && wkt != nullptr) ? wkt : "";
    CPLFree(wkt);
    if (!text.empty()) return text;
  }
  return "";
}

}  // namespace

void WriteGeoTiff(const std::string& path, const cv::Mat& image, const RasterGrid& grid,
                  const GeoTiffWriteOptions& options) {
  if (image.depth() != CV_8U || (image.channels() != 3 && image.channels() != 4)) {
    throw InputError(path, "WriteGeoTiff needs an 8-bit BGR or BGRA image");
  }
  if (image.cols != grid.width_px || image.rows != grid.height_px || !(grid.gsd_m > 0)) {
    throw InputError(path, "image size does not match its raster grid");
  }
  std::vector<const char*> create_options;
  const std::string zlevel = "ZLEVEL=" + std::to_string(std::clamp(options.deflate_level, 1, 9));
  if (options.deflate) create_options.insert(create_options.end(), {"COMPRESS=DEFLATE", "PREDICTOR=2", zlevel.c_str()});
  const std::string block_x = "BLOCKXSIZE=" + std::to_string(kGeoTiffBlockPx);
  const std::string block_y = "BLOCKYSIZE=" + std::to_string(kGeoTiffBlockPx);
  if (options.tiled) create_options.insert(create_options.end(), {"TILED=YES", block_x.c_str(), block_y.c_str()});
  const bool alpha = image.channels() == 4;
  if (alpha) create_options.push_back("ALPHA=YES");
  create_options.push_back("PHOTOMETRIC=RGB");

  const int bands = image.channels();
  WriteGeoTiffAtomically(path, grid, bands, GDT_Byte, create_options, [&](GDALDataset& ds) {
    cv::Mat rgba;
    cv::cvtColor(image, rgba, alpha ? cv::COLOR_BGRA2RGBA : cv::COLOR_BGR2RGB);
    // Pixel-interleaved buffer straight into all bands in one call.
    const CPLErr err = ds.RasterIO(GF_Write, 0, 0, image.cols, image.rows, rgba.data, image.cols,
                                   image.rows, GDT_Byte, bands, nullptr, bands,
                                   static_cast<GSpacing>(rgba.step), 1);
    if (err != CE_None) throw InputError(path, std::string("write failed: ") + CPLGetLastErrorMsg());
  });
}

cv::Mat ReadGeoRaster(const std::string& path, RasterGrid* grid) {
  GDALDatasetUniquePtr ds = OpenRaster(path, "");
  const int bands = ds->GetRasterCount();
  if (bands != 3 && bands != 4) {
    throw InputError(path, "expected 3 (RGB) or 4 (RGBA) bands, found " + std::to_string(bands));
  }
  *grid = NorthUpGrid(*ds, path, "");
  cv::Mat rgba(grid->height_px, grid->width_px, CV_8UC(bands));
  const CPLErr err = ds->RasterIO(GF_Read, 0, 0, grid->width_px, grid->height_px, rgba.data,
                                  grid->width_px, grid->height_px, GDT_Byte, bands, nullptr, bands,
                                  static_cast<GSpacing>(rgba.step), 1);
  if (err != CE_None) throw InputError(path, std::string("read failed: ") + CPLGetLastErrorMsg());
  cv::Mat bgr;
  cv::cvtColor(rgba, bgr, bands == 4 ? cv::COLOR_RGBA2BGRA : cv::COLOR_RGB2BGR);
  return bgr;
}

void WriteFloatGeoTiff(const std::string& path, const cv::Mat& values, const RasterGrid& grid,
                       const FloatGeoTiffWriteOptions& options) {
  if (values.type() != CV_32FC1) throw InputError(path, "WriteFloatGeoTiff needs a CV_32F image");
  if (values.cols != grid.width_px || values.rows != grid.height_px || !(grid.gsd_m > 0)) {
    throw InputError(path, "image size does not match its raster grid");
  }
  WriteGeoTiffAtomically(path, grid, 1, GDT_Float32, {"COMPRESS=DEFLATE", "PREDICTOR=3", "TILED=YES"},
                         [&](GDALDataset& ds) {
                           GDALRasterBand* band = ds.GetRasterBand(1);
                           if (options.nodata) band->SetNoDataValue(*options.nodata);
                           if (!options.unit.empty()) band->SetUnitType(options.unit.c_str());
                           if (!options.description.empty()) band->SetDescription(options.description.c_str());
                           if (band->RasterIO(GF_Write, 0, 0, values.cols, values.rows, values.data, values.cols,
                                              values.rows, GDT_Float32, 0, static_cast<GSpacing>(values.step)) !=
                               CE_None) {
                             throw InputError(path, std::string("write failed: ") + CPLGetLastErrorMsg());
                           }
                         });
}

FloatRaster ReadFloatRaster(const std::string& path, const FloatRasterReadOptions& options) {
  const std::string& context = options.context;
  GDALDatasetUniquePtr ds = OpenRaster(path, context);
  FloatRaster out;
  const int bands = ds->GetRasterCount();
  if (options.north_up) {
    if (bands != 1) throw InputError(path, context + "a DEM needs exactly 1 band, found " + std::to_string(bands));
    out.grid = NorthUpGrid(*ds, path, context);
    ds->GetGeoTransform(out.geotransform);
  } else {
    if (bands < 1) throw InputError(path, context + "the raster has no band");
    if (ds->GetGeoTransform(out.geotransform) != CE_None) {
      throw InputError(path, context + "the raster has no geotransform");
    }
  }
  if (!GDALInvGeoTransform(out.geotransform, out.pixel_from_geo)) {  // never for a north-up grid
    throw InputError(path, context + "the geotransform is not invertible");
  }
  if (!options.north_up) {
    if (ds->GetSpatialRef() == nullptr) throw InputError(path, context + "the raster has no CRS");
    out.grid.epsg = EpsgOf(ds->GetSpatialRef());
  }
  out.crs_wkt = WktOf(ds->GetSpatialRef());

  GDALRasterBand* band = ds->GetRasterBand(1);
  const int w = ds->GetRasterXSize(), h = ds->GetRasterYSize();
  out.values.create(h, w, CV_32F);
  if (band->RasterIO(GF_Read, 0, 0, w, h, out.values.data, w, h, GDT_Float32, 0,
                     static_cast<GSpacing>(out.values.step)) != CE_None) {
    throw InputError(path, context + "read failed: " + CPLGetLastErrorMsg());
  }
  int has_nodata = 0;
  const double nodata = band->GetNoDataValue(&has_nodata);
  const float nodata_f = static_cast<float>(nodata);
  const double scale = band->GetScale(), offset = band->GetOffset();
  const bool identity = scale == 1.0 && offset == 0.0;
  for (int r = 0; r < h; ++r) {
    float* row = out.values.ptr<float>(r);
    for (int c = 0; c < w; ++c) {
      // A NaN nodata needs no test of its own: NaN is not finite.
      if (!std::isfinite(row[c]) || (has_nodata && row[c] == nodata_f)) {
        row[c] = std::numeric_limits<float>::quiet_NaN();
      } else if (!identity) {
        row[c] = static_cast<float>(row[c] * scale + offset);
      }
    }
  }
  return out;
}

}  // namespace orthofuse
