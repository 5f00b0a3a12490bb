#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

#include "app/eval/raster_eval.h"

namespace orthofuse {

// The image metrics behind EvaluateMosaic, on two luminance images already on one grid
// (CV_32FC1, grey levels 0..255) and a CV_8UC1 mask (non-zero = use the pixel). OpenCV only;
// docs/evaluation.md has the formulas. Pure functions: thread-safe (they use OpenCV's
// worker threads).

// The shift of `moved` relative to `reference` in pixels: moved(x) ~ reference(x - shift),
// i.e. where moved shows a feature minus where reference shows it (x right, y down).
// Phase correlation (masked zero-mean, Hanning window) on the covered box at <= 512 px
// (coarse), then on a central crop of side <= max_side_px at full resolution, then robust
// Lucas-Kanade (Gauss-Newton, Cauchy weights, 1 px Gaussian pre-smoothing) on a central
// <= 1024 px square for an unbiased subpixel value. *response: the last phase-correlation
// peak response in [0, 1]. Zero shift and response for a mask smaller than 16x16.
cv::Point2d MaskedPhaseShift(const cv::Mat& reference, const cv::Mat& moved, const cv::Mat& mask,
                             int max_side_px, double* response);

// Mean SSIM (Wang et al. 2004: Gaussian 11x11, sigma 1.5, K1 0.01, K2 0.03, L 255) over the
// pixels whose whole 11x11 window lies inside `mask`. NaN when there is none.
double MaskedSsim(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask);

// 10 log10(255^2 / MSE) over the mask, MSE floored so that identical images give
// MosaicEval::kMaxPsnrDb.
double MaskedPsnrDb(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask);

// mean |grad D| over (valid & band) / mean |grad D| over (valid & ~band), D = aligned - truth,
// grad by central differences, valid eroded by 2 px so that no gradient reaches outside it.
// *band_pixels: the pixels in the numerator. NaN when either set is empty; 1 when both means
// are ~0 (identical images).
double SeamScore(const cv::Mat& truth_y, const cv::Mat& aligned_y, const cv::Mat& valid,
                 const cv::Mat& band, int64_t* band_pixels);

// Fills e->patches (the options' patch grid) with the shifts of `aligned` against `truth`
// and e->patches_valid, local_rmse/max in px and in metres (through e->gsd_m).
void MeasureLocalShifts(const cv::Mat& truth_y, const cv::Mat& aligned_y, const cv::Mat& valid,
                        const MosaicEvalOptions& options, MosaicEval* e);

// RMSE of |shift_px| over the valid patches whose rectangle lies wholly inside `region_px`
// (truth pixels); 0 when there is none. For per-area reports and tests.
double LocalShiftRmsePx(const std::vector<PatchShift>& patches, const cv::Rect& region_px);

}  // namespace orthofuse
