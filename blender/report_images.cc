// The report's raster pictures (blender/session_products.h): hillshade and overview PNGs.
#include <gdal_alg.h>
#include <gdal_priv.h>
#include <gdal_utils.h>
#include <ogr_spatialref.h>

#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <stdexcept>

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <memory>
#include <string>
#include <vector>

#include "blender/gdal_env.h"
#include "blender/session_products.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace {

GDALDatasetUniquePtr OpenRaster(const std::string& path) {
  EnsureGdalRegistered();
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  if (!ds) throw InputError(path, std::string("cannot open the raster: ") + CPLGetLastErrorMsg());
  if (ds->GetRasterCount() < 1) throw InputError(path, "the raster has no band");
  return ds;
}

void WritePng(const std::string& path, const cv::Mat& image) {
  const std::string tmp = path + ".tmp.png";
  bool ok = false;
  try {
    ok = cv::imwrite(tmp, image);
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot write the PNG: ") + e.what());
  }
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(path, "cannot write the PNG");
  }
}

}  // namespace

void WriteHillshadePng(const std::string& dsm_path, const std::string& png_path, double z_factor, int fill_cells,
                       int min_width_px) {
  GDALDatasetUniquePtr file = OpenRaster(dsm_path);
  // A Float32 copy in memory: holes filled there when asked, the file stays as it is.
  GDALDriver* mem = GetGDALDriverManager()->GetDriverByName("MEM");
  GDALDatasetUniquePtr dsm(mem->CreateCopy("", file.get(), FALSE, nullptr, nullptr, nullptr));
  if (!dsm) throw InputError(dsm_path, std::string("cannot copy into memory: ") + CPLGetLastErrorMsg());
  int has_nodata = 0;
  const double nodata = dsm->GetRasterBand(1)->GetNoDataValue(&has_nodata);
  if (fill_cells > 0 && has_nodata &&
      GDALFillNodata(GDALRasterBand::ToHandle(dsm->GetRasterBand(1)), nullptr, fill_cells, 0, 0, nullptr, nullptr,
                     nullptr) != CE_None) {
    throw InputError(dsm_path, std::string("cannot fill the holes: ") + CPLGetLastErrorMsg());
  }
  CPLStringList args;
  for (const std::string& a : {std::string("-of"), std::string("MEM"), std::string("-z"), std::to_string(z_factor),
                               std::string("-compute_edges")}) {
    args.AddString(a.c_str());
  }
  GDALDEMProcessingOptions* options = GDALDEMProcessingOptionsNew(args.List(), nullptr);
  if (options == nullptr) throw InputError(dsm_path, "bad hillshade options");
  int usage_error = 0;
  GDALDatasetH shade_h = GDALDEMProcessing("", GDALDataset::ToHandle(dsm.get()), "hillshade", nullptr, options, &usage_error);
  GDALDEMProcessingOptionsFree(options);
  GDALDatasetUniquePtr shade(GDALDataset::FromHandle(shade_h));
  if (!shade) throw InputError(dsm_path, std::string("hillshade failed: ") + CPLGetLastErrorMsg());
  const int w = dsm->GetRasterXSize(), h = dsm->GetRasterYSize();
  cv::Mat grey(h, w, CV_8U), heights(h, w, CV_32F);
  if (shade->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, w, h, grey.data, w, h, GDT_Byte, 0, 0, nullptr) != CE_None ||
      dsm->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, w, h, heights.data, w, h, GDT_Float32, 0, 0, nullptr) != CE_None) {
    throw InputError(dsm_path, std::string("cannot read: ") + CPLGetLastErrorMsg());
  }
  cv::Mat alpha(h, w, CV_8U);
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const float z = heights.at<float>(r, c);
      alpha.at<uint8_t>(r, c) = std::isfinite(z) && !(has_nodata && z == static_cast<float>(nodata)) ? 255 : 0;
    }
  }
  if (min_width_px > w) {
    const cv::Size size(min_width_px, static_cast<int>(std::lround(static_cast<double>(h) * min_width_px / w)));
    cv::resize(grey, grey, size, 0, 0, cv::INTER_LINEAR);
    cv::resize(alpha, alpha, size, 0, 0, cv::INTER_NEAREST);
  }
  cv::Mat bgra;
  cv::merge(std::vector<cv::Mat>{grey, grey, grey, alpha}, bgra);
  WritePng(png_path, bgra);
}

OverviewPng WriteOverviewPng(const std::string& raster_path, const std::string& png_path, int max_px) {
  if (max_px < 1) throw InputError(png_path, "overview size must be >= 1 px");
  GDALDatasetUniquePtr src = OpenRaster(raster_path);
  const int w = src->GetRasterXSize(), h = src->GetRasterYSize();
  const double f = std::min(1.0, static_cast<double>(max_px) / std::max(w, h));
  const int ow = std::max(1, static_cast<int>(std::lround(w * f))), oh = std::max(1, static_cast<int>(std::lround(h * f)));
  const int bands = src->GetRasterCount() >= 3 ? std::min(4, src->GetRasterCount()) : 1;
  std::vector<int> band_list;
  for (int b = 1; b <= bands; ++b) band_list.push_back(b);
  cv::Mat rgba(oh, ow, CV_8UC4, cv::Scalar(0, 0, 0, 255));
  GDALRasterIOExtraArg extra;
  INIT_RASTERIO_EXTRA_ARG(extra);
  extra.eResampleAlg = GRIORA_Average;
  // Pixel-interleaved into the 4-byte pixels: band b goes to byte b-1 (R, G, B, A).
  if (src->RasterIO(GF_Read, 0, 0, w, h, rgba.data, ow, oh, GDT_Byte, bands, band_list.data(), 4,
                    static_cast<GSpacing>(rgba.step[0]), 1, &extra) != CE_None) {
    throw InputError(raster_path, std::string("cannot read: ") + CPLGetLastErrorMsg());
  }
  if (bands < 3) {  // grey: replicate
    for (int r = 0; r < oh; ++r) {
      for (int c = 0; c < ow; ++c) {
        cv::Vec4b& p = rgba.at<cv::Vec4b>(r, c);
        p[1] = p[2] = p[0];
      }
    }
  }
  cv::Mat bgra;
  cv::cvtColor(rgba, bgra, cv::COLOR_RGBA2BGRA);
  WritePng(png_path, bgra);
  OverviewPng o;
  o.width_px = ow;
  o.height_px = oh;
  o.raster_width_px = w;
  o.raster_height_px = h;
  double gt[6];
  if (src->GetGeoTransform(gt) == CE_None) {
    o.x_min_m = gt[0];
    o.y_max_m = gt[3];
    o.x_max_m = gt[0] + w * gt[1];
    o.y_min_m = gt[3] + h * gt[5];
    o.gsd_m = gt[1];
  }
  if (const OGRSpatialReference* srs = src->GetSpatialRef()) {
    const char* code = srs->GetAuthorityCode(nullptr);
    if (code != nullptr) o.epsg = std::atoi(code);
  }
  return o;
}

std::vector<std::array<uint8_t, 3>> SampleRasterColours(const std::string& raster_path,
                                                        const std::vector<Eigen::Vector3d>& points_in_enu,
                                                        const LocalEnu& enu, std::array<uint8_t, 3> fallback) {
  GDALDatasetUniquePtr src = OpenRaster(raster_path);
  const OGRSpatialReference* srs = src->GetSpatialRef();
  const char* code = srs != nullptr ? srs->GetAuthorityCode(nullptr) : nullptr;
  if (code == nullptr) throw InputError(raster_path, "the raster has no EPSG code");
  std::unique_ptr<MapProjection> projection;
  try {
    projection = MapProjectionFromEpsg(std::atoi(code));
  } catch (const std::invalid_argument& e) {
    throw InputError(raster_path, e.what());
  }
  double gt[6];
  if (src->GetGeoTransform(gt) != CE_None || gt[2] != 0 || gt[4] != 0) throw InputError(raster_path, "not a north-up raster");
  const int w = src->GetRasterXSize(), h = src->GetRasterYSize();
  const int bands = std::min(4, src->GetRasterCount());
  if (bands < 3) throw InputError(raster_path, "not an RGB raster");
  int band_list[4] = {1, 2, 3, 4};
  std::vector<std::array<uint8_t, 3>> out(points_in_enu.size(), fallback);
  for (size_t i = 0; i < points_in_enu.size(); ++i) {
    if (!points_in_enu[i].allFinite()) continue;
    const Geodetic g = enu.Reverse(points_in_enu[i]);
    Eigen::Vector2d en;
    if (!projection->TryForward(LatLon{g.lat_deg, g.lon_deg}, &en)) continue;
    const int col = static_cast<int>(std::floor((en.x() - gt[0]) / gt[1]));
    const int row = static_cast<int>(std::floor((en.y() - gt[3]) / gt[5]));
    if (col < 0 || row < 0 || col >= w || row >= h) continue;
    uint8_t px[4] = {0, 0, 0, 255};
    if (src->RasterIO(GF_Read, col, row, 1, 1, px, 1, 1, GDT_Byte, bands, band_list, bands, bands, 1, nullptr) != CE_None) {
      throw InputError(raster_path, std::string("cannot read: ") + CPLGetLastErrorMsg());
    }
    if (bands == 4 && px[3] == 0) continue;
    out[i] = {px[0], px[1], px[2]};
  }
  return out;
}

std::string RenderWebTilePng(const std::string& session_dir, int z, int x, int y) {
  if (z < 0 || z > 24 || x < 0 || y < 0 || x >= (1 << z) || y >= (1 << z)) {
    throw std::invalid_argument("no web tile " + std::to_string(z) + "/" + std::to_string(x) + "/" + std::to_string(y));
  }
  GDALDatasetUniquePtr src = OpenRaster(session_dir + "/mosaic.vrt");
  constexpr double kHalf = 20037508.342789244;  // half the Web Mercator square, metres
  const double size = 2.0 * kHalf / std::ldexp(1.0, z);
  const double x_min = -kHalf + x * size, y_max = kHalf - y * size;
  CPLStringList args;
  char te[4][32];
  std::snprintf(te[0], 32, "%.6f", x_min);
  std::snprintf(te[1], 32, "%.6f", y_max - size);
  std::snprintf(te[2], 32, "%.6f", x_min + size);
  std::snprintf(te[3], 32, "%.6f", y_max);
  for (const char* a : std::initializer_list<const char*>{"-of", "MEM", "-t_srs", "EPSG:3857", "-te", te[0], te[1], te[2],
                                                        te[3], "-ts", "256", "256", "-r", "bilinear"}) {
    args.AddString(a);
  }
  GDALWarpAppOptions* options = GDALWarpAppOptionsNew(args.List(), nullptr);
  GDALDatasetH src_h = GDALDataset::ToHandle(src.get());
  int usage_error = 0;
  GDALDatasetUniquePtr tile(GDALDataset::FromHandle(GDALWarp("", nullptr, 1, &src_h, options, &usage_error)));
  GDALWarpAppOptionsFree(options);
  if (!tile) throw InputError(session_dir + "/mosaic.vrt", std::string("GDALWarp failed: ") + CPLGetLastErrorMsg());
  cv::Mat rgba(256, 256, CV_8UC4, cv::Scalar(0, 0, 0, 0));
  const int bands = std::min(4, tile->GetRasterCount());
  if (bands < 4) return "";  // no alpha: not a session mosaic
  int band_list[4] = {1, 2, 3, 4};
  if (tile->RasterIO(GF_Read, 0, 0, 256, 256, rgba.data, 256, 256, GDT_Byte, 4, band_list, 4, 256 * 4, 1, nullptr) != CE_None) {
    throw InputError(session_dir + "/mosaic.vrt", std::string("cannot read the warped tile: ") + CPLGetLastErrorMsg());
  }
  std::vector<cv::Mat> channels;
  cv::split(rgba, channels);
  if (cv::countNonZero(channels[3]) == 0) return "";
  cv::Mat bgra;
  cv::cvtColor(rgba, bgra, cv::COLOR_RGBA2BGRA);
  std::vector<uint8_t> png;
  cv::imencode(".png", bgra, png);
  return std::string(png.begin(), png.end());
}

}  // namespace orthofuse
