#pragma once

#include <opencv2/core.hpp>

namespace orthofuse {

// The translation between two images already on one grid (luminance, CV_32FC1, grey levels
// 0..255; masks CV_8UC1, non-zero = use the pixel). OpenCV only; pure functions,
// thread-safe (they use OpenCV's worker threads). The evaluator's shifts against a truth
// raster (app/eval/raster_eval_metrics.h) and the regional merge's co-registration
// (blender/coregistration.h) both measure with these.

// The shift of `moved` relative to `reference` in pixels: moved(x) ~ reference(x - shift),
// i.e. where moved shows a feature minus where reference shows it (x right, y down).
// Phase correlation (masked zero-mean, Hanning window) on the covered box at <= 512 px
// (coarse), then on a central crop of side <= max_side_px at full resolution, then robust
// Lucas-Kanade (Gauss-Newton, Cauchy weights, kLkSigmaPx Gaussian pre-smoothing) on a central
// <= 1024 px square for an unbiased subpixel value. *response: the last phase-correlation
// peak response in [0, 1]. Zero shift and response for a mask smaller than 16x16.
cv::Point2d MaskedPhaseShift(const cv::Mat& reference, const cv::Mat& moved, const cv::Mat& mask,
                             int max_side_px, double* response);

// The building blocks, for measurements on many patches (MeasureLocalShifts).

// Gaussian sigma the images are smoothed with before RefineShiftLk, px.
constexpr double kLkSigmaPx = 1.0;

// (img - masked mean) where mask, 0 elsewhere; CV_32F.
cv::Mat ZeroMeanMasked(const cv::Mat& img, const cv::Mat& mask);

// A crop of `img` (CV_32F or CV_8U) of `rect`'s size whose top-left sits at rect.tl() + d
// (bilinear).
cv::Mat ShiftedCrop(const cv::Mat& img, const cv::Rect& rect, const cv::Point2d& d);

// Gauss-Newton (iteratively reweighted, Cauchy weights) on the translation d minimising
// sum w (moved(x + d) - ref(x))^2 over the valid pixels of rect (both images pre-smoothed by
// kLkSigmaPx, CV_32F), starting from d.
cv::Point2d RefineShiftLk(const cv::Mat& ref, const cv::Mat& moved, const cv::Mat& mask,
                          const cv::Rect& rect, cv::Point2d d);

}  // namespace orthofuse
