#include "app/pipeline/pair_shift.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "app/eval/raster_eval_metrics.h"

namespace orthofuse {

bool PairShift(const OrthoPatch& a, const OrthoPatch& b, double* shift_px) {
  const cv::Rect ra(a.offset_px, a.bgr.size()), rb(b.offset_px, b.bgr.size());
  const cv::Rect both = ra & rb;
  if (both.width < 64 || both.height < 64) return false;
  cv::Mat ga, gb;
  cv::cvtColor(a.bgr(both - ra.tl()), ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b.bgr(both - rb.tl()), gb, cv::COLOR_BGR2GRAY);
  ga.convertTo(ga, CV_32F);
  gb.convertTo(gb, CV_32F);
  const cv::Mat mask = a.valid(both - ra.tl()) & b.valid(both - rb.tl());
  if (cv::countNonZero(mask) < 64 * 64) return false;
  double response = 0;
  const cv::Point2d d = MaskedPhaseShift(ga, gb, mask, 512, &response);
  *shift_px = std::hypot(d.x, d.y);
  return response > 0.02;
}

}  // namespace orthofuse
