#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace orthofuse {

// Small PNG plots drawn with OpenCV for eval and reports: line plots with axes, ticks,
// labels and a legend; a CDF; an arrow field over an image. Pure functions: thread-safe.
//
//   PlotSeries s{"horizontal", t_s, err_m, cv::Scalar(200, 80, 0)};
//   PlotOptions o;
//   o.title = "position error"; o.x_label = "time [s]"; o.y_label = "error [m]";
//   cv::imwrite("error.png", PlotLines({s}, o));

// One line of a plot: points (x[i], y[i]), drawn in `colour` (BGR). Non-finite points are
// skipped (and break the line).
struct PlotSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
  cv::Scalar colour{200, 80, 0};
};

// Layout of a plot.
struct PlotOptions {
  std::string title;
  std::string x_label;
  std::string y_label;
  int width_px = 900;    // whole image, >= 200
  int height_px = 500;   // whole image, >= 150
  bool y_from_zero = true;  // include y = 0 in the range (error plots)
};

// Draws the series on shared axes with "nice" ticks (1, 2, 5 x 10^k). CV_8UC3, white
// background. An empty or all-non-finite input gives axes and a "no data" note.
cv::Mat PlotLines(const std::vector<PlotSeries>& series, const PlotOptions& options);

// The empirical CDF of `values` as a series: x = sorted value, y = fraction <= x in (0, 1].
PlotSeries CdfSeries(std::vector<double> values, const std::string& label, const cv::Scalar& colour);

// "How many runs were better than x" (the cumulative error plot of Engel's TUM monoVO
// protocol) as a staircase series: y(x) = number of finite values <= x when
// `lower_is_better` (errors), >= x otherwise (PSNR, SSIM, coverage). Its points: for each
// distinct value v (ascending for errors, descending otherwise) (v, count before v) then
// (v, count including v), so the line steps exactly at each value. Non-finite values are
// left out.
PlotSeries BetterThanSeries(std::vector<double> values, bool lower_is_better, const std::string& label,
                            const cv::Scalar& colour);

// An arrow on an image: from `from_px` along `vector_px` (both image pixels, before gain).
struct PlotArrow {
  cv::Point2d from_px;
  cv::Point2d vector_px;
  bool valid = true;  // invalid arrows are drawn as a small grey cross
};

// Draws arrows over a faded copy of `image_bgr` (CV_8UC3; enlarged to 900 px wide when
// narrower, arrows with it), each vector multiplied by `gain`, under a 30 px header line
// "arrows x<gain>; <caption>". Returns the new image.
cv::Mat DrawArrowField(const cv::Mat& image_bgr, const std::vector<PlotArrow>& arrows,
                       double gain, const std::string& caption);

}  // namespace orthofuse
