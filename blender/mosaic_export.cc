#include "blender/mosaic_export.h"

#include <cpl_string.h>
#include <gdal_priv.h>
#include <gdal_utils.h>
#include <glog/logging.h>
#include <ogr_spatialref.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <system_error>

#include "blender/gdal_env.h"
#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {
namespace fs = std::filesystem;

namespace {

constexpr double kMercatorHalfM = 20037508.342789244;  // π · 6378137 m

std::string Num(double v) { return CPLSPrintf("%.17g", v); }

GDALDatasetUniquePtr OpenVrt(const std::string& session_dir) {
  EnsureGdalRegistered();
  const std::string vrt = session_dir + "/mosaic.vrt";
  GDALDatasetUniquePtr ds(GDALDataset::Open(vrt.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  if (!ds) throw InputError(vrt, std::string("cannot open the mosaic: ") + CPLGetLastErrorMsg());
  if (ds->GetRasterCount() != 4) throw InputError(vrt, "the mosaic must have 4 bands (RGBA)");
  return ds;
}

void RenameIntoPlace(const std::string& tmp, const std::string& path) {
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(path, "cannot rename the finished file into place");
  }
}

void CreateDirOrThrow(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw InputError(dir, "cannot create the folder: " + ec.message());
}

// Web Mercator bounds (metres) of the mosaic: its edges, densified, projected through
// geographic coordinates (exact for curved edges to well under a web pixel).
struct MercBounds {
  double x_min = HUGE_VAL, y_min = HUGE_VAL, x_max = -HUGE_VAL, y_max = -HUGE_VAL;
};

MercBounds MosaicMercatorBounds(GDALDataset& ds, const std::string& vrt) {
  double gt[6];
  const OGRSpatialReference* srs = ds.GetSpatialRef();
  if (ds.GetGeoTransform(gt) != CE_None || srs == nullptr || srs->GetAuthorityCode(nullptr) == nullptr) {
    throw InputError(vrt, "the mosaic has no geotransform or no EPSG CRS");
  }
  std::unique_ptr<MapProjection> map;
  try {
    map = MapProjectionFromEpsg(std::atoi(srs->GetAuthorityCode(nullptr)));
  } catch (const std::invalid_argument& e) {
    throw InputError(vrt, e.what());
  }
  const WebMercatorProjection merc;
  const double w = ds.GetRasterXSize() * gt[1], h = ds.GetRasterYSize() * -gt[5];
  MercBounds b;
  constexpr int kSteps = 32;
  for (int i = 0; i <= kSteps; ++i) {
    const double s = static_cast<double>(i) / kSteps;
    for (const auto& [fx, fy] : {std::pair{s, 0.0}, std::pair{s, 1.0}, std::pair{0.0, s}, std::pair{1.0, s}}) {
      LatLon ll;
      Eigen::Vector2d en;
      if (!map->TryReverse(Eigen::Vector2d(gt[0] + fx * w, gt[3] - fy * h), &ll) ||
          !merc.TryForward(ll, &en)) {
        throw InputError(vrt, "the mosaic is outside Web Mercator's range");
      }
      b.x_min = std::min(b.x_min, en.x());
      b.x_max = std::max(b.x_max, en.x());
      b.y_min = std::min(b.y_min, en.y());
      b.y_max = std::max(b.y_max, en.y());
    }
  }
  return b;
}

// Warps the web tile (z,x,y) out of the mosaic into a 256 px RGBA in-memory dataset.
GDALDatasetUniquePtr WarpWebTile(GDALDataset& src, int z, int x, int y, const std::string& resampling) {
  const double size = 2.0 * kMercatorHalfM / std::ldexp(1.0, z);
  const double x_min = -kMercatorHalfM + x * size, y_max = kMercatorHalfM - y * size;
  CPLStringList args;
  for (const std::string& a : {std::string("-of"), std::string("MEM"), std::string("-t_srs"),
                               std::string("EPSG:3857"), std::string("-te"), Num(x_min),
                               Num(y_max - size), Num(x_min + size), Num(y_max),
                               std::string("-ts"), std::string("256"), std::string("256"),
                               std::string("-r"), resampling}) {
    args.AddString(a.c_str());
  }
  GDALWarpAppOptions* options = GDALWarpAppOptionsNew(args.List(), nullptr);
  if (options == nullptr) throw std::invalid_argument("bad GDALWarp options (resampling '" + resampling + "'?)");
  GDALDatasetH src_h = GDALDataset::ToHandle(&src);
  int usage_error = 0;
  GDALDatasetH out = GDALWarp("", nullptr, 1, &src_h, options, &usage_error);
  GDALWarpAppOptionsFree(options);
  return GDALDatasetUniquePtr(GDALDataset::FromHandle(out));
}

bool HasCoverage(GDALDataset& tile) {
  std::vector<uint8_t> alpha(256 * 256);
  if (tile.GetRasterBand(4)->RasterIO(GF_Read, 0, 0, 256, 256, alpha.data(), 256, 256, GDT_Byte,
                                      0, 0, nullptr) != CE_None) {
    return false;
  }
  return std::any_of(alpha.begin(), alpha.end(), [](uint8_t a) { return a != 0; });
}

void WriteWebTile(GDALDataset& tile, GDALDriver& driver, const std::string& path, bool webp) {
  const std::string tmp = path + ".tmp";
  CPLStringList create_options;
  if (webp) create_options.AddString("LOSSLESS=TRUE");
  CPLErrorReset();
  GDALDatasetUniquePtr out(driver.CreateCopy(tmp.c_str(), &tile, FALSE, create_options.List(),
                                             nullptr, nullptr));
  const bool ok = out != nullptr && CPLGetLastErrorType() < CE_Failure;
  out.reset();
  std::error_code ec;
  if (!ok || fs::file_size(tmp, ec) == 0 || ec) {
    std::remove(tmp.c_str());
    throw InputError(path, std::string("cannot write the web tile: ") + CPLGetLastErrorMsg());
  }
  RenameIntoPlace(tmp, path);
}

}  // namespace

void ExportCog(const std::string& session_dir, const std::string& out_path,
               const CogExportOptions& options) {
  GDALDatasetUniquePtr src = OpenVrt(session_dir);
  if (!HasGdalDriver("COG")) throw InputError(out_path, "GDAL has no COG driver");
  CPLStringList args;
  for (const std::string& a : {std::string("-of"), std::string("COG"), std::string("-co"),
                               "COMPRESS=" + options.compress, std::string("-co"),
                               std::string("OVERVIEWS=AUTO"), std::string("-co"),
                               "RESAMPLING=" + options.resampling, std::string("-co"),
                               "BLOCKSIZE=" + std::to_string(options.block_px)}) {
    args.AddString(a.c_str());
  }
  GDALTranslateOptions* translate = GDALTranslateOptionsNew(args.List(), nullptr);
  if (translate == nullptr) throw InputError(out_path, "bad COG options");
  const std::string tmp = out_path + ".tmp";
  int usage_error = 0;
  CPLErrorReset();
  GDALDatasetH out = GDALTranslate(tmp.c_str(), GDALDataset::ToHandle(src.get()), translate, &usage_error);
  GDALTranslateOptionsFree(translate);
  const bool ok = out != nullptr && CPLGetLastErrorType() < CE_Failure;
  if (out != nullptr) GDALClose(out);
  if (!ok) {
    std::remove(tmp.c_str());
    throw InputError(out_path, std::string("cannot write the COG: ") + CPLGetLastErrorMsg());
  }
  RenameIntoPlace(tmp, out_path);
  LOG(INFO) << "wrote " << out_path << " (" << src->GetRasterXSize() << " x "
            << src->GetRasterYSize() << " px)";
}

std::string XyzExportSummary::BriefReport() const {
  return "xyz: " + std::to_string(tiles_written) + " tiles written, " + std::to_string(tiles_empty) +
         " empty skipped";
}

XyzExportSummary ExportXyz(const std::string& session_dir, const std::string& out_dir,
                           int zoom_min, int zoom_max, const XyzExportOptions& options) {
  if (zoom_min < 0 || zoom_max > 24 || zoom_min > zoom_max) {
    throw std::invalid_argument("XYZ zooms must satisfy 0 <= min <= max <= 24, got " +
                                std::to_string(zoom_min) + ".." + std::to_string(zoom_max));
  }
  if (options.format != "PNG" && options.format != "WEBP") {
    throw std::invalid_argument("XYZ format must be PNG or WEBP, got '" + options.format + "'");
  }
  GDALDatasetUniquePtr src = OpenVrt(session_dir);
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName(options.format.c_str());
  if (driver == nullptr) throw InputError(out_dir, "GDAL has no " + options.format + " driver");
  const bool webp = options.format == "WEBP";
  const std::string ext = webp ? ".webp" : ".png";
  const MercBounds b = MosaicMercatorBounds(*src, session_dir + "/mosaic.vrt");
  XyzExportSummary summary;
  for (int z = zoom_min; z <= zoom_max; ++z) {
    const int n = 1 << z;
    const double size = 2.0 * kMercatorHalfM / n;
    auto clamp = [n](double v) { return std::clamp(static_cast<int>(std::floor(v)), 0, n - 1); };
    const int x0 = clamp((b.x_min + kMercatorHalfM) / size), x1 = clamp((b.x_max + kMercatorHalfM) / size);
    const int y0 = clamp((kMercatorHalfM - b.y_max) / size), y1 = clamp((kMercatorHalfM - b.y_min) / size);
    for (int x = x0; x <= x1; ++x) {
      for (int y = y0; y <= y1; ++y) {
        GDALDatasetUniquePtr tile = WarpWebTile(*src, z, x, y, options.resampling);
        if (!tile) throw InputError(out_dir, std::string("GDALWarp failed: ") + CPLGetLastErrorMsg());
        if (!HasCoverage(*tile)) {
          ++summary.tiles_empty;
          continue;
        }
        const std::string dir = out_dir + "/" + std::to_string(z) + "/" + std::to_string(x);
        CreateDirOrThrow(dir);
        WriteWebTile(*tile, *driver, dir + "/" + std::to_string(y) + ext, webp);
        ++summary.tiles_written;
      }
    }
  }
  LOG(INFO) << summary.BriefReport() << " into " << out_dir;
  return summary;
}

}  // namespace orthofuse
