#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <string>
#include <vector>

namespace orthofuse {

// Mosaic metrics against the simulator's true orthophoto (docs/evaluation.md has every
// formula). The mosaic (any GDAL raster in any CRS GDAL can warp: mosaic.vrt, mosaic.tif) is
// resampled bilinearly onto the truth's grid (CRS, geotransform, size); its alpha band (0 =
// not covered) becomes the coverage mask. Then: coverage, the global georeferencing shift
// (phase correlation, subpixel), the local shift field after removing it, PSNR and SSIM of
// the luminance, and a seam score at the tile borders.
//
//   MosaicEval e = EvaluateMosaic("run/mosaic.vrt", "flight/truth/ortho.tif",
//                                 MosaicEvalOptions());
//   LOG(INFO) << e.BriefReport();
//
// Thread-safe: every call opens its own datasets. Uses OpenCV's and GDAL's worker threads.

// Options of EvaluateMosaic.
struct MosaicEvalOptions {
  // Optional raster (any GDAL raster, georeferenced) whose non-zero pixels are the flown
  // footprint; "" = the truth's valid pixels (its alpha > 0, or all pixels without alpha).
  std::string footprint_mask_path;
  // Optional rasters whose non-zero pixels are seam lines (e.g. blender seam masks), added
  // to the tile borders for the seam score.
  std::vector<std::string> seam_mask_paths;

  int patch_size_px = 128;          // local shift patch side, truth pixels (32..1024, 2^k best)
  int patch_stride_px = 128;        // distance between patch origins, truth pixels (>= 8)
  double min_patch_response = 0.1;  // phase-correlation peak response to accept a patch, [0, 1]
  double min_patch_coverage = 0.95;  // covered fraction a patch needs, (0, 1]
  double min_patch_stddev = 2.0;    // grey-level std-dev a patch needs (flat patches: no
                                    // shift is measurable), >= 0
  int global_max_side_px = 1024;    // side of the central crop for the fine global shift (>= 256)
  int tile_size_px = 256;           // tile grid of the mosaic, its own pixels (0 = no tile seams)
  double alpha_threshold = 127.5;   // warped alpha above this = covered, (0, 255)

  bool Check(std::string* reason) const;
};

// The phase-correlation shift of one patch of the truth grid, after removing the global shift.
struct PatchShift {
  cv::Rect rect_px;                     // patch on the truth grid
  cv::Point2d shift_px{0.0, 0.0};       // mosaic content position - truth (x right, y down)
  double response = 0.0;                // phase-correlation peak response, [0, 1]
  bool valid = false;                   // covered, textured and above min_patch_response
};

// Every mosaic number; units in the field names. Metres are ground metres of the truth CRS.
struct MosaicEval {
  int width_px = 0;        // truth grid
  int height_px = 0;
  double gsd_m = 0.0;      // truth pixel size (mean of x and y), metres
  // GDAL geotransform of the truth grid: pixel (x, y) -> truth CRS (x = gt[0] + x gt[1] + y gt[2],
  // y = gt[3] + x gt[4] + y gt[5]), e.g. to place `patches` on the ground.
  std::array<double, 6> truth_geotransform{};

  double footprint_area_m2 = 0.0;
  double covered_area_m2 = 0.0;           // covered and inside the footprint
  double coverage_fraction = 0.0;         // covered_area / footprint_area, [0, 1]
  double outside_footprint_area_m2 = 0.0;  // covered but outside the footprint

  // Global georeferencing error: where the mosaic shows the ground minus where it is.
  cv::Point2d abs_shift_px{0.0, 0.0};  // x right, y down (truth pixels)
  double abs_shift_east_m = 0.0;
  double abs_shift_north_m = 0.0;
  double abs_shift_m = 0.0;            // norm
  double abs_shift_response = 0.0;     // peak response of the last refinement, [0, 1]

  // Local distortion: residual patch shifts after removing the global shift.
  std::vector<PatchShift> patches;
  int patches_valid = 0;
  double local_rmse_px = 0.0;  // sqrt(mean |shift|^2) over valid patches
  double local_max_px = 0.0;
  double local_rmse_m = 0.0;
  double local_max_m = 0.0;
  // Absolute georeferencing error over the mosaic: sqrt(mean |global + local shift|^2) over
  // the valid patches (abs_shift_* alone is the shift of a central crop).
  double abs_rmse_px = 0.0;
  double abs_rmse_m = 0.0;

  // Photometric agreement of the luminance on covered pixels after removing the global shift.
  double psnr_db = 0.0;  // 10 log10(255^2 / MSE), capped at kMaxPsnrDb (identical images)
  double ssim = 0.0;     // mean SSIM (Wang et al. 2004), Gaussian 11x11, sigma 1.5

  // Seams: mean |grad(mosaic - truth)| on the seam band / the same mean off the band.
  double seam_score = 0.0;  // ~1 seamless, > 1 visible seams; NaN when no seam is covered
  int64_t seam_pixels = 0;  // band pixels that entered the score

  cv::Mat truth_preview_bgr;   // the truth, downsampled for plots (<= 1600 px wide), CV_8UC3
  double preview_scale = 1.0;  // preview pixels per truth pixel
  double seconds = 0.0;        // wall time of the evaluation

  static constexpr double kMaxPsnrDb = 100.0;

  // "coverage 98.1 %, shift 1.50 m (e 1.20, n 0.90), local rmse 0.12 m, PSNR 31.2 dB, ...".
  std::string BriefReport() const;
};

// Evaluates `mosaic_path` against `truth_ortho_path`. Throws InputError naming the file when
// a raster is missing, unreadable, or has no geotransform or CRS, or when the mosaic does
// not overlap the truth at all; std::invalid_argument when options fail Check().
MosaicEval EvaluateMosaic(const std::string& mosaic_path, const std::string& truth_ortho_path,
                          const MosaicEvalOptions& options);

}  // namespace orthofuse
