#pragma once

// Which ground the mosaic already has: the union of the ground footprints (convex polygons,
// ENU x-y metres) of the keyframes blended so far, on a grid of square cells. `run` leaves
// a keyframe out of the mosaic when most of its footprint is covered already (a redundant
// view: consecutive keyframes of a video flight overlap by 90 % and more).
//
//   FootprintCoverage covered(/*cell_m=*/1.6);
//   if (covered.CoveredFraction(footprint) <= 0.8) { blend it; covered.Add(footprint); }
//
// Memory: one bit per cell, in blocks of 64 x 64 cells allocated where footprints are
// (phantom3-village, 7.7 km x ~280 m at 1.6 m cells: ~200 blocks, 100 KB).
// Thread-safety: none.

#include <cstdint>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

namespace orthofuse {

class FootprintCoverage {
 public:
  explicit FootprintCoverage(double cell_m);

  // Marks the cells whose centre lies inside the convex polygon `footprint` (any vertex
  // order; fewer than 3 vertices: nothing).
  void Add(const std::vector<cv::Point2f>& footprint);
  // Fraction of the cells inside `footprint` that are marked, [0, 1]; 0 for a footprint
  // smaller than a cell.
  double CoveredFraction(const std::vector<cv::Point2f>& footprint) const;
  double cell_m() const { return cell_m_; }

 private:
  static constexpr int kBlockBits = 6;  // 64 x 64 cells per block
  using Block = std::vector<uint64_t>;  // 64 rows of 64 bits
  // Calls visit(i, j) for every cell (i, j) whose centre is inside the polygon.
  template <typename Visit>
  void ForEachCell(const std::vector<cv::Point2f>& polygon, Visit visit) const;
  static int64_t BlockKey(int64_t bi, int64_t bj) { return (bi << 32) ^ (bj & 0xffffffff); }

  double cell_m_;
  std::unordered_map<int64_t, Block> blocks_;
};

}  // namespace orthofuse
