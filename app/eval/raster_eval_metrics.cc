#include "app/eval/raster_eval_metrics.h"

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace orthofuse {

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
