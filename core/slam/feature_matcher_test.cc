#include "core/slam/feature_matcher.h"

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <set>
#include <stdexcept>

#include "core/base/random.h"

#include "tests/testing.h"

namespace orthofuse {
namespace {

using testing::SyntheticImage;

// A reference frame and a copy warped by a known small homography: rotation of 3 degrees
// about the image centre and a shift of 7 px (5, 4.9).
class WarpedPair : public ::testing::Test {
 protected:
  void SetUp() override {
    const cv::Mat image = SyntheticImage(960, 540, 21);
    const double a = 3.0 * M_PI / 180.0, cx = 479.5, cy = 269.5;
    Eigen::Matrix3d to_centre, rot, back;
    to_centre << 1, 0, -cx, 0, 1, -cy, 0, 0, 1;
    rot << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
    back << 1, 0, cx + 5.0, 0, 1, cy + 4.9, 0, 0, 1;
    cur_from_ref_ = back * rot * to_centre;
    cv::Mat h(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) h.at<double>(r, c) = cur_from_ref_(r, c);
    cv::Mat warped;
    cv::warpPerspective(image, warped, h, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    const OrbExtractor extractor{OrbOptions()};
    ref_ = extractor.Extract(image);
    cur_ = extractor.Extract(warped);
  }

  Eigen::Vector2d Truth(int ref_index) const {
    const cv::Point2f& p = ref_.keypoints[ref_index].pt;
    return (cur_from_ref_ * Eigen::Vector3d(p.x, p.y, 1.0)).hnormalized();
  }
  double Error(int ref_index, int cur_index) const {
    const cv::Point2f& q = cur_.keypoints[cur_index].pt;
    return (Truth(ref_index) - Eigen::Vector2d(q.x, q.y)).norm();
  }
  // Fraction of matches within 2 px of the truth; also checks one-to-one.
  double CorrectFraction(const std::vector<std::pair<int, int>>& matches) const {
    std::set<int> refs, curs;
    int correct = 0;
    for (auto [i, j] : matches) {
      EXPECT_TRUE(refs.insert(i).second) << "ref " << i << " matched twice";
      EXPECT_TRUE(curs.insert(j).second) << "cur " << j << " matched twice";
      if (Error(i, j) < 2.0) ++correct;
    }
    return matches.empty() ? 0.0 : static_cast<double>(correct) / matches.size();
  }

  Eigen::Matrix3d cur_from_ref_;
  FrameFeatures ref_, cur_;
};

TEST_F(WarpedPair, MatchInWindow) {
  const auto matches = MatchInWindow(ref_, cur_, 40.0, MatchOptions());
  const double correct = CorrectFraction(matches);
  std::printf("[ window ] %zu matches of %zu, %.1f %% correct\n", matches.size(), ref_.keypoints.size(), 100 * correct);
  EXPECT_GT(matches.size(), 500u);
  EXPECT_GE(correct, 0.9);
  // Only level 0 of ref when asked.
  MatchOptions level0;
  level0.max_level = 0;
  const auto matches0 = MatchInWindow(ref_, cur_, 40.0, level0);
  EXPECT_LT(matches0.size(), matches.size());
  for (auto [i, j] : matches0) EXPECT_EQ(ref_.keypoints[i].octave, 0);
  // Too small a window finds almost nothing correct beyond what moved less than it.
  EXPECT_LT(MatchInWindow(ref_, cur_, 3.0, MatchOptions()).size(), matches.size() / 4);
}

TEST_F(WarpedPair, MatchByProjection) {
  Rng rng(5);
  std::vector<Eigen::Vector2d> predicted;
  std::vector<int> levels;
  for (int i = 0; i < static_cast<int>(ref_.keypoints.size()); ++i) {
    predicted.push_back(Truth(i) + Eigen::Vector2d(rng.Gaussian(1.0), rng.Gaussian(1.0)));
    levels.push_back(ref_.keypoints[i].octave);
  }
  const std::vector<int> found = MatchByProjection(predicted, levels, ref_.descriptors, cur_, 6.0, MatchOptions());
  ASSERT_EQ(found.size(), predicted.size());
  std::vector<std::pair<int, int>> matches;
  for (int i = 0; i < static_cast<int>(found.size()); ++i) {
    if (found[i] >= 0) matches.emplace_back(i, found[i]);
  }
  const double correct = CorrectFraction(matches);
  std::printf("[ projection ] %zu matches of %zu, %.1f %% correct\n", matches.size(), predicted.size(), 100 * correct);
  EXPECT_GT(matches.size(), 500u);  // ~60 % of the keypoints repeat within 2 px under this warp
  EXPECT_GE(correct, 0.9);
  // A non-finite prediction gets no match; sizes must agree.
  predicted[0] = Eigen::Vector2d(NAN, 3);
  EXPECT_EQ(MatchByProjection(predicted, levels, ref_.descriptors, cur_, 6.0, MatchOptions())[0], -1);
  levels.pop_back();
  EXPECT_THROW(MatchByProjection(predicted, levels, ref_.descriptors, cur_, 6.0, MatchOptions()),
               std::invalid_argument);
}

TEST_F(WarpedPair, MatchBruteForce) {
  const auto matches = MatchBruteForce(ref_.descriptors, cur_.descriptors, MatchOptions());
  const double correct = CorrectFraction(matches);
  std::printf("[ brute force ] %zu matches of %zu, %.1f %% correct\n", matches.size(), ref_.keypoints.size(),
              100 * correct);
  EXPECT_GT(matches.size(), 500u);
  EXPECT_GE(correct, 0.9);
}

TEST(FeatureMatcher, RotationHistogramKeepsTheMainBins) {
  std::vector<float> diff;
  for (int i = 0; i < 100; ++i) diff.push_back(3.0f + 0.01f * i);  // bin 0
  for (int i = 0; i < 20; ++i) diff.push_back(-2.0f);               // bin 29 (358 deg)
  for (int i = 0; i < 5; ++i) diff.push_back(180.0f);              // a lone outlier group
  for (int i = 0; i < 12; ++i) diff.push_back(100.0f);
  const std::vector<int> kept = RotationConsistent(diff);
  EXPECT_EQ(kept.size(), 132u);  // 100 + 20 + 12: the three largest bins, each >= 10 % of the top
  for (int k : kept) EXPECT_NE(diff[k], 180.0f);
  EXPECT_TRUE(RotationConsistent({}).empty());
}

TEST(FeatureMatcher, BadInputAndOptions) {
  MatchOptions bad;
  bad.ratio = 0;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_EQ(why, "ratio: must be in (0, 1]");
  const FrameFeatures empty;
  EXPECT_TRUE(MatchInWindow(empty, empty, 50, MatchOptions()).empty());
  EXPECT_TRUE(MatchBruteForce(cv::Mat(), cv::Mat(), MatchOptions()).empty());
  EXPECT_THROW(MatchBruteForce(cv::Mat(3, 16, CV_8U), cv::Mat(3, 32, CV_8U), MatchOptions()), std::invalid_argument);
  EXPECT_THROW(MatchInWindow(empty, empty, 50, bad), std::invalid_argument);
  FrameFeatures broken;
  broken.keypoints.resize(3);
  EXPECT_THROW(MatchInWindow(broken, empty, 50, MatchOptions()), std::invalid_argument);
  // Identical descriptors: each finds itself (distance 0) one-to-one.
  cv::Mat d(50, 32, CV_8U);
  cv::randu(d, 0, 256);
  const auto self = MatchBruteForce(d, d, MatchOptions());
  ASSERT_EQ(self.size(), 50u);
  for (auto [a, b] : self) EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace orthofuse
