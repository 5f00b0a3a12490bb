#include "app/eval/raster_eval.h"

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal_alg.h>
#include <gdal_priv.h>
#include <gdalwarper.h>
#include <glog/logging.h>
#include <ogr_spatialref.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "blender/gdal_env.h"
#include "app/eval/raster_eval_metrics.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace {

// ---------------------------------------------------------------------------------------
// GDAL side: open, read, warp onto the truth grid.

struct Grid {
  std::array<double, 6> gt{};  // GDAL geotransform
  std::string wkt;
  int width = 0;
  int height = 0;
};

// Which bands hold blue, green, red (1-based; the same band thrice for grey) and alpha (0: none).
struct BandLayout {
  std::array<int, 3> bgr{1, 1, 1};
  int alpha = 0;
};

GDALDatasetUniquePtr OpenGeoRaster(const std::string& path, const std::string& role, Grid* grid) {
  EnsureGdalRegistered();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(path, role + " not found (no such file)");
  }
  CPLPushErrorHandler(CPLQuietErrorHandler);
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  const std::string gdal_msg = CPLGetLastErrorMsg();
  CPLPopErrorHandler();
  if (!ds) throw InputError(path, role + ": GDAL cannot read it as a raster: " + gdal_msg);
  if (ds->GetRasterCount() < 1) throw InputError(path, role + ": no raster band");
  if (ds->GetGeoTransform(grid->gt.data()) != CE_None) {
    throw InputError(path, role + ": no georeference (the raster has no geotransform)");
  }
  const OGRSpatialReference* srs = ds->GetSpatialRef();
  if (srs == nullptr || srs->IsEmpty()) {
    throw InputError(path, role + ": no georeference (the raster has no CRS)");
  }
  char* wkt = nullptr;
  srs->exportToWkt(&wkt);
  grid->wkt = wkt;
  CPLFree(wkt);
  grid->width = ds->GetRasterXSize();
  grid->height = ds->GetRasterYSize();
  return ds;
}

BandLayout LayoutOf(GDALDataset* ds) {
  BandLayout l;
  const int n = ds->GetRasterCount();
  std::array<int, 3> found{0, 0, 0};  // b, g, r
  for (int b = 1; b <= n; ++b) {
    switch (ds->GetRasterBand(b)->GetColorInterpretation()) {
      case GCI_AlphaBand: l.alpha = b; break;
      case GCI_BlueBand: found[0] = b; break;
      case GCI_GreenBand: found[1] = b; break;
      case GCI_RedBand: found[2] = b; break;
      default: break;
    }
  }
  if (l.alpha == 0 && (n == 4 || n == 2)) l.alpha = n;
  if (found[0] && found[1] && found[2]) l.bgr = found;
  else if (n >= 3) l.bgr = {3, 2, 1};
  return l;
}

// Metres per CRS unit; throws for a geographic CRS (the truth must be projected).
double LinearUnitM(const std::string& path, const Grid& grid) {
  OGRSpatialReference srs;
  srs.SetFromUserInput(grid.wkt.c_str());
  if (!srs.IsProjected()) {
    throw InputError(path, "truth ortho: CRS is not projected (expected UTM, EPSG:326zz/327zz)");
  }
  return srs.GetLinearUnits();
}

using WarpOptionsPtr = std::unique_ptr<GDALWarpOptions, decltype(&GDALDestroyWarpOptions)>;

// Warps `bands` of src (plus its alpha/nodata) onto `grid`; returns CV_8UC(n) and in *alpha
// the destination alpha (CV_8UC1, 255 = fully covered).
cv::Mat WarpToGrid(GDALDataset* src, const std::string& path, const Grid& grid,
                   const std::vector<int>& bands, int src_alpha, GDALResampleAlg alg,
                   cv::Mat* alpha) {
  const int n = static_cast<int>(bands.size());
  GDALDriver* mem = GetGDALDriverManager()->GetDriverByName("MEM");
  GDALDatasetUniquePtr dst(mem->Create("", grid.width, grid.height, n + 1, GDT_Byte, nullptr));
  dst->SetGeoTransform(const_cast<double*>(grid.gt.data()));
  dst->SetProjection(grid.wkt.c_str());
  WarpOptionsPtr wo(GDALCreateWarpOptions(), &GDALDestroyWarpOptions);
  wo->hSrcDS = GDALDataset::ToHandle(src);
  wo->hDstDS = GDALDataset::ToHandle(dst.get());
  wo->nBandCount = n;
  wo->panSrcBands = static_cast<int*>(CPLMalloc(sizeof(int) * n));
  wo->panDstBands = static_cast<int*>(CPLMalloc(sizeof(int) * n));
  int has_nodata = 0;
  const double nodata = src->GetRasterBand(bands[0])->GetNoDataValue(&has_nodata);
  if (src_alpha == 0 && has_nodata) {
    wo->padfSrcNoDataReal = static_cast<double*>(CPLMalloc(sizeof(double) * n));
  }
  for (int i = 0; i < n; ++i) {
    wo->panSrcBands[i] = bands[i];
    wo->panDstBands[i] = i + 1;
    if (wo->padfSrcNoDataReal != nullptr) wo->padfSrcNoDataReal[i] = nodata;
  }
  wo->nSrcAlphaBand = src_alpha;
  wo->nDstAlphaBand = n + 1;
  wo->eResampleAlg = alg;
  wo->dfWarpMemoryLimit = 256.0 * 1024 * 1024;
  wo->papszWarpOptions = CSLSetNameValue(wo->papszWarpOptions, "NUM_THREADS", "ALL_CPUS");
  wo->papszWarpOptions = CSLSetNameValue(wo->papszWarpOptions, "INIT_DEST", "0");
  CPLPushErrorHandler(CPLQuietErrorHandler);
  void* gen = GDALCreateGenImgProjTransformer2(wo->hSrcDS, wo->hDstDS, nullptr);
  const std::string gdal_msg = CPLGetLastErrorMsg();
  CPLPopErrorHandler();
  if (gen == nullptr) {
    throw InputError(path, "cannot transform its CRS into the truth's: " + gdal_msg);
  }
  void* approx = GDALCreateApproxTransformer(GDALGenImgProjTransform, gen, 0.01);
  wo->pfnTransformer = GDALApproxTransform;
  wo->pTransformerArg = approx;
  GDALWarpOperation op;
  CPLErr err = op.Initialize(wo.get());
  if (err == CE_None) err = op.ChunkAndWarpImage(0, 0, grid.width, grid.height);
  GDALDestroyApproxTransformer(approx);
  GDALDestroyGenImgProjTransformer(gen);
  if (err != CE_None) throw InputError(path, std::string("warping failed: ") + CPLGetLastErrorMsg());
  cv::Mat out(grid.height, grid.width, CV_8UC(n));
  *alpha = cv::Mat(grid.height, grid.width, CV_8UC1);
  if (dst->RasterIO(GF_Read, 0, 0, grid.width, grid.height, out.data, grid.width, grid.height,
                    GDT_Byte, n, nullptr, n, static_cast<GSpacing>(out.step), 1, nullptr) != CE_None ||
      dst->GetRasterBand(n + 1)->RasterIO(GF_Read, 0, 0, grid.width, grid.height, alpha->data,
                                          grid.width, grid.height, GDT_Byte, 0,
                                          static_cast<GSpacing>(alpha->step), nullptr) != CE_None) {
    throw std::runtime_error("reading the warped raster back failed");
  }
  return out;
}

// Non-zero pixels of a mask raster warped (nearest) onto `grid`, as 0/255.
cv::Mat WarpMask(const std::string& path, const Grid& grid) {
  Grid own;
  GDALDatasetUniquePtr ds = OpenGeoRaster(path, "mask", &own);
  cv::Mat alpha;
  const cv::Mat value = WarpToGrid(ds.get(), path, grid, {1}, 0, GRA_NearestNeighbour, &alpha);
  return (value > 0) & (alpha > 0);
}

// The truth's colours and its valid pixels (alpha > 0; all pixels without alpha).
void ReadTruth(GDALDataset* ds, const std::string& path, const Grid& grid, cv::Mat* bgr,
               cv::Mat* valid) {
  const BandLayout l = LayoutOf(ds);
  *bgr = cv::Mat(grid.height, grid.width, CV_8UC3);
  std::array<int, 3> bands = l.bgr;
  if (ds->RasterIO(GF_Read, 0, 0, grid.width, grid.height, bgr->data, grid.width, grid.height,
                   GDT_Byte, 3, bands.data(), 3, static_cast<GSpacing>(bgr->step), 1,
                   nullptr) != CE_None) {
    throw InputError(path, std::string("truth ortho: cannot read pixels: ") + CPLGetLastErrorMsg());
  }
  *valid = cv::Mat(grid.height, grid.width, CV_8UC1, cv::Scalar(255));
  if (l.alpha > 0) {
    cv::Mat alpha(grid.height, grid.width, CV_8UC1);
    if (ds->GetRasterBand(l.alpha)->RasterIO(GF_Read, 0, 0, grid.width, grid.height, alpha.data,
                                             grid.width, grid.height, GDT_Byte, 0,
                                             static_cast<GSpacing>(alpha.step), nullptr) != CE_None) {
      throw InputError(path, "truth ortho: cannot read the alpha band");
    }
    *valid = alpha > 0;
  }
}

// 1-px bands on the truth grid just before each border of the mosaic's tile grid (tile
// (col,row) covers [col S, (col+1) S) in the mosaic CRS, S = tile_px * mosaic pixel size),
// seen through the global shift: pixel x of the aligned image shows mosaic pixel x + shift.
cv::Mat TileBorderBand(const Grid& mgrid, const Grid& grid, int tile_px, const cv::Point2d& shift) {
  cv::Mat band(grid.height, grid.width, CV_8UC1, cv::Scalar(0));
  if (tile_px <= 0) return band;
  const double sx = tile_px * std::hypot(mgrid.gt[1], mgrid.gt[4]);
  const double sy = tile_px * std::hypot(mgrid.gt[2], mgrid.gt[5]);
  const std::array<double, 6> identity{0, 1, 0, 0, 0, 1};
  void* gen = GDALCreateGenImgProjTransformer3(mgrid.wkt.c_str(), identity.data(),
                                               grid.wkt.c_str(), grid.gt.data());
  if (gen == nullptr) return band;
  void* approx = GDALCreateApproxTransformer(GDALGenImgProjTransform, gen, 0.01);
  const int w = grid.width;
  std::vector<double> xs(w), ys(w), zs(w);
  std::vector<int> ok(w);
  std::vector<int64_t> col(w), row(w), prev_row(w);
  for (int y = 0; y < grid.height; ++y) {
    for (int x = 0; x < w; ++x) {
      xs[x] = x + 0.5 + shift.x;
      ys[x] = y + 0.5 + shift.y;
      zs[x] = 0.0;
    }
    GDALApproxTransform(approx, TRUE, w, xs.data(), ys.data(), zs.data(), ok.data());
    uint8_t* b = band.ptr<uint8_t>(y);
    uint8_t* above = y > 0 ? band.ptr<uint8_t>(y - 1) : nullptr;
    for (int x = 0; x < w; ++x) {
      col[x] = ok[x] ? static_cast<int64_t>(std::floor(xs[x] / sx)) : INT64_MIN;
      row[x] = ok[x] ? static_cast<int64_t>(std::floor(ys[x] / sy)) : INT64_MIN;
      if (x > 0 && col[x] != col[x - 1] && ok[x] && ok[x - 1]) b[x - 1] = 255;
      if (above != nullptr && row[x] != prev_row[x] && ok[x] && prev_row[x] != INT64_MIN) {
        above[x] = 255;
      }
    }
    prev_row.swap(row);
  }
  GDALDestroyApproxTransformer(approx);
  GDALDestroyGenImgProjTransformer(gen);
  return band;
}

cv::Mat Luminance(const cv::Mat& bgr) {
  cv::Mat grey, f;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(f, CV_32F);
  return f;
}

double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

bool MosaicEvalOptions::Check(std::string* reason) const {
  if (patch_size_px < 32 || patch_size_px > 1024) *reason = "patch_size_px: must be in [32, 1024]";
  else if (patch_stride_px < 8) *reason = "patch_stride_px: must be >= 8";
  else if (!(min_patch_response >= 0 && min_patch_response <= 1))
    *reason = "min_patch_response: must be in [0, 1]";
  else if (!(min_patch_coverage > 0 && min_patch_coverage <= 1))
    *reason = "min_patch_coverage: must be in (0, 1]";
  else if (!(min_patch_stddev >= 0)) *reason = "min_patch_stddev: must be >= 0";
  else if (global_max_side_px < 256) *reason = "global_max_side_px: must be >= 256";
  else if (tile_size_px < 0) *reason = "tile_size_px: must be >= 0";
  else if (!(alpha_threshold > 0 && alpha_threshold < 255)) *reason = "alpha_threshold: must be in (0, 255)";
  else return true;
  return false;
}


namespace {

// The truth on its own grid: colours, luminance, footprint, pixel size in metres.
struct Truth {
  Grid grid;
  cv::Mat bgr, y, footprint;
  double unit_m = 1.0;  // metres per CRS unit
  double px_x_m = 0.0, px_y_m = 0.0;
};

Truth LoadTruth(const std::string& path, const MosaicEvalOptions& options) {
  Truth t;
  {
    GDALDatasetUniquePtr ds = OpenGeoRaster(path, "truth ortho", &t.grid);
    ReadTruth(ds.get(), path, t.grid, &t.bgr, &t.footprint);
  }
  t.unit_m = LinearUnitM(path, t.grid);
  t.px_x_m = std::hypot(t.grid.gt[1], t.grid.gt[4]) * t.unit_m;
  t.px_y_m = std::hypot(t.grid.gt[2], t.grid.gt[5]) * t.unit_m;
  if (!options.footprint_mask_path.empty()) t.footprint = WarpMask(options.footprint_mask_path, t.grid);
  t.y = Luminance(t.bgr);
  return t;
}

// Coverage numbers of the warped mosaic; throws when it covers nothing of the footprint.
void MeasureCoverage(const Truth& t, const cv::Mat& covered, const std::string& mosaic_path,
                     const std::string& truth_path, MosaicEval* e) {
  const double px_area = t.px_x_m * t.px_y_m;
  e->footprint_area_m2 = cv::countNonZero(t.footprint) * px_area;
  e->covered_area_m2 = cv::countNonZero(covered & t.footprint) * px_area;
  e->outside_footprint_area_m2 = cv::countNonZero(covered & ~t.footprint) * px_area;
  e->coverage_fraction = e->footprint_area_m2 > 0 ? e->covered_area_m2 / e->footprint_area_m2 : 0.0;
  if (e->covered_area_m2 <= 0.0) {
    throw InputError(mosaic_path, "mosaic does not overlap the truth ortho " + truth_path);
  }
}

// The global shift in pixels and in ground metres east/north (through the geotransform).
void MeasureGlobalShift(const Truth& t, const cv::Mat& mosaic_y, const cv::Mat& joint,
                        const MosaicEvalOptions& options, MosaicEval* e) {
  e->abs_shift_px = MaskedPhaseShift(t.y, mosaic_y, joint, options.global_max_side_px,
                                     &e->abs_shift_response);
  const cv::Point2d d = e->abs_shift_px;
  e->abs_shift_east_m = (d.x * t.grid.gt[1] + d.y * t.grid.gt[2]) * t.unit_m;
  e->abs_shift_north_m = (d.x * t.grid.gt[4] + d.y * t.grid.gt[5]) * t.unit_m;
  e->abs_shift_m = std::hypot(e->abs_shift_east_m, e->abs_shift_north_m);
}

// Tile borders and seam masks, seen through the shift d (as the aligned image shows them).
cv::Mat SeamBand(const Grid& mgrid, const Grid& grid, const cv::Point2d& d,
                 const MosaicEvalOptions& options) {
  cv::Mat band = TileBorderBand(mgrid, grid, options.tile_size_px, d);
  Grid shifted = grid;  // pixel x of this grid is pixel x + d of the truth grid
  shifted.gt[0] += d.x * grid.gt[1] + d.y * grid.gt[2];
  shifted.gt[3] += d.x * grid.gt[4] + d.y * grid.gt[5];
  for (const std::string& p : options.seam_mask_paths) band |= WarpMask(p, shifted);
  return band;
}

}  // namespace

MosaicEval EvaluateMosaic(const std::string& mosaic_path, const std::string& truth_ortho_path,
                          const MosaicEvalOptions& options) {
  std::string reason;
  if (!options.Check(&reason)) throw std::invalid_argument("MosaicEvalOptions: " + reason);
  const auto t0 = std::chrono::steady_clock::now();
  const Truth truth = LoadTruth(truth_ortho_path, options);
  MosaicEval e;
  e.width_px = truth.grid.width;
  e.height_px = truth.grid.height;
  e.gsd_m = 0.5 * (truth.px_x_m + truth.px_y_m);
  e.truth_geotransform = truth.grid.gt;

  Grid mgrid;
  GDALDatasetUniquePtr mosaic = OpenGeoRaster(mosaic_path, "mosaic", &mgrid);
  const BandLayout ml = LayoutOf(mosaic.get());
  cv::Mat alpha;
  const cv::Mat mosaic_bgr = WarpToGrid(mosaic.get(), mosaic_path, truth.grid,
                                        {ml.bgr[0], ml.bgr[1], ml.bgr[2]}, ml.alpha, GRA_Bilinear,
                                        &alpha);
  const cv::Mat covered = alpha > options.alpha_threshold;
  MeasureCoverage(truth, covered, mosaic_path, truth_ortho_path, &e);
  VLOG(1) << "eval: read and warped " << e.width_px << "x" << e.height_px << " in "
          << SecondsSince(t0) << " s";

  const cv::Mat mosaic_y = Luminance(mosaic_bgr);
  MeasureGlobalShift(truth, mosaic_y, covered & truth.footprint, options, &e);
  VLOG(1) << "eval: global shift at " << SecondsSince(t0) << " s";
  // Remove the shift: aligned(x) = mosaic(x + d).
  const cv::Point2d d = e.abs_shift_px;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, d.x, 0, 1, d.y);
  cv::Mat aligned_y, aligned_alpha;
  cv::warpAffine(mosaic_y, aligned_y, m, mosaic_y.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
  cv::warpAffine(alpha, aligned_alpha, m, mosaic_y.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
  const cv::Mat valid = (aligned_alpha > options.alpha_threshold) & truth.footprint;

  MeasureLocalShifts(truth.y, aligned_y, valid, options, &e);
  VLOG(1) << "eval: local shifts at " << SecondsSince(t0) << " s";
  e.psnr_db = MaskedPsnrDb(truth.y, aligned_y, valid);
  e.ssim = MaskedSsim(truth.y, aligned_y, valid);
  VLOG(1) << "eval: PSNR/SSIM at " << SecondsSince(t0) << " s";
  const cv::Mat band = SeamBand(mgrid, truth.grid, d, options);
  e.seam_score = SeamScore(truth.y, aligned_y, valid, band, &e.seam_pixels);

  e.preview_scale = std::min(1.0, 1600.0 / e.width_px);
  cv::resize(truth.bgr, e.truth_preview_bgr, cv::Size(), e.preview_scale, e.preview_scale,
             cv::INTER_AREA);
  e.seconds = SecondsSince(t0);
  LOG(INFO) << "eval: " << e.BriefReport();
  return e;
}

std::string MosaicEval::BriefReport() const {
  std::ostringstream s;
  s.precision(3);
  s << "coverage " << 100.0 * coverage_fraction << " %, shift " << abs_shift_m << " m (e "
    << abs_shift_east_m << ", n " << abs_shift_north_m << "), local rmse " << local_rmse_m
    << " m over " << patches_valid << " patches, PSNR " << psnr_db << " dB, SSIM " << ssim
    << ", seam " << seam_score << " (" << seconds << " s)";
  return s.str();
}

}  // namespace orthofuse
