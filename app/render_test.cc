// `orthofuse render` and `orthofuse view` as a user (or a nightly job) runs them: the built
// binary, no display.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "render/test_session.h"

namespace orthofuse {
namespace {

struct CliRun {
  int status;
  std::string out;  // stdout and stderr together
};

CliRun Orthofuse(const std::string& args) {
  const char* bin = std::getenv("ORTHOFUSE_BIN");
  EXPECT_NE(bin, nullptr) << "ORTHOFUSE_BIN is set by CTest";
  const std::string cmd = "env -u DISPLAY -u WAYLAND_DISPLAY " + std::string(bin ? bin : "orthofuse") + " " + args + " 2>&1";
  CliRun run{-1, ""};
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return run;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), pipe) != nullptr) run.out += buf.data();
  const int status = pclose(pipe);
  run.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

bool Has(const CliRun& r, const std::string& text) { return r.out.find(text) != std::string::npos; }

class RenderCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("render_cli");
    session_ = testing::MakeTestSession(dir_ + "/session", 1, {1, 19531, 201171}, 3, 2);
    const TileBoundsM& b = session_.bounds;
    testing::WriteKeyframesCsv(dir_ + "/session", {{b.x_min_m + 5, b.y_min_m + 5}, {b.x_max_m - 5, b.y_max_m - 5}});
  }
  std::string dir_;
  testing::TestSession session_;
};

TEST_F(RenderCli, WritesThePngWithoutADisplay) {
  CliRun r = Orthofuse("render " + dir_ + "/session --out " + dir_ + "/map.png");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(Has(r, "768x512")) << r.out;  // 3 x 2 tiles at the mosaic's own GSD
  const cv::Mat png = cv::imread(dir_ + "/map.png", cv::IMREAD_UNCHANGED);
  EXPECT_EQ(png.size(), cv::Size(768, 512));
  EXPECT_EQ(png.channels(), 3);

  r = Orthofuse("render " + dir_ + "/session --out " + dir_ + "/box.png --size 200x100 --overlays none "
                "--background 0,0,0,0 --bbox " + std::to_string(session_.bounds.x_min_m) + "," +
                std::to_string(session_.bounds.y_min_m) + "," + std::to_string(session_.bounds.x_min_m + 20) + "," +
                std::to_string(session_.bounds.y_min_m + 10));
  ASSERT_EQ(r.status, 0) << r.out;
  const cv::Mat box = cv::imread(dir_ + "/box.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(box.size(), cv::Size(200, 100));
  EXPECT_EQ(box.channels(), 4);  // a transparent background keeps the alpha
  // 0.1 m/px: exactly the source pixels 0..199 x (rows from the south edge) 0..99.
  const cv::Mat src = session_.mosaic(cv::Rect(0, session_.mosaic.rows - 100, 200, 100));
  EXPECT_GE(cv::PSNR(box, src), 40.0);
}

TEST_F(RenderCli, BadArgumentsAndFoldersAreOneLineAndExitTwo) {
  CliRun r = Orthofuse("render " + dir_ + " --out " + dir_ + "/x.png");
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(Has(r, "no mosaic tile")) << r.out;
  r = Orthofuse("render " + dir_ + "/session --out " + dir_ + "/x.png --bbox 1,2,3");
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(Has(r, "--bbox: expected 4 numbers")) << r.out;
  r = Orthofuse("render " + dir_ + "/session --out " + dir_ + "/x.png --overlays track,compass");
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(Has(r, "unknown overlay 'compass'")) << r.out;
  r = Orthofuse("render " + dir_ + "/session --out " + dir_ + "/x.png --size 10x10");
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(Has(r, "--size")) << r.out;
  r = Orthofuse("view " + dir_ + "/session --frames 1");
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(Has(r, "GLFW")) << r.out;  // no display: says so, does not crash
}

}  // namespace
}  // namespace orthofuse
