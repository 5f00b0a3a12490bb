#include "app/eval/plot.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>

namespace orthofuse {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
const cv::Scalar kInk(40, 40, 40);
const cv::Scalar kGrid(225, 225, 225);

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void Add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool Valid() const { return lo <= hi; }
};

// A tick step of 1, 2 or 5 x 10^k giving about `count` ticks over `span`.
double NiceStep(double span, int count) {
  const double raw = span / std::max(1, count);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double m = raw / p;
  return (m < 1.5 ? 1.0 : m < 3.5 ? 2.0 : m < 7.5 ? 5.0 : 10.0) * p;
}

// Widens the range to whole ticks; a degenerate range gets a unit width.
void Nice(Range* r, double* step) {
  if (!r->Valid()) *r = Range{0.0, 1.0};
  if (r->hi - r->lo < 1e-12) {
    const double pad = std::max(1e-6, std::abs(r->lo) * 0.1);
    r->lo -= pad;
    r->hi += pad;
  }
  *step = NiceStep(r->hi - r->lo, 6);
  r->lo = std::floor(r->lo / *step) * *step;
  r->hi = std::ceil(r->hi / *step) * *step;
}

std::string TickLabel(double v, double step) {
  char buf[32];
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  std::snprintf(buf, sizeof(buf), "%.*f", std::min(decimals, 6), std::abs(v) < step * 1e-6 ? 0.0 : v);
  return buf;
}

void PutText(cv::Mat* img, const std::string& text, cv::Point at, double scale,
             const cv::Scalar& colour = kInk, int thickness = 1) {
  cv::putText(*img, text, at, kFont, scale, colour, thickness, cv::LINE_AA);
}

cv::Size TextSize(const std::string& text, double scale) {
  int base = 0;
  return cv::getTextSize(text, kFont, scale, 1, &base);
}

// Axes box, grid, ticks and labels; returns the plot area.
cv::Rect DrawAxes(cv::Mat* img, const PlotOptions& o, const Range& xr, double xs,
                  const Range& yr, double ys) {
  const cv::Rect area(70, 40, img->cols - 70 - 20, img->rows - 40 - 60);
  auto to_px = [&](double x, double y) {
    return cv::Point(area.x + static_cast<int>(std::lround((x - xr.lo) / (xr.hi - xr.lo) * area.width)),
                     area.y + area.height -
                         static_cast<int>(std::lround((y - yr.lo) / (yr.hi - yr.lo) * area.height)));
  };
  for (double x = xr.lo; x <= xr.hi + xs * 1e-6; x += xs) {
    const cv::Point p = to_px(x, yr.lo);
    cv::line(*img, cv::Point(p.x, area.y), p, kGrid);
    cv::line(*img, p, p + cv::Point(0, 5), kInk);
    const std::string t = TickLabel(x, xs);
    PutText(img, t, p + cv::Point(-TextSize(t, 0.4).width / 2, 20), 0.4);
  }
  for (double y = yr.lo; y <= yr.hi + ys * 1e-6; y += ys) {
    const cv::Point p = to_px(xr.lo, y);
    cv::line(*img, p, cv::Point(area.x + area.width, p.y), kGrid);
    cv::line(*img, p - cv::Point(5, 0), p, kInk);
    const std::string t = TickLabel(y, ys);
    PutText(img, t, p + cv::Point(-8 - TextSize(t, 0.4).width, 4), 0.4);
  }
  cv::rectangle(*img, area, kInk, 1);
  PutText(img, o.title, cv::Point((img->cols - TextSize(o.title, 0.6).width) / 2, 25), 0.6, kInk, 1);
  PutText(img, o.x_label,
          cv::Point(area.x + (area.width - TextSize(o.x_label, 0.5).width) / 2, img->rows - 15), 0.5);
  // The y label, rotated: drawn on its own strip and turned by 90 degrees.
  const cv::Size ts = TextSize(o.y_label, 0.5);
  cv::Mat strip(ts.height + 8, ts.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
  PutText(&strip, o.y_label, cv::Point(2, ts.height + 2), 0.5);
  cv::rotate(strip, strip, cv::ROTATE_90_COUNTERCLOCKWISE);
  const int y0 = std::max(0, area.y + (area.height - strip.rows) / 2);
  if (strip.rows <= img->rows - y0 && strip.cols <= 66) strip.copyTo((*img)(cv::Rect(2, y0, strip.cols, strip.rows)));
  return area;
}

}  // namespace

cv::Mat PlotLines(const std::vector<PlotSeries>& series, const PlotOptions& options) {
  cv::Mat img(std::max(150, options.height_px), std::max(200, options.width_px), CV_8UC3,
              cv::Scalar(255, 255, 255));
  Range xr, yr;
  for (const PlotSeries& s : series) {
    for (size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      xr.Add(s.x[i]);
      yr.Add(s.y[i]);
    }
  }
  const bool empty = !xr.Valid();
  if (options.y_from_zero && yr.Valid()) yr.Add(0.0);
  double xs = 1, ys = 1;
  Nice(&xr, &xs);
  Nice(&yr, &ys);
  const cv::Rect area = DrawAxes(&img, options, xr, xs, yr, ys);
  if (empty) PutText(&img, "no data", cv::Point(area.x + area.width / 2 - 30, area.y + area.height / 2), 0.6);
  auto to_px = [&](double x, double y) {
    return cv::Point2d(area.x + (x - xr.lo) / (xr.hi - xr.lo) * area.width,
                       area.y + area.height - (y - yr.lo) / (yr.hi - yr.lo) * area.height);
  };
  int legend_y = area.y + 18;
  for (const PlotSeries& s : series) {
    std::vector<cv::Point> run;
    auto flush = [&] {
      if (run.size() == 1) cv::circle(img, run[0], 2, s.colour, cv::FILLED, cv::LINE_AA);
      if (run.size() > 1) cv::polylines(img, run, false, s.colour, 2, cv::LINE_AA);
      run.clear();
    };
    for (size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
        flush();
        continue;
      }
      run.push_back(to_px(s.x[i], s.y[i]));
    }
    flush();
    if (!s.label.empty()) {
      const cv::Point at(area.x + area.width - 210, legend_y);
      cv::line(img, at, at + cv::Point(25, 0), s.colour, 2, cv::LINE_AA);
      PutText(&img, s.label, at + cv::Point(32, 5), 0.45);
      legend_y += 20;
    }
  }
  return img;
}

PlotSeries CdfSeries(std::vector<double> values, const std::string& label, const cv::Scalar& colour) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }),
               values.end());
  std::sort(values.begin(), values.end());
  PlotSeries s{label, {}, {}, colour};
  const double n = static_cast<double>(values.size());
  for (size_t i = 0; i < values.size(); ++i) {
    s.x.push_back(values[i]);
    s.y.push_back((i + 1) / n);
  }
  return s;
}

PlotSeries BetterThanSeries(std::vector<double> values, bool lower_is_better, const std::string& label,
                            const cv::Scalar& colour) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }),
               values.end());
  if (lower_is_better) {
    std::sort(values.begin(), values.end());
  } else {
    std::sort(values.begin(), values.end(), std::greater<double>());
  }
  PlotSeries s{label, {}, {}, colour};
  for (size_t i = 0; i < values.size();) {
    size_t j = i;
    while (j < values.size() && values[j] == values[i]) ++j;  // ties step together
    s.x.push_back(values[i]);
    s.y.push_back(static_cast<double>(i));
    s.x.push_back(values[i]);
    s.y.push_back(static_cast<double>(j));
    i = j;
  }
  return s;
}

cv::Mat DrawArrowField(const cv::Mat& image_bgr, const std::vector<PlotArrow>& arrows,
                       double gain, const std::string& caption) {
  // Small images are enlarged so that arrows and text stay legible.
  const double up = image_bgr.cols < 900 ? 900.0 / std::max(1, image_bgr.cols) : 1.0;
  cv::Mat base;
  cv::resize(image_bgr, base, cv::Size(), up, up, cv::INTER_LINEAR);
  const int header = 30;
  cv::Mat img(base.rows + header, base.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Mat body = img(cv::Rect(0, header, base.cols, base.rows));
  cv::addWeighted(base, 0.6, cv::Mat(base.size(), CV_8UC3, cv::Scalar(255, 255, 255)), 0.4, 0.0,
                  body);  // fade the background so the arrows read
  const cv::Scalar arrow_colour(0, 0, 230), cross_colour(150, 150, 150);
  for (const PlotArrow& a : arrows) {
    const cv::Point2d f = a.from_px * up;
    const cv::Point from(static_cast<int>(std::lround(f.x)), static_cast<int>(std::lround(f.y)));
    if (!a.valid) {
      cv::drawMarker(body, from, cross_colour, cv::MARKER_CROSS, 8, 1, cv::LINE_AA);
      continue;
    }
    const cv::Point2d v = a.vector_px * (gain * up);
    const cv::Point to(static_cast<int>(std::lround(f.x + v.x)), static_cast<int>(std::lround(f.y + v.y)));
    cv::circle(body, from, 2, arrow_colour, cv::FILLED, cv::LINE_AA);
    if (from != to) cv::arrowedLine(body, from, to, arrow_colour, 2, cv::LINE_AA, 0, 0.25);
  }
  char legend[64];
  std::snprintf(legend, sizeof(legend), "arrows x%g; ", gain);
  const std::string text = legend + caption;
  const double scale = std::min(0.5, 0.5 * (img.cols - 12) / std::max(1, TextSize(text, 0.5).width));
  PutText(&img, text, cv::Point(6, 20), scale);
  return img;
}

}  // namespace orthofuse
