// Sub-pixel translation between two images on one grid: masked phase correlation and
// robust Lucas-Kanade (the evaluator's patch shifts and the regional merge's co-registration).
#include "blender/image_shift.h"

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace orthofuse {

// (img - masked mean) where mask, 0 elsewhere; CV_32F.
cv::Mat ZeroMeanMasked(const cv::Mat& img, const cv::Mat& mask) {
  const double mean = cv::mean(img, mask)[0];
  cv::Mat out(img.size(), CV_32F, cv::Scalar(0));
  cv::subtract(img, cv::Scalar(mean), out, mask, CV_32F);
  return out;
}

// A crop of `img` (CV_32F or CV_8U) of `rect`'s size whose top-left sits at rect.tl() + d.
cv::Mat ShiftedCrop(const cv::Mat& img, const cv::Rect& rect, const cv::Point2d& d) {
  cv::Mat out;
  const cv::Point2f centre(static_cast<float>(rect.x + (rect.width - 1) * 0.5 + d.x),
                           static_cast<float>(rect.y + (rect.height - 1) * 0.5 + d.y));
  cv::getRectSubPix(img, rect.size(), centre, out);
  return out;
}

namespace {

int EvenDftSize(int n) {
  for (int m = n & ~1; m > 2; m -= 2) {
    if (cv::getOptimalDFTSize(m) == m) return m;
  }
  return n;
}

// One phase correlation of `moved` against `ref` (same size) after masked zero-mean and a
// Hanning window.
cv::Point2d PhaseOnce(const cv::Mat& ref, const cv::Mat& moved, const cv::Mat& mask,
                      double* response) {
  // OpenCV's phaseCorrelate pads to getOptimalDFTSize and is biased by half a pixel when
  // that is odd: crop to the largest even size that needs no padding.
  const cv::Rect even(0, 0, EvenDftSize(ref.cols), EvenDftSize(ref.rows));
  cv::Mat window;
  cv::createHanningWindow(window, even.size(), CV_32F);
  return cv::phaseCorrelate(ZeroMeanMasked(ref(even), mask(even)),
                            ZeroMeanMasked(moved(even), mask(even)), window, response);
}

// The 0/255 mask of `mask` at rect.tl() + round(d) (out of the image: 0).
cv::Mat ShiftedMask(const cv::Mat& mask, const cv::Rect& rect, const cv::Point2d& d) {
  cv::Mat out(rect.size(), CV_8UC1, cv::Scalar(0));
  const cv::Point di(static_cast<int>(std::lround(d.x)), static_cast<int>(std::lround(d.y)));
  const cv::Rect src = (rect + di) & cv::Rect(0, 0, mask.cols, mask.rows);
  if (!src.empty()) mask(src).copyTo(out(src - rect.tl() - di));
  return out;
}

// Robust weights 1 / (1 + (r / c)^2) on the valid pixels (0 elsewhere), c = 2.385 sigma with
// sigma = 1.4826 MAD(r): misaligned areas (a locally distorted part) barely vote.
cv::Mat CauchyWeights(const cv::Mat& r, const cv::Mat& valid) {
  std::vector<float> abs_r;
  abs_r.reserve(static_cast<size_t>(r.total()));
  for (int y = 0; y < r.rows; ++y) {
    const float* rr = r.ptr<float>(y);
    const uint8_t* v = valid.ptr<uint8_t>(y);
    for (int x = 0; x < r.cols; x += 2) {  // every other pixel is plenty for a median
      if (v[x]) abs_r.push_back(std::abs(rr[x]));
    }
  }
  cv::Mat w(r.size(), CV_32F, cv::Scalar(0));
  if (abs_r.empty()) return w;
  std::nth_element(abs_r.begin(), abs_r.begin() + abs_r.size() / 2, abs_r.end());
  const double c = std::max(0.5, 2.385 * 1.4826 * abs_r[abs_r.size() / 2]);
  cv::Mat t = r * (1.0 / c);
  t = t.mul(t) + 1.0;
  cv::divide(1.0, t, t);
  t.copyTo(w, valid);
  return w;
}

}  // namespace

// Gauss-Newton (iteratively reweighted, CauchyWeights) on the translation d minimising
// sum w (moved(x + d) - ref(x))^2 over the valid pixels of rect (both images pre-smoothed,
// CV_32F), starting from d.
cv::Point2d RefineShiftLk(const cv::Mat& ref, const cv::Mat& moved, const cv::Mat& mask,
                          const cv::Rect& rect, cv::Point2d d) {
  cv::Mat gx, gy;
  cv::Sobel(ref(rect), gx, CV_32F, 1, 0, 3, 1.0 / 8);
  cv::Sobel(ref(rect), gy, CV_32F, 0, 1, 3, 1.0 / 8);
  const cv::Mat gxx = gx.mul(gx), gxy = gx.mul(gy), gyy = gy.mul(gy);
  const cv::Mat ref_r = ref(rect);
  for (int it = 0; it < 10; ++it) {
    cv::Mat valid = mask(rect) & ShiftedMask(mask, rect, d);
    cv::erode(valid, valid, cv::Mat(), cv::Point(-1, -1), 3);
    if (cv::countNonZero(valid) < 64) break;
    const cv::Mat r = ShiftedCrop(moved, rect, d) - ref_r;
    const cv::Mat w = CauchyWeights(r, valid);
    const double hxx = cv::sum(gxx.mul(w))[0], hxy = cv::sum(gxy.mul(w))[0];
    const double hyy = cv::sum(gyy.mul(w))[0];
    const cv::Mat rw = r.mul(w);
    const double bx = cv::sum(gx.mul(rw))[0], by = cv::sum(gy.mul(rw))[0];
    const double det = hxx * hyy - hxy * hxy;
    if (!(det > 1e-9 * (hxx + hyy) * (hxx + hyy))) break;
    const cv::Point2d step(-(hyy * bx - hxy * by) / det, -(hxx * by - hxy * bx) / det);
    if (std::hypot(step.x, step.y) > 2.0) break;  // diverging: keep the phase estimate
    d += step;
    if (std::hypot(step.x, step.y) < 1e-3) break;
  }
  return d;
}

cv::Point2d MaskedPhaseShift(const cv::Mat& reference, const cv::Mat& moved, const cv::Mat& mask,
                             int max_side_px, double* response) {
  *response = 0.0;
  const cv::Rect box = cv::boundingRect(mask);
  if (box.width < 16 || box.height < 16) return {0.0, 0.0};
  cv::Point2d d(0.0, 0.0);
  // Coarse: the whole covered box at <= 512 px, to catch shifts beyond the fine crop.
  const double f = std::ceil(std::max(box.width, box.height) / 512.0);
  if (f > 1.0) {
    cv::Mat r, m, k;
    const cv::Size small(std::max(16, static_cast<int>(box.width / f)),
                         std::max(16, static_cast<int>(box.height / f)));
    cv::resize(reference(box), r, small, 0, 0, cv::INTER_AREA);
    cv::resize(moved(box), m, small, 0, 0, cv::INTER_AREA);
    cv::resize(mask(box), k, small, 0, 0, cv::INTER_NEAREST);
    d = PhaseOnce(r, m, k, response) * f;
  }
  VLOG(1) << "phase shift: coarse " << d;
  // Fine: a central crop at full resolution.
  const int cw = std::min(box.width, max_side_px), ch = std::min(box.height, max_side_px);
  const cv::Rect crop(box.x + (box.width - cw) / 2, box.y + (box.height - ch) / 2, cw, ch);
  for (int it = 0; it < 2; ++it) {
    const cv::Mat joint = mask(crop) & ShiftedMask(mask, crop, d);
    const cv::Point2d step = PhaseOnce(reference(crop), ShiftedCrop(moved, crop, d), joint, response);
    d += step;
    if (std::hypot(step.x, step.y) < 0.05) break;
  }
  VLOG(1) << "phase shift: fine " << d;
  // Subpixel: phase correlation is biased towards whole pixels; Lucas-Kanade is not. Only
  // the crop and where it lands in `moved` (plus a margin) are smoothed.
  // A central 1024 px square is ample for a subpixel translation (1M equations, 2 unknowns).
  const int lw = std::min(crop.width, 1024), lh = std::min(crop.height, 1024);
  const cv::Rect lk(crop.x + (crop.width - lw) / 2, crop.y + (crop.height - lh) / 2, lw, lh);
  const cv::Point di(static_cast<int>(std::lround(d.x)), static_cast<int>(std::lround(d.y)));
  const int margin = 16;
  const cv::Rect roi = ((lk | (lk + di)) + cv::Size(2 * margin, 2 * margin) -
                        cv::Point(margin, margin)) & cv::Rect(0, 0, mask.cols, mask.rows);
  cv::Mat ref_s, moved_s;
  cv::GaussianBlur(reference(roi), ref_s, cv::Size(0, 0), kLkSigmaPx);
  cv::GaussianBlur(moved(roi), moved_s, cv::Size(0, 0), kLkSigmaPx);
  return RefineShiftLk(ref_s, moved_s, mask(roi), lk - roi.tl(), d);
}

}  // namespace orthofuse
