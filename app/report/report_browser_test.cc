// The report and the viewer in headless Chromium (skipped where /usr/bin/chromium is absent).
// ORTHOFUSE_SCREENSHOT_DIR=DIR keeps the screenshots there (docs/img/ holds the ones shown).
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>

#include "app/report/browser_check.h"
#include "app/report/report.h"
#include "app/report/report_fixture.h"
#include "app/report/session_server.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using testing::BodyAttribute;
using testing::ConsoleErrors;
using testing::kChromium;
using testing::RunChromium;

void KeepScreenshot(const std::string& png, const std::string& name) {
  if (const char* keep = std::getenv("ORTHOFUSE_SCREENSHOT_DIR")) fs::copy_file(png, fs::path(keep) / name, fs::copy_options::overwrite_existing);
}

TEST(ReportBrowser, ReportHasEverySectionAndDrawsEveryChart) {
  if (!fs::exists(kChromium)) GTEST_SKIP() << kChromium << " is absent: headless browser test skipped";
  const std::string work = testing::MakeTempDir("browser");
  const std::string dir = testing::WriteFixtureSession(work + "/session", true);
  const ReportSummary r = WriteReport(dir);
  std::string console;
  const std::string dom = RunChromium("file://" + fs::absolute(dir).string() + "/report.html", "--dump-dom", work, &console);
  ASSERT_FALSE(dom.empty()) << console;
  EXPECT_EQ(BodyAttribute(dom, "data-errors"), "0") << console;
  EXPECT_EQ(BodyAttribute(dom, "data-charts-total"), std::to_string(r.charts));
  EXPECT_EQ(BodyAttribute(dom, "data-charts-drawn"), std::to_string(r.charts)) << "every canvas has painted pixels";
  for (const std::string& id : r.sections) EXPECT_NE(dom.find("data-section=\"" + id + "\""), std::string::npos) << id;
  EXPECT_TRUE(ConsoleErrors(console).empty()) << ConsoleErrors(console)[0];
  RunChromium("file://" + fs::absolute(dir).string() + "/report.html", "--screenshot=" + work + "/report.png", work, &console);
  const cv::Mat shot = cv::imread(work + "/report.png");
  ASSERT_FALSE(shot.empty()) << console;
  EXPECT_EQ(shot.cols, 1280);
  KeepScreenshot(work + "/report.png", "report.png");
}

// Fraction and mean column of the screenshot's pixels near a BGR colour.
std::pair<double, double> ColourShare(const cv::Mat& bgr, const cv::Vec3b& colour) {
  int64_t n = 0;
  double sum_x = 0;
  for (int r = 0; r < bgr.rows; ++r) {
    for (int c = 0; c < bgr.cols; ++c) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(r, c);
      if (std::abs(p[0] - colour[0]) + std::abs(p[1] - colour[1]) + std::abs(p[2] - colour[2]) < 40) {
        ++n;
        sum_x += c;
      }
    }
  }
  return {static_cast<double>(n) / (bgr.rows * bgr.cols), n ? sum_x / n : -1};
}

TEST(ReportBrowser, ViewerShowsTheMosaicFromServe) {
  if (!fs::exists(kChromium)) GTEST_SKIP() << kChromium << " is absent: headless browser test skipped";
  const std::string work = testing::MakeTempDir("viewer");
  const std::string dir = testing::WriteFixtureSession(work + "/session", false);
  WriteReport(dir);
  SessionServer server({dir, "127.0.0.1", 0});
  const std::string url = "http://127.0.0.1:" + std::to_string(server.Start()) + "/index.html";
  std::string console;
  const std::string dom = RunChromium(url, "--dump-dom", work, &console);
  EXPECT_EQ(BodyAttribute(dom, "data-ready"), "yes") << console;
  EXPECT_GT(std::atoi(BodyAttribute(dom, "data-tiles-loaded").c_str()), 0) << console;
  EXPECT_EQ(BodyAttribute(dom, "data-tile-errors"), "");
  EXPECT_TRUE(ConsoleErrors(console).empty()) << ConsoleErrors(console)[0];
  RunChromium(url, "--screenshot=" + work + "/viewer.png", work, &console);
  KeepScreenshot(work + "/viewer.png", "viewer.png");
  // The mosaic alone, against its overview: the same three colours west to east, in the same shares.
  RunChromium(url + "?only=mosaic", "--screenshot=" + work + "/mosaic.png", work, &console);
  server.Stop();
  const cv::Mat shot = cv::imread(work + "/mosaic.png", cv::IMREAD_COLOR);
  const cv::Mat overview = cv::imread(dir + "/report/overview.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(shot.empty()) << console;
  const cv::Vec3b red(0, 0, 255), green(0, 200, 0), blue(255, 0, 0);
  const auto [r_s, r_x] = ColourShare(shot, red);
  const auto [g_s, g_x] = ColourShare(shot, green);
  const auto [b_s, b_x] = ColourShare(shot, blue);
  EXPECT_GT(r_s + g_s + b_s, 0.15) << "the mosaic fills part of the view";
  EXPECT_LT(r_x, g_x);
  EXPECT_LT(g_x, b_x);
  const double o_r = ColourShare(overview, red).first, o_g = ColourShare(overview, green).first, o_b = ColourShare(overview, blue).first;
  const double total = r_s + g_s + b_s, o_total = o_r + o_g + o_b;
  EXPECT_NEAR(r_s / total, o_r / o_total, 0.05);
  EXPECT_NEAR(g_s / total, o_g / o_total, 0.05);
  EXPECT_NEAR(b_s / total, o_b / o_total, 0.05);
}

}  // namespace
}  // namespace orthofuse
