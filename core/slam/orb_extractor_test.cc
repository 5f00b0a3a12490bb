#include "core/slam/orb_extractor.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <stdexcept>

#include "core/base/random.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

using testing::SyntheticImage;

// Number of features in each cell of an n x n grid over the image.
std::vector<int> CellCounts(const FrameFeatures& f, int n) {
  std::vector<int> counts(n * n, 0);
  for (const cv::KeyPoint& kp : f.keypoints) {
    const int i = std::clamp(static_cast<int>(kp.pt.x * n / f.width), 0, n - 1);
    const int j = std::clamp(static_cast<int>(kp.pt.y * n / f.height), 0, n - 1);
    ++counts[j * n + i];
  }
  return counts;
}

TEST(OrbExtractor, CountSpreadAndLayoutOnSyntheticImage) {
  const cv::Mat image = SyntheticImage(960, 540, 3);
  const OrbOptions options;
  const FrameFeatures f = OrbExtractor(options).Extract(image);
  EXPECT_EQ(f.width, 960);
  EXPECT_EQ(f.height, 540);
  EXPECT_NEAR(static_cast<double>(f.keypoints.size()), options.num_features, 0.1 * options.num_features);
  ASSERT_EQ(f.descriptors.rows, static_cast<int>(f.keypoints.size()));
  EXPECT_EQ(f.descriptors.cols, 32);
  EXPECT_EQ(f.descriptors.type(), CV_8U);
  ASSERT_EQ(f.level_scale.size(), 8u);
  EXPECT_NEAR(f.level_scale[3], 1.2 * 1.2 * 1.2, 1e-12);
  EXPECT_NEAR(f.level_sigma2[3], std::pow(1.2, 6), 1e-12);
  for (int c : CellCounts(f, 4)) EXPECT_GE(c, 20);
  std::vector<int> per_level(8, 0);
  for (const cv::KeyPoint& kp : f.keypoints) {
    ASSERT_GE(kp.octave, 0);
    ASSERT_LT(kp.octave, 8);
    ++per_level[kp.octave];
    EXPECT_GE(kp.angle, 0.f);
    EXPECT_LT(kp.angle, 360.f);
    EXPECT_NEAR(kp.size, 31 * f.level_scale[kp.octave], 1e-3);
    EXPECT_GE(kp.pt.x, 0.f);
    EXPECT_LT(kp.pt.x, 960.f);
    EXPECT_GE(kp.pt.y, 0.f);
    EXPECT_LT(kp.pt.y, 540.f);
  }
  // Quotas follow the level area: level 0 holds about (1 - 1/1.44) of the features.
  EXPECT_NEAR(per_level[0], 0.31 * options.num_features, 0.06 * options.num_features);
  EXPECT_GT(per_level[7], 0);
}

// Aerial tracking over uniform fields: a faint half (contrast / 4, where FAST finds almost
// nothing even at min_fast_threshold) beside a strong one still gets features in every cell,
// thanks to the contrast-adaptive retry.
TEST(OrbExtractor, FaintRegionsStillContribute) {
  cv::Mat image = SyntheticImage(960, 540, 8);
  cv::Mat faint = image(cv::Rect(480, 0, 480, 540));
  faint.convertTo(faint, CV_8U, 0.25, 96);
  auto faint_half = [](const FrameFeatures& f) {
    int n = 0;
    for (const cv::KeyPoint& kp : f.keypoints) n += kp.pt.x > 490;
    return n;
  };
  const FrameFeatures f = OrbExtractor(OrbOptions()).Extract(image);
  OrbOptions fixed_thresholds;
  fixed_thresholds.adaptive_contrast_ratio = 0;
  const FrameFeatures without = OrbExtractor(fixed_thresholds).Extract(image);
  std::printf("[ faint ] %d of %zu features in the faint half (%d of %zu without the adaptive retry)\n",
              faint_half(f), f.keypoints.size(), faint_half(without), without.keypoints.size());
  for (int c : CellCounts(f, 4)) EXPECT_GE(c, 10);
  EXPECT_GT(faint_half(f), 0.12 * f.keypoints.size());
  EXPECT_GT(faint_half(f), 2 * faint_half(without));
  // A frame that is all faint field: the full count, spread (fixed thresholds leave holes).
  cv::Mat all_faint = SyntheticImage(960, 540, 9);
  all_faint.convertTo(all_faint, CV_8U, 0.25, 96);
  const FrameFeatures g = OrbExtractor(OrbOptions()).Extract(all_faint);
  EXPECT_NEAR(static_cast<double>(g.keypoints.size()), 1500, 150);
  for (int c : CellCounts(g, 4)) EXPECT_GE(c, 30);
}

TEST(OrbExtractor, Deterministic) {
  const cv::Mat image = SyntheticImage(960, 540, 4);
  const OrbExtractor extractor{OrbOptions()};
  const FrameFeatures a = extractor.Extract(image);
  const FrameFeatures b = extractor.Extract(image.clone());
  ASSERT_EQ(a.keypoints.size(), b.keypoints.size());
  for (size_t i = 0; i < a.keypoints.size(); ++i) {
    EXPECT_EQ(a.keypoints[i].pt, b.keypoints[i].pt);
    EXPECT_EQ(a.keypoints[i].angle, b.keypoints[i].angle);
    EXPECT_EQ(a.keypoints[i].octave, b.keypoints[i].octave);
  }
  EXPECT_EQ(cv::norm(a.descriptors, b.descriptors, cv::NORM_HAMMING), 0.0);
}

TEST(OrbExtractor, FeaturesInAreaEqualsBruteForce) {
  FrameFeatures f = OrbExtractor(OrbOptions()).Extract(SyntheticImage(960, 540, 5));
  Rng rng(9);
  for (int trial = 0; trial < 300; ++trial) {
    const double x = rng.Uniform(-30, 990), y = rng.Uniform(-30, 570), r = rng.Uniform(0, 120);
    const int min_level = rng.Int(0, 3);
    const int max_level = rng.Int(-1, 7);
    std::vector<int> expected;
    for (int k = 0; k < static_cast<int>(f.keypoints.size()); ++k) {
      const cv::KeyPoint& kp = f.keypoints[k];
      if (kp.octave < min_level || (max_level >= 0 && kp.octave > max_level)) continue;
      const double dx = kp.pt.x - x, dy = kp.pt.y - y;
      if (dx * dx + dy * dy <= r * r) expected.push_back(k);
    }
    ASSERT_EQ(f.FeaturesInArea(x, y, r, min_level, max_level), expected) << x << " " << y << " " << r;
  }
  // Edited keypoints: after BuildGrid the grid follows; before it, the stale grid is not used.
  f.keypoints.resize(100);
  f.keypoints[0].pt = cv::Point2f(-4, 600);
  EXPECT_EQ(f.FeaturesInArea(-4, 600, 1).size(), 1u);
  f.BuildGrid();
  EXPECT_EQ(f.FeaturesInArea(-4, 600, 1).size(), 1u);
  EXPECT_TRUE(f.FeaturesInArea(100, 100, -1).empty());
}

TEST(OrbExtractor, FeaturesNearSegmentEqualsBruteForce) {
  const FrameFeatures f = OrbExtractor(OrbOptions()).Extract(SyntheticImage(960, 540, 5));
  Rng rng(11);
  std::vector<int> got;
  for (int trial = 0; trial < 400; ++trial) {
    const double ax = rng.Uniform(-60, 1020), ay = rng.Uniform(-60, 600);
    // Long and short segments, every direction, some horizontal, vertical or a point.
    double bx = ax + rng.Uniform(-500, 500), by = ay + rng.Uniform(-500, 500);
    if (trial % 10 == 0) by = ay;
    if (trial % 10 == 1) bx = ax;
    if (trial % 10 == 2) bx = ax, by = ay;
    const double w = rng.Uniform(0, 30);
    const int min_level = rng.Int(0, 3), max_level = rng.Int(-1, 7);
    std::vector<int> expected;
    const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy;
    for (int k = 0; k < static_cast<int>(f.keypoints.size()); ++k) {
      const cv::KeyPoint& kp = f.keypoints[k];
      if (kp.octave < min_level || (max_level >= 0 && kp.octave > max_level)) continue;
      const double t = len2 > 0 ? std::clamp(((kp.pt.x - ax) * dx + (kp.pt.y - ay) * dy) / len2, 0.0, 1.0) : 0.0;
      const double ex = kp.pt.x - (ax + t * dx), ey = kp.pt.y - (ay + t * dy);
      if (ex * ex + ey * ey <= w * w) expected.push_back(k);
    }
    f.FeaturesNearSegment(ax, ay, bx, by, w, min_level, max_level, &got);
    ASSERT_EQ(got, expected) << ax << " " << ay << " " << bx << " " << by << " " << w;
  }
}

TEST(OrbExtractor, UniformImageWithSmallPatch) {
  cv::Mat image(540, 960, CV_8U, cv::Scalar(90));
  const cv::Mat texture = SyntheticImage(120, 100, 6);
  texture.copyTo(image(cv::Rect(400, 200, 120, 100)));
  const FrameFeatures f = OrbExtractor(OrbOptions()).Extract(image);
  ASSERT_GT(f.keypoints.size(), 30u);
  EXPECT_LT(f.keypoints.size(), 1500u);
  EXPECT_EQ(f.descriptors.rows, static_cast<int>(f.keypoints.size()));
  for (const cv::KeyPoint& kp : f.keypoints) {
    // Corners only where the texture is (its border is a corner too).
    EXPECT_GT(kp.pt.x, 380);
    EXPECT_LT(kp.pt.x, 540);
    EXPECT_GT(kp.pt.y, 180);
    EXPECT_LT(kp.pt.y, 320);
  }
  const FrameFeatures blank = OrbExtractor(OrbOptions()).Extract(cv::Mat(540, 960, CV_8U, cv::Scalar(0)));
  EXPECT_TRUE(blank.keypoints.empty());
  EXPECT_EQ(blank.descriptors.rows, 0);
  EXPECT_TRUE(blank.FeaturesInArea(10, 10, 50).empty());
  // Tiny images: no crash, nothing or little found.
  EXPECT_NO_THROW(OrbExtractor(OrbOptions()).Extract(cv::Mat(20, 30, CV_8U, cv::Scalar(5))));
  EXPECT_NO_THROW(OrbExtractor(OrbOptions()).Extract(SyntheticImage(64, 48, 2)));
}

TEST(OrbExtractor, RejectsBadInput) {
  EXPECT_THROW(OrbExtractor(OrbOptions()).Extract(cv::Mat()), std::invalid_argument);
  EXPECT_THROW(OrbExtractor(OrbOptions()).Extract(cv::Mat(50, 50, CV_32F, cv::Scalar(0))), std::invalid_argument);
  cv::Mat color;
  cv::cvtColor(SyntheticImage(320, 240, 1), color, cv::COLOR_GRAY2BGR);
  EXPECT_GT(OrbExtractor(OrbOptions()).Extract(color).keypoints.size(), 100u);
  OrbOptions bad;
  bad.min_fast_threshold = 30;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_EQ(why, "min_fast_threshold: must be in [1, fast_threshold]");
  EXPECT_THROW(OrbExtractor{bad}, std::invalid_argument);
  bad = OrbOptions();
  bad.scale_factor = 1.0;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_EQ(DescriptorDistance(cv::Mat(1, 16, CV_8U), cv::Mat(1, 16, CV_8U)), 256);
  cv::Mat a(1, 32, CV_8U, cv::Scalar(0)), b(1, 32, CV_8U, cv::Scalar(0));
  b.at<uchar>(0, 5) = 0xFF;
  b.at<uchar>(0, 31) = 0x01;
  EXPECT_EQ(DescriptorDistance(a, b), 9);
}

// Prints the median extraction time of `image` (no assertion: speed belongs to benchmarks).
void ReportTiming(const cv::Mat& image, const char* what) {
  const OrbExtractor extractor{OrbOptions()};
  const int cv_threads = cv::getNumThreads();
  cv::setNumThreads(1);  // the target is per core
  // Thread CPU time as well as wall time: on a loaded machine the wall clock mostly measures
  // the other processes.
  auto cpu_ms = [] {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
  };
  std::vector<double> ms, cpu;
  size_t n = 0;
  for (int run = 0; run < 50; ++run) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = cpu_ms();
    n = extractor.Extract(image).keypoints.size();
    cpu.push_back(cpu_ms() - c0);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  cv::setNumThreads(cv_threads);
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  std::printf("[ orb timing ] %s %dx%d, %zu features, 1 thread, 50 runs: wall median %.2f ms (min %.2f), "
              "cpu median %.2f ms (min %.2f)\n", what, image.cols, image.rows, n, ms[25], ms[0], cpu[25], cpu[0]);
}

TEST(OrbExtractor, TimingReport) { ReportTiming(SyntheticImage(960, 540, 7), "synthetic"); }

TEST(OrbExtractor, RealPhantom3VillageFrames) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::filesystem::path dir = std::filesystem::path(data) / "phantom3-village" / "rgb";
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string ext = entry.path().extension().string();
    if (ext == ".jpg" || ext == ".JPG" || ext == ".png" || ext == ".PNG") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 3u);
  const OrbExtractor extractor{OrbOptions()};
  for (size_t i : {size_t{0}, files.size() / 2, files.size() - 1}) {
    cv::Mat gray = cv::imread(files[i].string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(gray.empty()) << files[i];
    const double s = 960.0 / std::max(gray.cols, gray.rows);
    cv::resize(gray, gray, cv::Size(), s, s, cv::INTER_AREA);
    const FrameFeatures f = extractor.Extract(gray);
    EXPECT_GE(f.keypoints.size(), 1000u) << files[i];
    const std::vector<int> counts = CellCounts(f, 4);
    for (int c : counts) EXPECT_GE(c, 10) << files[i];
    if (i == 0) ReportTiming(gray, "phantom3-village");
  }
}

}  // namespace
}  // namespace orthofuse
