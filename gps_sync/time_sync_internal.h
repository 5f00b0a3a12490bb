#pragma once

// Internals of TimeSync::Estimate shared by time_sync_estimate.cc (the fine fit) and
// time_sync_coarse.cc (the coarse searches). Not a public API.

#include <Eigen/Core>

#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/base/time.h"
#include "core/geometry/sim3.h"
#include "gps_sync/gps_track.h"
#include "gps_sync/offset_search.h"
#include "gps_sync/time_sync.h"

namespace orthofuse {
namespace time_sync_internal {

// Fewer pairs than this in a map: the map is not fitted at that offset.
constexpr int kMinPairsPerMap = 6;

// One SLAM map's keyframe trajectory on the video clock (seconds from the earliest keyframe).
struct MapTrack {
  int map_id = 0;
  HermiteTrack track;
  std::vector<Eigen::Vector3d> positions;
  std::vector<TimestampNs> t_v_ns;
  std::vector<Eigen::Vector3d> axes;  // unit viewing directions of the keyframes that have one
  double nadir_inv_sigma = 0.0;       // > 0: the nadir prior holds this map's tilt (1 / rad)
  // Keyframes (nearly) on a line: the rotation about it comes from the nadir prior alone
  // (`axes`), and the coarse fit is LineSimFit instead of Umeyama.
  bool collinear = false;
};

// The fit of the maps to the fixes at one offset dt (from the search centre).
struct Candidate {
  double dt = 0.0;
  double score = std::numeric_limits<double>::infinity();  // mean truncated squared residual, m^2
  // Mean of the lowest 90 % of the squared residuals, m^2: not truncated (the truncated
  // score is at most outlier_gate_m^2, so a wrong offset looks at most ~4x worse than the
  // right one under 2 m / 4 m noise), robust to 10 % outliers.
  double trimmed = std::numeric_limits<double>::infinity();
  double spread = 0.0;  // mean squared distance of the paired fixes from their map's mean, m^2
  int pairs = 0;
  // Fraction of the maps' time span that falls within the GPS log's span at this offset
  // (outages inside the log count as covered); set by SearchWide.
  double coverage = 1.0;
  std::map<int, Sim3d> sims;  // by map index
  // trimmed / spread: the fraction of the GPS track's variance the fit leaves unexplained
  // (comparable between offsets far apart; ~1 where the GPS sits still).
  double RelativeMisfit() const { return spread > 0.0 ? trimmed / spread : 1.0; }
};

// The map (index) and local position of the trajectory at t; also requires the curve at
// t +- margin so that the fine fit may move t.
bool Lookup(const std::vector<MapTrack>& maps, double t_s, double margin_s, int* map,
            Eigen::Vector3d* p_local);

// Every fix paired with the maps at t_base - dt, one robust similarity per map; a map whose
// similarity would turn its cameras to look above the horizon (MapTrack::axes) is left out.
Candidate EvaluateOffset(double dt, const std::vector<MapTrack>& maps,
                         const std::vector<GpsSample>& samples, const std::vector<double>& t_base,
                         double gate_m);

// The grid over centre_dt +- half_window_s (step coarse_step_s, kept in [lo, hi]), then a grid
// ten times finer around the best; the single offset 0 when t_vg is known.
Candidate CoarseSearch(const std::vector<MapTrack>& maps, const std::vector<GpsSample>& samples,
                       const std::vector<double>& t_base, const TimeSyncOptions& options,
                       double centre_dt, double half_window_s, double lo, double hi);

// What a wide search found (SearchWide).
struct WideOutcome {
  Candidate best;          // sims empty: nothing fits
  bool ambiguous = false;  // several offsets fit about equally and no prior told them apart
  double lo = 0.0, hi = 0.0;  // offsets searched (from the centre), s
  double seconds = 0.0;    // CPU time (this thread), s
  std::string note;        // what it found, for Georeference::status
};

// The wide search (offset_search.h) over [lo, hi] intersected with every offset at which the
// keyframes overlap the usable fixes, each peak refined by CoarseSearch, the best kept (the
// prior, offset from the centre, picks among offsets the data cannot tell apart).
WideOutcome SearchWide(const std::vector<MapTrack>& maps, const GpsTrack& track,
                       const std::vector<double>& t_base, const TimeSyncOptions& options, double lo,
                       double hi, std::optional<double> prior_dt);

// The coarse stage of one estimate: t_vg known: the single offset 0; `local_dt`: the grid
// around it (+- local_search_s); window search: the grid over [lo, hi]; else SearchWide over
// [lo, hi]. Offsets from the search centre, s.
WideOutcome CoarseStage(const std::vector<MapTrack>& maps, const GpsTrack& track,
                        const std::vector<double>& t_base, const TimeSyncOptions& options,
                        std::optional<double> local_dt, double lo, double hi,
                        std::optional<double> prior_dt);

// A similarity onto `dst` for collinear `src` (a straight flight): scale and direction from
// the line, the rotation about it from `down_in_src` (the mean viewing direction, local frame)
// turned to straight down. Robust like RobustUmeyama; *score the same truncated mean.
bool LineSimFit(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                const Eigen::Vector3d& down_in_src, double gate_m, Sim3d* dst_from_src,
                double* score);

}  // namespace time_sync_internal
}  // namespace orthofuse
