#pragma once

// Figures the report computes from a session's files (app/report/session_data.h): the
// coverage / overlap grid of the keyframe footprints, the keyframe rate, the tracking-state
// segments, and GPS residuals against the georeferenced keyframe track. Pure functions of
// their inputs; thread-safe.

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "app/report/session_data.h"

namespace orthofuse {

// How many footprints cover each cell of a grid in the session's map CRS (UTM of the first
// footprint vertex, or `epsg` when given).
struct CoverageGrid {
  int epsg = 0;
  double cell_m = 0;
  double x_min_m = 0, y_max_m = 0;  // top-left corner, map metres
  cv::Mat counts;                   // CV_16U, rows × cols: footprints covering each cell's centre
  std::vector<int64_t> histogram;   // histogram[n]: cells seen by exactly n footprints (n ≥ 1)
  double area_m2 = 0;               // cells seen by at least one footprint × cell area
  double mean_overlap = 0;          // mean count over covered cells
  int max_overlap = 0;
  // Area (m²) covered by at least n footprints.
  double AreaAtLeast(int n) const;
};

// The coverage of `footprints` on cells of `cell_m` (> 0; 0 = automatic: the longer side of
// the footprints' extent over 512, at least 0.25 m). epsg 0 = the UTM zone of the first vertex.
// An empty input gives an empty grid. Throws std::invalid_argument for an unsupported EPSG.
CoverageGrid ComputeCoverage(const std::vector<FootprintRow>& footprints, double cell_m, int epsg);

// The coverage as a BGRA picture: colour by count (1 → dark blue ... ≥ max_count → yellow,
// OpenCV's VIRIDIS), transparent where no footprint is; one grid cell per pixel.
cv::Mat CoverageImage(const CoverageGrid& grid, int max_count);

// The report's zero of video time: the first frame of frames.csv, else the first keyframe,
// else 0 (video clocks may count from the epoch: charts show seconds since this).
double VideoT0(const SessionData& s);

// Keyframes per bin of `bin_s` seconds of video time, from the first keyframe: {bin start s, count}.
std::vector<std::pair<double, int>> KeyframeRate(const std::vector<KeyframeRow>& keyframes, double bin_s);

// Runs of one tracking state over the frames, in video time.
struct StateSegment {
  std::string state;
  double t0_s = 0, t1_s = 0;  // first and last frame of the run
  int64_t frames = 0;
  int map_id = 0;
};
std::vector<StateSegment> StateSegments(const std::vector<FrameRow>& frames);

// Horizontal distance (m) from each fix to the keyframe track interpolated linearly at video
// time t_g − t_vg (fixes outside the track's time span, or in a gap over max_gap_s, get −1).
// Fills FixRow::residual_m where it is unknown; returns how many it filled.
int FillResiduals(const std::vector<KeyframeRow>& keyframes, double t_vg_s, double max_gap_s,
                  std::vector<FixRow>* fixes);

}  // namespace orthofuse
