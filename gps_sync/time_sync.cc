#include "gps_sync/time_sync.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>

#include "core/base/median.h"

namespace orthofuse {

std::string Georeference::BriefReport() const {
  char buf[512];
  if (!valid) {
    std::snprintf(buf, sizeof(buf), "georeference: none (%s)", status.c_str());
    return buf;
  }
  char tvg[160];
  if (t_vg_known) {
    std::snprintf(tvg, sizeof(tvg), "t_vg %.3f s (known)", t_vg_s);
  } else if (t_vg_observable) {
    std::snprintf(tvg, sizeof(tvg), "t_vg %.4f +- %.4f s", t_vg_s, t_vg_sigma_s);
  } else {
    std::snprintf(tvg, sizeof(tvg), "t_vg %.3f s (prior; not observable, vif %.3g)", t_vg_s,
                  t_vg_vif);
  }
  std::snprintf(buf, sizeof(buf),
                "georeference v%lld: %s, %zu map(s), rms %.2f m, %d kf, %d fixes (%d rejected), "
                "vertical %s%s%s",
                static_cast<long long>(version), tvg, enu_from_local.size(), residual_rms_m,
                keyframes_used, fixes_used, fixes_rejected, vertical.c_str(),
                status.empty() ? "" : "; ", status.c_str());
  return buf;
}

bool TimeSyncOptions::Check(std::string* reason) const {
  auto fail = [reason](const std::string& field, const std::string& what, double v) {
    *reason = field + ": " + what + ", got " + std::to_string(v);
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!(std::isfinite(search_window_s) && search_window_s >= 0.0)) {
    return fail("search_window_s", "must be >= 0", search_window_s);
  }
  if (!positive(coarse_step_s)) return fail("coarse_step_s", "must be > 0", coarse_step_s);
  if (search_window_s / coarse_step_s > 1e5) {
    return fail("coarse_step_s", "too fine for the window (over 1e5 steps)", coarse_step_s);
  }
  if (!(std::isfinite(local_search_s) && local_search_s >= 0.0)) {
    return fail("local_search_s", "must be >= 0", local_search_s);
  }
  if (full_search_every < 1) return fail("full_search_every", "must be >= 1", full_search_every);
  if (!(std::isfinite(nadir_sigma_deg) && nadir_sigma_deg >= 0.0)) {
    return fail("nadir_sigma_deg", "must be >= 0", nadir_sigma_deg);
  }
  if (search_center_s && !std::isfinite(*search_center_s)) {
    return fail("search_center_s", "must be finite", *search_center_s);
  }
  if (!positive(default_hacc_m)) return fail("default_hacc_m", "must be > 0", default_hacc_m);
  if (!positive(default_vacc_m)) return fail("default_vacc_m", "must be > 0", default_vacc_m);
  if (!positive(outlier_gate_m)) return fail("outlier_gate_m", "must be > 0", outlier_gate_m);
  if (!positive(chi2_gate)) return fail("chi2_gate", "must be > 0", chi2_gate);
  if (!positive(robust_loss_scale)) {
    return fail("robust_loss_scale", "must be > 0", robust_loss_scale);
  }
  if (!positive(max_gap_s)) return fail("max_gap_s", "must be > 0", max_gap_s);
  if (!positive(max_keyframe_gap_s)) {
    return fail("max_keyframe_gap_s", "must be > 0", max_keyframe_gap_s);
  }
  if (min_keyframes < 3) return fail("min_keyframes", "must be >= 3", min_keyframes);
  if (every_n_keyframes < 1) return fail("every_n_keyframes", "must be >= 1", every_n_keyframes);
  if (!positive(max_residual_rms_m)) {
    return fail("max_residual_rms_m", "must be > 0", max_residual_rms_m);
  }
  if (!(max_rejected_fraction > 0.0 && max_rejected_fraction <= 1.0)) {
    return fail("max_rejected_fraction", "must be in (0, 1]", max_rejected_fraction);
  }
  if (!(std::isfinite(min_map_change_m) && min_map_change_m >= 0.0)) {
    return fail("min_map_change_m", "must be >= 0", min_map_change_m);
  }
  if (smoothing_keyframes < 0) {
    return fail("smoothing_keyframes", "must be >= 0", smoothing_keyframes);
  }
  if (!(std::isfinite(max_t_vg_vif) && max_t_vg_vif >= 1.0)) {
    return fail("max_t_vg_vif", "must be >= 1", max_t_vg_vif);
  }
  if (!positive(max_t_vg_sigma_s)) {
    return fail("max_t_vg_sigma_s", "must be > 0", max_t_vg_sigma_s);
  }
  if (!(std::isfinite(min_planarity) && min_planarity >= 0.0 && min_planarity < 1.0)) {
    return fail("min_planarity", "must be in [0, 1)", min_planarity);
  }
  if (known_t_vg_s && !std::isfinite(*known_t_vg_s)) {
    return fail("known_t_vg_s", "must be finite", *known_t_vg_s);
  }
  if (max_iterations < 1) return fail("max_iterations", "must be >= 1", max_iterations);
  return true;
}

GpsTrackOptions TimeSyncOptions::TrackOptions() const {
  GpsTrackOptions o;
  o.default_hacc_m = default_hacc_m;
  o.default_vacc_m = default_vacc_m;
  o.max_gap_s = max_gap_s;
  return o;
}

namespace {

TimeSyncOptions Checked(const TimeSyncOptions& options) {
  std::string reason;
  if (!options.Check(&reason)) throw std::invalid_argument("TimeSyncOptions: " + reason);
  return options;
}

}  // namespace

void LoadTimeSyncOptions(const ConfigNode& section, TimeSyncOptions* options) {
  section.Get("search_window_s", &options->search_window_s);
  section.Get("default_hacc_m", &options->default_hacc_m);
  section.Get("default_vacc_m", &options->default_vacc_m);
  section.Get("outlier_gate_m", &options->outlier_gate_m);
  section.Get("nadir_sigma_deg", &options->nadir_sigma_deg);
  section.Validate(*options);
}

TimeSync::TimeSync(std::vector<GpsFix> fixes, const LocalEnu& enu, const TimeSyncOptions& options)
    : options_(Checked(options)), enu_origin_(enu.origin()), fixes_(fixes),
      track_(fixes, enu, options_.TrackOptions()) {
  if (options_.known_t_vg_s) {
    center_ns_ = SecondsToNs(*options_.known_t_vg_s);
  } else if (options_.search_center_s) {
    center_ns_ = SecondsToNs(*options_.search_center_s);
  } else {
    // DJI SRT fixes carry their video time: the median offset seeds the search.
    std::vector<double> offsets;
    const TimestampNs t0 = fixes.empty() ? 0 : fixes.front().t_g_ns;
    for (const GpsFix& f : fixes) {
      if (f.t_v_ns) offsets.push_back(NsToSeconds(f.t_g_ns - t0 - *f.t_v_ns));
    }
    if (!offsets.empty()) center_ns_ = t0 + SecondsToNs(Median(offsets));
  }
  if (track_.num_dropped() > 0) {
    LOG(WARNING) << "TimeSync: " << track_.num_dropped() << " GPS fixes without a usable position";
  }
  LOG(INFO) << "TimeSync: " << track_.samples().size() << " fixes, heights "
            << ToString(track_.vertical()) << ", t_vg search centre "
            << FormatSeconds(center_ns_) << " s +- " << options_.search_window_s << " s";
}

void TimeSync::AddFixes(const std::vector<GpsFix>& fixes) {
  if (fixes.empty()) return;
  fixes_.insert(fixes_.end(), fixes.begin(), fixes.end());
  InputReport report;
  SortAndDeduplicate(&fixes_, &report);
  track_ = GpsTrack(fixes_, LocalEnu(enu_origin_), options_.TrackOptions());
}

void TimeSync::AddKeyframe(const SyncKeyframe& kf) {
  if (!kf.position_in_local.allFinite()) {
    LOG(WARNING) << "TimeSync: keyframe " << kf.id << " has a non-finite position; ignored";
    return;
  }
  if (keyframes_.count(kf.id) == 0) ++keyframes_added_;
  keyframes_[kf.id] = kf;
}

void TimeSync::UpdateKeyframe(const SyncKeyframe& kf) {
  auto it = keyframes_.find(kf.id);
  if (it == keyframes_.end() || !kf.position_in_local.allFinite()) return;
  it->second = kf;
}

bool TimeSync::HasGeoreference(int map_id) const {
  return published_.valid && published_.enu_from_local.count(map_id) > 0;
}

Sim3d TimeSync::CurrentEnuFromLocal(int map_id) const {
  const auto it = published_.enu_from_local.find(map_id);
  if (!published_.valid || it == published_.enu_from_local.end()) {
    LOG(WARNING) << "TimeSync: no georeference for map " << map_id << " yet; identity";
    return Sim3d();
  }
  const auto b = blends_.find(map_id);
  if (b == blends_.end() || options_.smoothing_keyframes == 0) return it->second;
  const int64_t n = keyframes_added_ - b->second.start;
  if (n >= options_.smoothing_keyframes) return it->second;
  return Interpolate(b->second.from, b->second.to,
                     static_cast<double>(n) / options_.smoothing_keyframes);
}

bool TimeSync::GpsAtVideoTime(TimestampNs t_v_ns, Eigen::Vector3d* p_in_enu,
                              Eigen::Matrix3d* covariance) const {
  if (!published_.valid) return false;
  const TimestampNs t_g = t_v_ns + bundle_t_vg_ns_;
  Eigen::Vector3d p;
  Eigen::Matrix3d c;
  if (!track_.PositionAt(t_g, &p) || !track_.CovarianceAt(t_g, &c)) return false;
  Eigen::Vector3d before, after;
  const TimestampNs half_base = SecondsToNs(2.0);
  if (std::isfinite(bundle_t_vg_sigma_s_) && bundle_t_vg_sigma_s_ > 0.0 &&
      track_.PositionAt(t_g - half_base, &before) && track_.PositionAt(t_g + half_base, &after)) {
    const Eigen::Vector3d v = 0.25 * (after - before);  // m/s
    c += bundle_t_vg_sigma_s_ * bundle_t_vg_sigma_s_ * v * v.transpose();
  }
  if (p_in_enu) *p_in_enu = p;
  if (covariance) *covariance = c;
  return true;
}

bool TimeSync::Update(bool force) { return UpdateNow(force, false); }

bool TimeSync::UpdateFinal() { return UpdateNow(true, true); }

bool TimeSync::UpdateNow(bool force, bool final) {
  const bool due = static_cast<int>(keyframes_.size()) >= options_.min_keyframes &&
                   (!ran_ || keyframes_added_ - added_at_last_run_ >= options_.every_n_keyframes);
  if (!force && !due) return false;
  ran_ = true;
  added_at_last_run_ = keyframes_added_;
  const bool local = !final && have_observable_ && options_.local_search_s > 0.0 &&
                     local_searches_ + 1 < options_.full_search_every;
  local_searches_ = local ? local_searches_ + 1 : 0;
  Georeference g = Estimate(local);
  g.keyframes_total = static_cast<int>(keyframes_.size());
  g.version = published_.version;
  char buf[160];
  if (!g.valid) {
    LOG(INFO) << "TimeSync: no estimate: " << g.status;
    history_.push_back(g);
    return false;
  }
  if (g.residual_rms_m > options_.max_residual_rms_m) {
    std::snprintf(buf, sizeof(buf), "held: residual rms %.2f m > %.2f m", g.residual_rms_m,
                  options_.max_residual_rms_m);
    g.status = buf + (g.status.empty() ? "" : "; " + g.status);
    history_.push_back(g);
    return false;
  }
  const int paired = g.fixes_used + g.fixes_rejected;
  if (g.fixes_rejected > options_.max_rejected_fraction * paired) {
    std::snprintf(buf, sizeof(buf), "held: %d of %d fixes rejected (> %.0f %%)", g.fixes_rejected,
                  paired, 100.0 * options_.max_rejected_fraction);
    g.status = buf + (g.status.empty() ? "" : "; " + g.status);
    history_.push_back(g);
    LOG(WARNING) << "TimeSync: " << g.status;
    return false;
  }
  g.map_change_m = MapChange(g);
  if (published_.valid && g.t_vg_observable && !g.t_vg_known) {  // gate 1 passed
    bundle_t_vg_ns_ = last_t_vg_ns_;
    bundle_t_vg_sigma_s_ = g.t_vg_sigma_s;
  }
  if (!final && published_.valid && g.map_change_m <= options_.min_map_change_m) {
    std::snprintf(buf, sizeof(buf), "held: map change %.3f m <= %.3f m", g.map_change_m,
                  options_.min_map_change_m);
    g.status = buf + (g.status.empty() ? "" : "; " + g.status);
    history_.push_back(g);
    VLOG(1) << "TimeSync: " << g.BriefReport();
    return false;
  }
  Publish(g);
  LOG(INFO) << "TimeSync: " << published_.BriefReport();
  return true;
}

double TimeSync::MapChange(const Georeference& candidate) const {
  if (!published_.valid) return std::numeric_limits<double>::infinity();
  double change = 0.0;
  for (const auto& [map_id, sim] : candidate.enu_from_local) {
    const auto old = published_.enu_from_local.find(map_id);
    if (old == published_.enu_from_local.end()) return std::numeric_limits<double>::infinity();
    for (const auto& [id, kf] : keyframes_) {
      if (kf.map_id != map_id) continue;
      change = std::max(change,
                        (sim * kf.position_in_local - old->second * kf.position_in_local).norm());
    }
  }
  return change;
}

void TimeSync::Publish(Georeference g) {
  g.version = published_.version + 1;
  g.published = true;
  g.status = g.status.empty() ? "published" : "published; " + g.status;
  for (const auto& [map_id, sim] : g.enu_from_local) {
    if (HasGeoreference(map_id) && options_.smoothing_keyframes > 0) {
      blends_[map_id] = Blend{CurrentEnuFromLocal(map_id), sim, keyframes_added_};
    } else {
      blends_.erase(map_id);
    }
  }
  // Maps missing from this estimate (too few keyframes with GPS now) keep their Sim3.
  for (const auto& [map_id, sim] : published_.enu_from_local) g.enu_from_local.emplace(map_id, sim);
  published_ = g;
  published_t_vg_ns_ = last_t_vg_ns_;
  bundle_t_vg_ns_ = published_t_vg_ns_;
  bundle_t_vg_sigma_s_ = g.t_vg_sigma_s;
  history_.push_back(g);
}

}  // namespace orthofuse
