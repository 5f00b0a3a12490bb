#pragma once

// The wide stage of the time sync (issue 19): the GPS-video offset searched over every value
// for which the video's span overlaps the GPS log's, from the shape of the track alone. The
// SLAM map's scale and rotation are unknown, so each offset is scored by the best similarity
// of the keyframe trajectory onto the GPS track: both resampled on one step (the GPS by a
// per-axis running median, robust to outlier fixes), then for every lag the closed-form
// Umeyama fit with scale over the overlap, in one pass of running sums. The score is the
// fraction of the GPS track's own variance (over the overlap) that the fit leaves
// unexplained: 0 for a perfect match, ~1 when the GPS sits still (a hovering or parked
// drone) or moves unlike the video. The best few local minima ("peaks") are handed to the
// fine Umeyama grid and the Ceres fit of TimeSync::Estimate.
//
//   OffsetSearchInput in;            // times on the "t_base" clock of time_sync_estimate.cc
//   in.maps = {...};  in.gps_t_s = ...;  in.gps_p = ...;  in.lo_s = ...;  in.hi_s = ...;
//   const OffsetSearchResult r = WideOffsetSearch(in, OffsetSearchOptions());
//   for (const OffsetPeak& p : r.peaks) ...   // best first
//
// Cost: lags x video samples x (a 3x3 sum), plus one 3x3 SVD per lag; an hour-long log
// against a 90 s video at 0.5 s is 7380 lags x 180 samples, a few ms. Thread-safe (pure).

#include <Eigen/Core>

#include <functional>
#include <string>
#include <vector>

namespace orthofuse {

struct OffsetSearchOptions {
  double step_s = 0.5;          // resampling step of both tracks and of the lags, s, > 0
  double gps_median_s = 1.0;    // GPS resampled by the per-axis median of fixes within +- this, s, > 0
  int max_video_samples = 2000;  // longer videos use a coarser step (span / this), >= 10
  int max_peaks = 5;            // local minima handed on, best first, >= 1
  double peak_separation_s = 5.0;  // minima closer than this are one peak, s, >= 0
  // A lag competes only when it pairs at least this fraction of the samples of the
  // best-paired lag (an offset sliding the video off the log must not win on a few points),
  // in (0, 1].
  double min_overlap_fraction = 0.5;

  // True when every field is in range; otherwise false and *reason names the field.
  bool Check(std::string* reason) const;
};

// One SLAM map's trajectory: position (its own frame, any scale) at a time of the video clock
// (s, same origin as OffsetSearchInput::gps_t_s minus the offset), false where it has none.
struct OffsetSearchMap {
  double start_s = 0.0;  // first and last keyframe time, s
  double end_s = 0.0;
  std::function<bool(double t_s, Eigen::Vector3d* p)> position;
  // The keyframes' mean viewing direction in the map's frame; zero when unknown. When set, a
  // similarity that turns it above the horizon (the cameras looking at the sky) does not
  // count: over a flight at constant height the map turned upside down about a horizontal
  // axis fits as well as the right way up (a lawnmower shifted by one lane, mirrored).
  Eigen::Vector3d view_in_map = Eigen::Vector3d::Zero();
};

struct OffsetSearchInput {
  std::vector<OffsetSearchMap> maps;  // one Sim3 each, one offset for all
  std::vector<double> gps_t_s;        // usable fixes, ascending: t_v = gps_t_s - offset
  std::vector<Eigen::Vector3d> gps_p;  // their ENU positions, m
  double lo_s = 0.0;                  // offsets searched: [lo_s, hi_s], s
  double hi_s = 0.0;
};

struct OffsetPeak {
  double offset_s = 0.0;  // gps_t_s - t_v, s (on the lag grid)
  double misfit = 1.0;    // unexplained fraction of the GPS track's variance, [0, 1]
  int samples = 0;        // resampled video samples paired at this offset
};

struct OffsetSearchResult {
  double step_s = 0.0;     // resampling step used, s
  int lags = 0;            // offsets scored
  int video_samples = 0;   // resampled video samples with a position
  int gps_samples = 0;     // resampled GPS samples with a fix nearby
  double seconds = 0.0;    // CPU time of the search (this thread), s
  std::vector<OffsetPeak> peaks;  // best (lowest misfit) first, at most max_peaks
  // Misfit of every lag (NaN where it does not compete), from lo_s on step_s; for tests and
  // plots.
  std::vector<double> misfit;
  double first_offset_s = 0.0;  // offset of misfit[0]
  std::string BriefReport() const;
};

// CPU time of the calling thread, s (what the sync's timings report: on a shared machine
// wall time measures the other processes too).
double ThreadCpuSeconds();

// Scores every offset in [in.lo_s, in.hi_s]; no peak when the tracks cannot overlap.
OffsetSearchResult WideOffsetSearch(const OffsetSearchInput& in, const OffsetSearchOptions& options);

}  // namespace orthofuse
