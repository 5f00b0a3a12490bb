#include "app/sim/procedural_ground.h"

#include "core/base/random.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace orthofuse {
namespace {


// How many objects of a density (per km²) fit on the texture's area; at least `at_least`.
int CountFor(const ProceduralGroundOptions& o, double per_km2, int at_least) {
  const double area_km2 = o.width_px * o.gsd_m * o.height_px * o.gsd_m * 1e-6;
  return std::max(at_least, static_cast<int>(std::lround(per_km2 * area_km2)));
}

// Sum of value-noise octaves in [0,1], from cells of `largest_px` down to 2 px. Works in
// place on two full-size buffers (large temporaries cost page faults, the bulk of the time).
cv::Mat MultiOctaveNoise(int width, int height, double largest_px, Rng* rng) {
  cv::Mat sum(height, width, CV_32F, cv::Scalar(0)), up(height, width, CV_32F);
  double amplitude = 1.0, total = 0.0;
  for (double cell = largest_px; cell >= 2.0; cell /= 2.0) {
    const int gw = static_cast<int>(std::ceil(width / cell)) + 1;
    const int gh = static_cast<int>(std::ceil(height / cell)) + 1;
    cv::Mat grid(gh, gw, CV_32F);
    for (int r = 0; r < gh; ++r)
      for (int c = 0; c < gw; ++c) grid.at<float>(r, c) = static_cast<float>(rng->Uniform(0, 1));
    cv::resize(grid, up, up.size(), 0, 0, cv::INTER_CUBIC);
    cv::scaleAdd(up, amplitude, sum, sum);
    total += amplitude;
    amplitude *= 0.6;
  }
  sum *= 1.0 / total;
  return sum;
}

void PaintFields(cv::Mat* img, const ProceduralGroundOptions& o, Rng* rng) {
  struct Seed { cv::Point2f p; cv::Vec3b colour; double furrow_angle, furrow_px; };
  std::vector<Seed> seeds;
  const cv::Vec3b palette[] = {{60, 140, 90}, {50, 120, 140}, {70, 160, 170}, {40, 100, 60},
                               {80, 150, 120}, {90, 170, 200}, {60, 110, 100}, {30, 90, 80}};
  for (int i = 0, n = CountFor(o, o.fields_per_km2, 1); i < n; ++i) {
    seeds.push_back({cv::Point2f(static_cast<float>(rng->Uniform(0, o.width_px)),
                                 static_cast<float>(rng->Uniform(0, o.height_px))),
                     palette[rng->Int(0, 7)], rng->Uniform(0, CV_PI),
                     rng->Uniform(1.5, 4.0) / o.gsd_m});
  }
  // Nearest seed of every pixel in linear time: the label of the nearest zero pixel.
  cv::Mat zeros(img->size(), CV_8U, cv::Scalar(255));
  for (const Seed& seed : seeds) {
    zeros.at<uchar>(std::min(cvFloor(seed.p.y), img->rows - 1), std::min(cvFloor(seed.p.x), img->cols - 1)) = 0;
  }
  cv::Mat distance, labels;
  cv::distanceTransform(zeros, distance, labels, cv::DIST_L2, cv::DIST_MASK_5, cv::DIST_LABEL_PIXEL);
  std::vector<int> seed_of_label(seeds.size() + 1, 0);
  for (size_t i = 0; i < seeds.size(); ++i) {
    const int label = labels.at<int>(std::min(cvFloor(seeds[i].p.y), img->rows - 1),
                                     std::min(cvFloor(seeds[i].p.x), img->cols - 1));
    if (label >= 0 && label < static_cast<int>(seed_of_label.size())) seed_of_label[label] = static_cast<int>(i);
  }
  for (int r = 0; r < img->rows; ++r) {
    auto* row = img->ptr<cv::Vec3b>(r);
    const int* label_row = labels.ptr<int>(r);
    for (int c = 0; c < img->cols; ++c) {
      const int label = label_row[c];
      const Seed& s = seeds[label >= 0 && label < static_cast<int>(seed_of_label.size()) ? seed_of_label[label] : 0];
      const double along = c * std::cos(s.furrow_angle) + r * std::sin(s.furrow_angle);
      const double furrow = 0.85 + 0.15 * std::sin(2 * CV_PI * along / s.furrow_px);
      for (int k = 0; k < 3; ++k) row[c][k] = cv::saturate_cast<uchar>(s.colour[k] * furrow);
    }
  }
}

void PaintRoads(cv::Mat* img, const ProceduralGroundOptions& o, Rng* rng) {
  for (int i = 0, n = CountFor(o, o.roads_per_km2, 0); i < n; ++i) {
    std::vector<cv::Point> pts;
    cv::Point2d p(rng->Uniform(0, o.width_px), rng->Uniform(0, o.height_px));
    double heading = rng->Uniform(0, 2 * CV_PI);
    const double step = 20.0 / o.gsd_m;
    for (int k = 0; k < 200; ++k) {
      pts.emplace_back(cvRound(p.x), cvRound(p.y));
      heading += rng->Uniform(-0.15, 0.15);
      p += cv::Point2d(std::cos(heading), std::sin(heading)) * step;
    }
    const int width = std::max(2, cvRound(rng->Uniform(3.0, 7.0) / o.gsd_m));
    cv::polylines(*img, pts, false, cv::Scalar(150, 165, 175), width, cv::LINE_AA);
    cv::polylines(*img, pts, false, cv::Scalar(120, 135, 145), std::max(1, width / 5), cv::LINE_AA);
  }
}

void PaintBuildings(cv::Mat* img, const ProceduralGroundOptions& o, Rng* rng) {
  const cv::Scalar roofs[] = {{60, 60, 170}, {150, 150, 150}, {90, 110, 130}, {200, 200, 205},
                              {70, 90, 60}};
  for (int i = 0, n = CountFor(o, o.buildings_per_km2, 0); i < n; ++i) {
    const cv::Point2f c(static_cast<float>(rng->Uniform(0, o.width_px)),
                        static_cast<float>(rng->Uniform(0, o.height_px)));
    const cv::Size2f size(static_cast<float>(rng->Uniform(6, 25) / o.gsd_m),
                          static_cast<float>(rng->Uniform(5, 15) / o.gsd_m));
    const float angle = static_cast<float>(rng->Uniform(0, 180));
    cv::Point2f corners[4];
    cv::RotatedRect(c + cv::Point2f(size.width * 0.12f, size.height * 0.12f), size, angle)
        .points(corners);
    std::vector<cv::Point> shadow(corners, corners + 4);
    cv::fillConvexPoly(*img, shadow, cv::Scalar(35, 45, 40), cv::LINE_AA);
    cv::RotatedRect(c, size, angle).points(corners);
    std::vector<cv::Point> roof(corners, corners + 4);
    const cv::Scalar colour = roofs[rng->Int(0, 4)];
    cv::fillConvexPoly(*img, roof, colour, cv::LINE_AA);
    cv::line(*img, (roof[0] + roof[1]) / 2, (roof[2] + roof[3]) / 2, colour * 0.7,
             std::max(1, cvRound(0.3 / o.gsd_m)), cv::LINE_AA);  // roof ridge
  }
}

void PaintTrees(cv::Mat* img, const ProceduralGroundOptions& o, Rng* rng) {
  for (int i = 0, n = CountFor(o, o.trees_per_km2, 0); i < n; ++i) {
    const cv::Point c(cvRound(rng->Uniform(0, o.width_px)), cvRound(rng->Uniform(0, o.height_px)));
    const int radius = std::max(2, cvRound(rng->Uniform(1.5, 4.5) / o.gsd_m));
    cv::circle(*img, c + cv::Point(radius / 3, radius / 3), radius, cv::Scalar(30, 40, 30), -1,
               cv::LINE_AA);
    const double g = rng->Uniform(0.7, 1.1);
    cv::circle(*img, c, radius, cv::Scalar(40 * g, 95 * g, 50 * g), -1, cv::LINE_AA);
    cv::circle(*img, c - cv::Point(radius / 4, radius / 4), radius / 2,
               cv::Scalar(55 * g, 120 * g, 70 * g), -1, cv::LINE_AA);
  }
}

}  // namespace

bool ProceduralGroundOptions::Check(std::string* reason) const {
  if (width_px < 64 || width_px > 20000) return *reason = "width_px: must be in [64, 20000]", false;
  if (height_px < 64 || height_px > 20000) return *reason = "height_px: must be in [64, 20000]", false;
  if (!(gsd_m > 0)) return *reason = "gsd_m: must be > 0", false;
  auto in = [](double v, double lo, double hi) { return v >= lo && v <= hi; };
  if (!in(fields_per_km2, 1, 10000)) return *reason = "fields_per_km2: must be in [1, 10000]", false;
  if (!in(roads_per_km2, 0, 1000)) return *reason = "roads_per_km2: must be in [0, 1000]", false;
  if (!in(buildings_per_km2, 0, 20000))
    return *reason = "buildings_per_km2: must be in [0, 20000]", false;
  if (!in(trees_per_km2, 0, 200000)) return *reason = "trees_per_km2: must be in [0, 200000]", false;
  return true;
}

cv::Mat MakeProceduralGround(const ProceduralGroundOptions& o) {
  Rng rng(o.seed);
  cv::Mat img(o.height_px, o.width_px, CV_8UC3);
  PaintFields(&img, o, &rng);
  PaintRoads(&img, o, &rng);
  PaintBuildings(&img, o, &rng);
  PaintTrees(&img, o, &rng);
  // Multi-octave brightness noise from field scale (~40 m) to 2 px: unique texture at all scales.
  const cv::Mat noise = MultiOctaveNoise(o.width_px, o.height_px, 40.0 / o.gsd_m, &rng);
  for (int r = 0; r < img.rows; ++r) {
    cv::Vec3b* row = img.ptr<cv::Vec3b>(r);
    const float* n = noise.ptr<float>(r);
    for (int c = 0; c < img.cols; ++c) {
      const float gain = n[c] * 0.7f + 0.65f;
      for (int k = 0; k < 3; ++k) row[c][k] = cv::saturate_cast<uchar>(row[c][k] * gain);
    }
  }
  return img;
}

}  // namespace orthofuse
