#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/base/config.h"
#include "core/geometry/sim3.h"
#include "core/base/time.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_fix.h"
#include "gps_sync/gps_track.h"

namespace orthofuse {

// GPS-video time synchronisation and georeferencing (docs/gps_sync.md has the method and the
// measured accuracy). The SLAM's keyframes live in an arbitrary-scale local frame on the
// video clock t_v; the GPS log is on the GPS clock t_g = t_v + t_vg. TimeSync estimates the
// offset t_vg and, per SLAM map, the Sim3 enu_from_local, coarse to fine:
//   coarse: over a grid of t_vg in [-w, +w] around the search centre, a robust Umeyama fit of
//           the keyframe trajectory (interpolated at each fix's t_g - t_vg) to the fixes;
//   fine:   Ceres over t_vg and the Sim3s, one residual per fix
//           L_i^-1 (p_gps_i - S * P_map(t_g_i - t_vg)), P_map a cubic Hermite curve through
//           the keyframes (jets through it: the t_vg Jacobian is the map's velocity),
//           Cauchy loss, chi2 + distance gate on outlier fixes, two rounds;
//   then the 1-sigma of t_vg from ceres::Covariance and its observability (variance
//   inflation of t_vg against the Sim3 parameters).
// Re-estimated every N keyframes; a new estimate is published only when its residual is
// good AND it moves the keyframe centres by more than a threshold, and a published correction
// is blended in over a few keyframes.
//
//   TimeSync sync(log.fixes, enu, TimeSyncOptions());
//   for (each new keyframe) {
//     sync.AddKeyframe({kf.id, kf.t_v_ns, kf.centre_in_local, map_id});
//     if (sync.Update()) LOG(INFO) << sync.published().BriefReport();
//     Sim3d enu_from_local = sync.CurrentEnuFromLocal(map_id);
//   }
//
// Not thread-safe: one thread (the georeferencing stage) owns a TimeSync.

struct SyncKeyframe {
  int64_t id = 0;
  TimestampNs t_v_ns = 0;  // video clock
  Eigen::Vector3d position_in_local = Eigen::Vector3d::Zero();  // camera centre, SLAM frame
  int map_id = 0;  // SLAM maps restarted after a loss get a new id; each has its own Sim3
  // Viewing direction (camera +z), SLAM frame, for the nadir prior; zero when unknown.
  Eigen::Vector3d optical_axis_in_local = Eigen::Vector3d::Zero();
};

struct TimeSyncOptions {
  double search_window_s = 10.0;  // coarse search of t_vg over centre +- this, s, >= 0
  double coarse_step_s = 0.2;     // grid step of the coarse search, s, > 0 (then refined /10)
  // Once an estimate has found t_vg observable, the coarse search of the next ones looks only
  // this far around it, s, >= 0 (0: the whole window every time): the grid over the whole
  // window pairs every fix at 101 offsets, and on a long flight that grows with the square
  // of its length. The whole window is searched again every full_search_every estimates
  // (>= 1), and for the final one, so a wrong lock does not last.
  double local_search_s = 1.0;
  int full_search_every = 10;
  // Centre of the search, s. Unset: the median of (t_g - t_v) of fixes that carry a video
  // time (DJI SRT), else 0 (both clocks start together to within the window).
  std::optional<double> search_center_s;
  double default_hacc_m = 2.0;  // horizontal 1-sigma per axis when a fix reports none, m, > 0
  double default_vacc_m = 4.0;  // vertical 1-sigma when a fix reports none, m, > 0
  // A fix is rejected (and counted) when its residual exceeds this distance AND its
  // normalised squared residual exceeds chi2_gate, m, > 0.
  double outlier_gate_m = 10.0;
  double chi2_gate = 16.27;        // chi2(3 dof) 99.9 %; > 0
  double robust_loss_scale = 3.0;  // Cauchy scale on the normalised residual, > 0
  double max_gap_s = 3.0;  // no usable fix pair within this around t_j + t_vg: outage, s, > 0
  double max_keyframe_gap_s = 3.0;  // keyframes further apart: no map trajectory between, s
  int min_keyframes = 8;            // before the first estimate, >= 3
  int every_n_keyframes = 5;        // continuous re-estimation, >= 1
  double max_residual_rms_m = 10.0;  // gate 1: publish only when the fit is this good, m, > 0
  // ... and rejects at most this fraction of the fixes it pairs (a wrong offset fits the
  // straight legs and rejects the turns), in (0, 1].
  double max_rejected_fraction = 0.25;
  double min_map_change_m = 1.0;  // gate 2: ... and it moves some keyframe centre by more, m
  int smoothing_keyframes = 5;    // a published correction is blended in over this many, >= 0
  // t_vg is observable when its variance inflation against the Sim3 parameters (1 / (1 -
  // R^2) of the t_vg Jacobian column regressed on the others) is at most this, and ...
  double max_t_vg_vif = 30.0;
  double max_t_vg_sigma_s = 0.25;  // ... its 1-sigma at most this, s
  // Maps whose keyframes are (nearly) collinear are not fitted (the rotation about the line is
  // free): second / first singular value of the centred positions below this. On a straight
  // first lane the SLAM's noise alone gives 1e-3..1e-2, and the roll about the lane it then
  // "determines" (and a t_vg that trades against it) is arbitrary: the default flight's
  // `run` published t_vg -4.9 s, then +8.7 s (truth +2.5 s) and a mosaic rolled until cameras
  // were under the ground. 0.05 is a cross-track spread of ~3 m on a 220 m lane.
  double min_planarity = 0.05;
  // Nadir prior. The positions alone leave a map's tilt about its lanes to the GPS's vertical
  // noise over the distance between lanes (the default flight: 0.48 deg, 0.8 m on the ground
  // from 100 m). A mapping camera on a stabilised gimbal looks straight down to about this,
  // 1-sigma per keyframe, deg (0: no prior); with it, the mean of the keyframes' viewing
  // directions holds the tilt. It is used for a map only when, under the GPS alone, that
  // mean is within 3 sigma (the GPS fit's tilt uncertainty and the prior's) of straight
  // down: an oblique or pitched camera keeps the GPS's tilt. >= 0.
  double nadir_sigma_deg = 1.0;
  std::optional<double> known_t_vg_s;  // photo folders: each photo carries its fix, t_vg = 0
  int max_iterations = 50;             // Ceres iterations per round, >= 1

  // True when every field is in range; otherwise false and *reason names the field.
  bool Check(std::string* reason) const;
  GpsTrackOptions TrackOptions() const;
};

// Reads the `sync` YAML section (search_window_s, default_hacc_m, default_vacc_m,
// outlier_gate_m, nadir_sigma_deg; the other fields keep their values) and validates it.
void LoadTimeSyncOptions(const ConfigNode& section, TimeSyncOptions* options);

struct Georeference {
  bool valid = false;
  int64_t version = 0;  // increments at each publication (0: nothing published yet)
  double t_vg_s = 0.0;  // t_g = t_v + t_vg, seconds
  // 1-sigma of t_vg, s. NaN when t_vg is not observable (then t_vg_s is the prior, not an
  // estimate); 0 when known.
  double t_vg_sigma_s = 0.0;
  // false: straight flight at constant speed, constant-speed circle, hover...: the offset
  // cannot be told from a Sim3 change; t_vg_s is then kept at the prior.
  bool t_vg_observable = false;
  bool t_vg_known = false;      // from TimeSyncOptions::known_t_vg_s
  double t_vg_vif = 0.0;        // variance inflation of t_vg (observability measure)
  std::map<int, Sim3d> enu_from_local;  // per SLAM map id
  double residual_rms_m = 0.0;  // RMS of the inlier fixes' residuals, metres (the axes used)
  std::string vertical;         // heights used: "absolute", "relative", "none"
  int keyframes_used = 0;       // keyframes of fitted maps with a GPS value at t_v + t_vg
  int fixes_used = 0;           // inlier fixes in the fit
  int fixes_rejected = 0;       // fixes in the keyframes' time span rejected as outliers
  int keyframes_total = 0;      // keyframes known when estimated
  double map_change_m = 0.0;    // largest keyframe-centre move against the published one, m
  bool published = false;       // this estimate was published
  std::string status;           // why (not) published, or why the estimate failed
  std::string BriefReport() const;
};

class TimeSync {
 public:
  // `fixes` on the GPS clock (a GpsLog's); `enu` the session's ENU frame. Throws
  // std::invalid_argument when the options fail Check.
  TimeSync(std::vector<GpsFix> fixes, const LocalEnu& enu, const TimeSyncOptions& options);

  // More fixes (a live telemetry stream): merged into the log in time order, the track
  // rebuilt; the next estimate uses them. Fixes at a time already present are dropped.
  void AddFixes(const std::vector<GpsFix>& fixes);
  int64_t num_fixes() const { return static_cast<int64_t>(fixes_.size()); }

  // Keyframes are never removed: one the SLAM culls as redundant stays a sample of the
  // trajectory at its last pose (the map's curve is cut at gaps over max_keyframe_gap_s).
  void AddKeyframe(const SyncKeyframe& kf);     // a new keyframe (an existing id: updated)
  void UpdateKeyframe(const SyncKeyframe& kf);  // BA moved it (an unknown id: ignored)

  // Re-estimates when due (min_keyframes reached and every_n_keyframes added since the last
  // run) or when force; returns true when a new Georeference was published (both gates
  // passed). Every estimate is appended to history().
  bool Update(bool force = false);
  // The last estimate of a flight: runs now and publishes unless gate 1 (residual, rejected
  // fixes) fails. Gate 2 (map change) is skipped: it keeps small corrections from churning
  // the map during the flight, and after the last keyframe there is nothing to churn.
  bool UpdateFinal();

  const Georeference& published() const { return published_; }
  // The georeference to apply now for a map: published() except while a correction is being
  // blended in over the next smoothing_keyframes keyframes (Sim3 Interpolate). Identity
  // (with a warning) for a map that has none.
  Sim3d CurrentEnuFromLocal(int map_id) const;
  bool HasGeoreference(int map_id) const;
  // GPS position (ENU) and 3x3 covariance (m^2) at video time t_v + t_vg, for the BA term
  // and the SLAM's position predictor; false before a publication, in an outage or outside
  // the log. t_vg is the latest observable estimate that passed gate 1, even when gate 2
  // held its Sim3: gate 2 keeps small Sim3 changes from churning the mosaic, but an offset
  // that BA pulls the map toward also biases the next estimates toward itself (a 48 ms error
  // published from the first turn was held for 100 keyframes and ended at 37 ms). The
  // covariance adds the offset's own uncertainty along the track, sigma_t^2 v v^T (v: the
  // GPS secant over +-2 s).
  bool GpsAtVideoTime(TimestampNs t_v_ns, Eigen::Vector3d* p_in_enu,
                      Eigen::Matrix3d* covariance) const;
  // Every estimate, published or not (Georeference::published, ::status say why).
  const std::vector<Georeference>& history() const { return history_; }

  const GpsTrack& track() const { return track_; }
  const TimeSyncOptions& options() const { return options_; }
  const std::map<int64_t, SyncKeyframe>& keyframes() const { return keyframes_; }
  double search_center_s() const { return NsToSeconds(center_ns_); }
  const Geodetic& enu_origin() const { return enu_origin_; }

 private:
  bool UpdateNow(bool force, bool final);
  // `local`: the coarse search around the last observable t_vg (local_search_s).
  Georeference Estimate(bool local);
  double MapChange(const Georeference& candidate) const;
  void Publish(Georeference candidate);

  TimeSyncOptions options_;
  Geodetic enu_origin_;
  std::vector<GpsFix> fixes_;  // every fix, in time order (AddFixes rebuilds track_ from them)
  GpsTrack track_;
  TimestampNs center_ns_ = 0;
  std::map<int64_t, SyncKeyframe> keyframes_;
  int64_t keyframes_added_ = 0;  // AddKeyframe calls with a new id
  int64_t added_at_last_run_ = 0;
  bool ran_ = false;
  Georeference published_;
  TimestampNs published_t_vg_ns_ = 0;
  // The t_vg GpsAtVideoTime uses (see there) and its 1-sigma (NaN: unknown; 0: known).
  TimestampNs bundle_t_vg_ns_ = 0;
  double bundle_t_vg_sigma_s_ = 0.0;
  TimestampNs last_t_vg_ns_ = 0;  // t_vg of the latest estimate
  bool have_observable_ = false;      // some estimate found t_vg observable ...
  TimestampNs observable_t_vg_ns_ = 0;  // ... the latest such t_vg
  int local_searches_ = 0;            // estimates with a local search since the last full one
  struct Blend {
    Sim3d from;
    Sim3d to;
    int64_t start = 0;  // keyframes_added_ at publication
  };
  std::map<int, Blend> blends_;
  std::vector<Georeference> history_;
};

}  // namespace orthofuse
