#include "app/sim/procedural_ground.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdlib>

namespace orthofuse {
namespace {

ProceduralGroundOptions Small(uint64_t seed) {
  ProceduralGroundOptions o;
  o.width_px = 1024;
  o.height_px = 768;
  o.gsd_m = 0.2;
  o.seed = seed;
  return o;
}

TEST(ProceduralGround, DeterministicFromSeed) {
  const cv::Mat a = MakeProceduralGround(Small(7));
  const cv::Mat b = MakeProceduralGround(Small(7));
  const cv::Mat c = MakeProceduralGround(Small(8));
  ASSERT_EQ(a.type(), CV_8UC3);
  EXPECT_EQ(a.size(), cv::Size(1024, 768));
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_L1) / a.total(), 10.0);  // another seed, another world
  if (const char* dump = std::getenv("ORTHOFUSE_DUMP_GROUND")) cv::imwrite(dump, a);
}

// Every scale from 1 px to 1/16 of the image has texture a tracker can use: the mean gradient
// magnitude at each pyramid level stays well above what sensor noise would give (~1 DN).
TEST(ProceduralGround, TexturedAtEveryScale) {
  cv::Mat level;
  cv::cvtColor(MakeProceduralGround(Small(3)), level, cv::COLOR_BGR2GRAY);
  for (int l = 0; l < 5; ++l) {
    cv::Mat gx, gy, mag;
    cv::Sobel(level, gx, CV_32F, 1, 0);
    cv::Sobel(level, gy, CV_32F, 0, 1);
    cv::magnitude(gx, gy, mag);
    EXPECT_GT(cv::mean(mag)[0], 8.0) << "pyramid level " << l;
    cv::pyrDown(level, level);
  }
}

TEST(ProceduralGround, OptionsChecked) {
  ProceduralGroundOptions o;
  std::string reason;
  EXPECT_TRUE(o.Check(&reason));
  o.gsd_m = 0;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason, "gsd_m: must be > 0");
}

}  // namespace
}  // namespace orthofuse
