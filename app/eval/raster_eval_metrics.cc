#include "app/eval/raster_eval_metrics.h"

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace orthofuse {
namespace {

// (img - masked mean) where mask, 0 elsewhere; CV_32F.
cv::Mat ZeroMeanMasked(const cv::Mat& img, const cv::Mat& mask) {
  const double mean = cv::mean(img, mask)[0];
  cv::Mat out(img.size(), CV_32F, cv::Scalar(0));
  cv::subtract(img, cv::Scalar(mean), out, mask, CV_32F);
  return out;
}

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

// A crop of `img` (CV_32F or CV_8U) of `rect`'s size whose top-left sits at rect.tl() + d.
cv::Mat ShiftedCrop(const cv::Mat& img, const cv::Rect& rect, const cv::Point2d& d) {
  cv::Mat out;
  const cv::Point2f centre(static_cast<float>(rect.x + (rect.width - 1) * 0.5 + d.x),
                           static_cast<float>(rect.y + (rect.height - 1) * 0.5 + d.y));
  cv::getRectSubPix(img, rect.size(), centre, out);
  return out;
}

// The 0/255 mask of `mask` at rect.tl() + round(d) (out of the image: 0).
cv::Mat ShiftedMask(const cv::Mat& mask, const cv::Rect& rect, const cv::Point2d& d) {
  cv::Mat out(rect.size(), CV_8UC1, cv::Scalar(0));
  const cv::Point di(static_cast<int>(std::lround(d.x)), static_cast<int>(std::lround(d.y)));
  const cv::Rect src = (rect + di) & cv::Rect(0, 0, mask.cols, mask.rows);
  if (!src.empty()) mask(src).copyTo(out(src - rect.tl() - di));
  return out;
}

constexpr double kLkSigmaPx = 1.0;  // smoothing before Lucas-Kanade, px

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

}  // namespace

double MaskedPsnrDb(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  // Direct row loops: no full-size temporaries (each would cost a fresh mmap and its page
  // faults on a 4000x3000 image).
  std::vector<double> sums(a.rows, 0.0);
  std::vector<int64_t> counts(a.rows, 0);
  cv::parallel_for_(cv::Range(0, a.rows), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y) {
      const float* pa = a.ptr<float>(y);
      const float* pb = b.ptr<float>(y);
      const uint8_t* m = mask.ptr<uint8_t>(y);
      for (int x = 0; x < a.cols; ++x) {
        if (!m[x]) continue;
        const double d = pa[x] - pb[x];
        sums[y] += d * d;
        ++counts[y];
      }
    }
  });
  double sum = 0.0;
  int64_t n = 0;
  for (int y = 0; y < a.rows; ++y) {
    sum += sums[y];
    n += counts[y];
  }
  if (n == 0) return std::nan("");
  const double floor_mse = 255.0 * 255.0 * std::pow(10.0, -MosaicEval::kMaxPsnrDb / 10.0);
  return 10.0 * std::log10(255.0 * 255.0 / std::max(sum / n, floor_mse));
}

double SeamScore(const cv::Mat& truth_y, const cv::Mat& aligned_y, const cv::Mat& valid,
                 const cv::Mat& band, int64_t* band_pixels) {
  cv::Mat inner;  // valid pixels whose central differences stay inside valid
  cv::erode(valid, inner, cv::Mat(), cv::Point(-1, -1), 2);
  struct Sums { double on = 0, off = 0; int64_t n_on = 0, n_off = 0; };
  std::vector<Sums> rows(truth_y.rows);
  cv::parallel_for_(cv::Range(1, truth_y.rows - 1), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y) {
      const float *t = truth_y.ptr<float>(y), *a = aligned_y.ptr<float>(y);
      const float *tu = truth_y.ptr<float>(y - 1), *au = aligned_y.ptr<float>(y - 1);
      const float *td = truth_y.ptr<float>(y + 1), *ad = aligned_y.ptr<float>(y + 1);
      const uint8_t *m = inner.ptr<uint8_t>(y), *s = band.ptr<uint8_t>(y);
      for (int x = 1; x + 1 < truth_y.cols; ++x) {
        if (!m[x]) continue;
        const double gx = 0.5 * ((a[x + 1] - t[x + 1]) - (a[x - 1] - t[x - 1]));
        const double gy = 0.5 * ((ad[x] - td[x]) - (au[x] - tu[x]));
        const double g = std::sqrt(gx * gx + gy * gy);
        if (s[x]) { rows[y].on += g; ++rows[y].n_on; } else { rows[y].off += g; ++rows[y].n_off; }
      }
    }
  });
  Sums total;
  for (const Sums& r : rows) {
    total.on += r.on; total.off += r.off; total.n_on += r.n_on; total.n_off += r.n_off;
  }
  *band_pixels = total.n_on;
  if (total.n_on == 0 || total.n_off == 0) return std::nan("");
  const double num = total.on / total.n_on, den = total.off / total.n_off;
  if (den < 1e-9) return num < 1e-9 ? 1.0 : std::numeric_limits<double>::infinity();
  return num / den;
}

void MeasureLocalShifts(const cv::Mat& truth_y, const cv::Mat& aligned_y, const cv::Mat& valid,
                 const MosaicEvalOptions& o, MosaicEval* e) {
  const int p = o.patch_size_px;
  for (int y = 0; y + p <= truth_y.rows; y += o.patch_stride_px) {
    for (int x = 0; x + p <= truth_y.cols; x += o.patch_stride_px) {
      e->patches.push_back(PatchShift{cv::Rect(x, y, p, p), {0, 0}, 0.0, false});
    }
  }
  cv::Mat window, truth_s, aligned_s;
  cv::createHanningWindow(window, cv::Size(p, p), CV_32F);
  cv::GaussianBlur(truth_y, truth_s, cv::Size(0, 0), kLkSigmaPx);
  cv::GaussianBlur(aligned_y, aligned_s, cv::Size(0, 0), kLkSigmaPx);
  cv::parallel_for_(cv::Range(0, static_cast<int>(e->patches.size())), [&](const cv::Range& r) {
    for (int i = r.start; i < r.end; ++i) {
      PatchShift& ps = e->patches[i];
      const cv::Mat m = valid(ps.rect_px);
      if (cv::countNonZero(m) < o.min_patch_coverage * p * p) continue;
      cv::Scalar mean, stddev;
      cv::meanStdDev(truth_y(ps.rect_px), mean, stddev, m);
      if (stddev[0] < o.min_patch_stddev) continue;
      const cv::Mat ref = ZeroMeanMasked(truth_y(ps.rect_px), m);
      cv::Point2d d(0, 0);
      for (int it = 0; it < 3; ++it) {
        const cv::Mat moved = ZeroMeanMasked(ShiftedCrop(aligned_y, ps.rect_px, d), m);
        const cv::Point2d step = cv::phaseCorrelate(ref, moved, window, &ps.response);
        d += step;
        if (std::hypot(step.x, step.y) < 0.01 || std::hypot(d.x, d.y) > p / 4.0) break;
      }
      if (ps.response >= o.min_patch_response) d = RefineShiftLk(truth_s, aligned_s, valid, ps.rect_px, d);
      ps.shift_px = d;
      ps.valid = ps.response >= o.min_patch_response && std::hypot(d.x, d.y) <= p / 4.0;
    }
  });
  double sum_sq = 0.0, abs_sum_sq = 0.0;
  for (const PatchShift& ps : e->patches) {
    if (!ps.valid) continue;
    const double n = std::hypot(ps.shift_px.x, ps.shift_px.y);
    sum_sq += n * n;
    const cv::Point2d a = e->abs_shift_px + ps.shift_px;
    abs_sum_sq += a.x * a.x + a.y * a.y;
    e->local_max_px = std::max(e->local_max_px, n);
    ++e->patches_valid;
  }
  if (e->patches_valid > 0) {
    e->local_rmse_px = std::sqrt(sum_sq / e->patches_valid);
    e->abs_rmse_px = std::sqrt(abs_sum_sq / e->patches_valid);
  }
  e->local_rmse_m = e->local_rmse_px * e->gsd_m;
  e->abs_rmse_m = e->abs_rmse_px * e->gsd_m;
  e->local_max_m = e->local_max_px * e->gsd_m;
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
  VLOG(1) << "eval: coarse shift " << d;
  // Fine: a central crop at full resolution.
  const int cw = std::min(box.width, max_side_px), ch = std::min(box.height, max_side_px);
  const cv::Rect crop(box.x + (box.width - cw) / 2, box.y + (box.height - ch) / 2, cw, ch);
  for (int it = 0; it < 2; ++it) {
    const cv::Mat joint = mask(crop) & ShiftedMask(mask, crop, d);
    const cv::Point2d step = PhaseOnce(reference(crop), ShiftedCrop(moved, crop, d), joint, response);
    d += step;
    if (std::hypot(step.x, step.y) < 0.05) break;
  }
  VLOG(1) << "eval: fine shift " << d;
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

namespace {

// Sum of the SSIM map over the `inner` pixels of rows [y0, y1) (inputs full-size).
double SsimSumRows(const cv::Mat& a, const cv::Mat& b, const cv::Mat& inner, int y0, int y1) {
  constexpr double c1 = (0.01 * 255) * (0.01 * 255), c2 = (0.03 * 255) * (0.03 * 255);
  constexpr int kHalo = 5;  // the 11x11 window's half size
  const cv::Size win(11, 11);
  const double sigma = 1.5;
  const int h0 = std::max(0, y0 - kHalo), h1 = std::min(a.rows, y1 + kHalo);
  const cv::Rect halo(0, h0, a.cols, h1 - h0);
  const cv::Mat ra = a(halo), rb = b(halo);
  cv::Mat mu_a, mu_b, s_aa, s_bb, s_ab;
  cv::GaussianBlur(ra, mu_a, win, sigma);
  cv::GaussianBlur(rb, mu_b, win, sigma);
  cv::GaussianBlur(ra.mul(ra), s_aa, win, sigma);
  cv::GaussianBlur(rb.mul(rb), s_bb, win, sigma);
  cv::GaussianBlur(ra.mul(rb), s_ab, win, sigma);
  const cv::Mat mu_ab = mu_a.mul(mu_b), mu_aa = mu_a.mul(mu_a), mu_bb = mu_b.mul(mu_b);
  const cv::Mat num = (2 * mu_ab + c1).mul(2 * (s_ab - mu_ab) + c2);
  const cv::Mat den = (mu_aa + mu_bb + c1).mul((s_aa - mu_aa) + (s_bb - mu_bb) + c2);
  cv::Mat ssim_map;
  cv::divide(num, den, ssim_map);
  const cv::Rect rows(0, y0 - h0, a.cols, y1 - y0);
  const cv::Mat m = inner(cv::Rect(0, y0, a.cols, y1 - y0));
  return cv::mean(ssim_map(rows), m)[0] * cv::countNonZero(m);
}

}  // namespace

double MaskedSsim(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  cv::Mat inner;  // pixels whose whole 11x11 window is inside the mask
  cv::erode(mask, inner, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(11, 11)));
  const int64_t n = cv::countNonZero(inner);
  if (n == 0) return std::nan("");
  // Strips of rows, in parallel: bounded temporaries instead of ten full-size float images.
  constexpr int kStrip = 256;
  const int strips = (a.rows + kStrip - 1) / kStrip;
  std::vector<double> sums(strips, 0.0);
  cv::parallel_for_(cv::Range(0, strips), [&](const cv::Range& r) {
    for (int i = r.start; i < r.end; ++i) {
      sums[i] = SsimSumRows(a, b, inner, i * kStrip, std::min(a.rows, (i + 1) * kStrip));
    }
  });
  double total = 0.0;
  for (double v : sums) total += v;
  return total / static_cast<double>(n);
}

double LocalShiftRmsePx(const std::vector<PatchShift>& patches, const cv::Rect& region_px) {
  double sum_sq = 0.0;
  int n = 0;
  for (const PatchShift& p : patches) {
    if (!p.valid || (p.rect_px & region_px) != p.rect_px) continue;
    sum_sq += p.shift_px.x * p.shift_px.x + p.shift_px.y * p.shift_px.y;
    ++n;
  }
  return n > 0 ? std::sqrt(sum_sq / n) : 0.0;
}

}  // namespace orthofuse
