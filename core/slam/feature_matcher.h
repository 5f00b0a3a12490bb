#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <string>
#include <utility>
#include <vector>

#include "core/slam/orb_extractor.h"

namespace orthofuse {

// Descriptor matching for the feature SLAM (ORB-SLAM's ORBmatcher, on FrameFeatures): a
// window search for initialisation, a projection search for tracking and a brute-force search
// for relocalisation. All matches are one-to-one. Pure functions: thread-safe.
//
//   std::vector<std::pair<int, int>> m = MatchInWindow(ref, cur, 100.0, MatchOptions());
//   for (auto [i, j] : m) { ref.keypoints[i] <-> cur.keypoints[j] }

struct MatchOptions {
  int max_distance = 50;          // Hamming, accept a best distance <= this (ORB-SLAM TH_LOW), [0, 256]
  double ratio = 0.9;             // best < ratio * second best (over distinct candidates), (0, 1]; 1 disables
  bool check_orientation = true;  // rotation-consistency histogram (30 bins, keep the 3 main);
                                  // only where both sides have angles (MatchInWindow)
  int max_level = -1;             // MatchInWindow: ref keypoints of octave <= this (-1: all levels)
  bool Check(std::string* reason) const;
};

// Initialisation matching: each ref keypoint of octave 0..max_level against the keypoints of
// `cur` within window_px (level-0 pixels) of the same pixel and of octave within one of the
// ref's. One-to-one (a cur keypoint claimed twice goes to the better distance). Returns
// (ref index, cur index) pairs in increasing ref index. Throws std::invalid_argument when the
// descriptors do not match the keypoints (N x 32 CV_8U) or the options fail Check().
std::vector<std::pair<int, int>> MatchInWindow(const FrameFeatures& ref, const FrameFeatures& cur,
                                               double window_px, const MatchOptions& options);

// Projection matching for tracking: query i has a predicted pixel (level 0), a descriptor (row
// i of query_descriptors, N x 32 CV_8U) and a predicted level; search cur within
// radius_px * level_scale[level] (levels level-1..level+1; levels clamped to cur's range).
// Returns for each query the cur index or -1; one-to-one (a cur keypoint claimed twice goes to
// the better distance). Non-finite predictions get -1. No orientation check (queries carry no
// angle). Throws std::invalid_argument when the sizes disagree.
std::vector<int> MatchByProjection(const std::vector<Eigen::Vector2d>& predicted_px,
                                   const std::vector<int>& predicted_level,
                                   const cv::Mat& query_descriptors, const FrameFeatures& cur,
                                   double radius_px, const MatchOptions& options);

// Brute force with the ratio test (relocalisation against a keyframe): (a index, b index)
// pairs in increasing a index, one-to-one (b claimed twice goes to the better distance). No
// orientation check (descriptors only). Throws std::invalid_argument on non-N x 32 CV_8U input.
std::vector<std::pair<int, int>> MatchBruteForce(const cv::Mat& descriptors_a, const cv::Mat& descriptors_b,
                                                 const MatchOptions& options);

// The orientation-consistency filter used by MatchInWindow, for callers that have angles:
// keeps the matches whose angle difference (degrees) falls in the 3 most populated of 30 bins
// (the 2nd and 3rd only when they hold at least 10 % of the 1st). Returns the kept positions
// into `angle_diff_deg`.
std::vector<int> RotationConsistent(const std::vector<float>& angle_diff_deg);

}  // namespace orthofuse
