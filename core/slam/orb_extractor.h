#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace orthofuse {

// ORB features for the monocular feature SLAM, in the manner of ORB-SLAM's ORBextractor but
// written on OpenCV: an image pyramid; per level a feature quota proportional to the level's
// area; FAST on a grid of cells (cells where nothing was found are retried with a lower
// threshold, and then with one from the cell's own contrast, so uniform fields still
// contribute); a quadtree that keeps the strongest corner
// of each node, so that features spread over the whole image; orientation by intensity
// centroid; rBRIEF descriptors (OpenCV's learned ORB pattern, via cv::ORB::compute).
//
//   OrbExtractor extractor(OrbOptions{});
//   FrameFeatures f = extractor.Extract(gray);              // gray: CV_8UC1, working resolution
//   std::vector<int> near = f.FeaturesInArea(480, 270, 20);  // keypoint indices within 20 px
//
// All pixel coordinates are in the working image (level 0), OpenCV pixel-centre convention.

struct OrbOptions {
  int num_features = 1500;      // per frame, over all levels, [100, 20000]
  int num_levels = 8;           // pyramid levels, [1, 16]
  double scale_factor = 1.2;    // between levels, (1, 2]
  int fast_threshold = 20;      // FAST threshold (intensity levels), [1, 255], then
  int min_fast_threshold = 7;   // retried per cell with this one where a cell found nothing, [1, fast_threshold]
  int cell_size_px = 32;        // grid cell for the spatial distribution (level pixels), [8, 256]
  double adaptive_contrast_ratio = 2.0;  // cells empty even at min_fast_threshold are tried once more
                                         // at threshold = cell stddev / this (used when in
                                         // [2, min_fast_threshold)): faint fields; [0, 100], 0 = off
  bool Check(std::string* reason) const;
};

// The features of one frame. A plain value: copyable; const members are thread-safe.
struct FrameFeatures {
  int width = 0, height = 0;            // working image size, pixels
  std::vector<cv::KeyPoint> keypoints;  // level-0 pixel coordinates; octave = level; angle set
                                        // (degrees, [0, 360)); size = patch size (31) * scale;
                                        // response = FAST score
  cv::Mat descriptors;                  // N x 32 CV_8U (rBRIEF), row i for keypoints[i]
  std::vector<double> level_scale;      // scale_factor^level, size num_levels
  std::vector<double> level_sigma2;     // level_scale^2 (variance factor for residuals)

  // Indices of keypoints within radius r (pixels, Euclidean: dx^2 + dy^2 <= r^2) of (x, y)
  // whose octave is in [min_level, max_level] (max_level < 0: no upper bound), in increasing
  // index order. Uses the grid built by BuildGrid(); O(points in the cells). When the grid is
  // stale (keypoints added or removed without BuildGrid) it falls back to a linear scan.
  std::vector<int> FeaturesInArea(double x, double y, double r, int min_level = 0,
                                  int max_level = -1) const;
  // The same into *out (cleared first; its capacity is reused: the matchers call this once
  // per query point).
  void FeaturesInArea(double x, double y, double r, int min_level, int max_level,
                      std::vector<int>* out) const;
  // Indices of keypoints within distance w of the segment from (ax, ay) to (bx, by) (a
  // capsule: the perpendicular distance inside the segment, the distance to the nearer end
  // beyond it), octave in [min_level, max_level] (max_level < 0: no upper bound), in
  // increasing index order, into *out (cleared first). Visits only the grid cells along the
  // segment (the epipolar search of triangulation).
  void FeaturesNearSegment(double ax, double ay, double bx, double by, double w, int min_level,
                           int max_level, std::vector<int>* out) const;
  // Builds the lookup grid over `keypoints`; Extract calls it; call again after editing
  // keypoints. Keypoints outside [0, width) x [0, height) are clamped into the border cells.
  void BuildGrid();

 private:
  static constexpr double kGridCellPx = 16.0;  // small against typical search radii (15-100 px)
  // A keypoint as the grid holds it: the cells' entries are contiguous (one cache line for
  // four keypoints), so that a lookup reads no cv::KeyPoint.
  struct GridEntry {
    float x, y;
    int octave;
    int index;
  };
  int grid_cols_ = 0, grid_rows_ = 0;
  size_t grid_num_points_ = 0;         // keypoints.size() when the grid was built
  std::vector<int> grid_start_;        // grid_rows_ * grid_cols_ + 1 offsets into grid_entries_
  std::vector<GridEntry> grid_entries_;  // by cell (row-major), then by index
};

class OrbExtractor {
 public:
  // Throws std::invalid_argument when `options` fail Check().
  explicit OrbExtractor(const OrbOptions& options);

  // gray: CV_8UC1 (CV_8UC3 BGR is converted). Deterministic: the same image gives the same
  // features. Thread-safe (const). An empty image or another type throws
  // std::invalid_argument; an image too small for a level simply contributes nothing there.
  FrameFeatures Extract(const cv::Mat& gray) const;

  const OrbOptions& options() const { return options_; }

 private:
  OrbOptions options_;
  std::vector<double> level_scale_;
  std::vector<int> level_quota_;  // features wanted per level, proportional to area
};

// Hamming distance of two 1x32 CV_8U rows (0..256); 256 when either is not such a row.
int DescriptorDistance(const cv::Mat& a, const cv::Mat& b);
// The same on raw 32-byte descriptors (the matchers' inner loop).
int HammingDistance32(const uchar* a, const uchar* b);

}  // namespace orthofuse
