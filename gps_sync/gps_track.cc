#include "gps_sync/gps_track.h"

#include <algorithm>
#include <stdexcept>

namespace orthofuse {

HermiteTrack::HermiteTrack(std::vector<double> times_s, std::vector<Eigen::Vector3d> points,
                           double max_gap_s)
    : t_(std::move(times_s)), p_(std::move(points)), max_gap_s_(max_gap_s) {
  if (t_.size() != p_.size()) throw std::invalid_argument("HermiteTrack: size mismatch");
  if (!(max_gap_s_ > 0.0)) throw std::invalid_argument("HermiteTrack: max_gap_s must be > 0");
  for (size_t i = 0; i < t_.size(); ++i) {
    if (!std::isfinite(t_[i]) || !p_[i].allFinite()) {
      throw std::invalid_argument("HermiteTrack: non-finite sample");
    }
    if (i > 0 && !(t_[i] > t_[i - 1])) {
      throw std::invalid_argument("HermiteTrack: times must increase strictly");
    }
  }
  const size_t n = t_.size();
  m_.assign(n, Eigen::Vector3d::Zero());
  // Tangents per piece: a sample joins its neighbour only across a gap <= max_gap_s, so
  // samples on either side of an outage do not bend each other's curve.
  for (size_t i = 0; i < n; ++i) {
    const bool has_prev = i > 0 && t_[i] - t_[i - 1] <= max_gap_s_;
    const bool has_next = i + 1 < n && t_[i + 1] - t_[i] <= max_gap_s_;
    if (has_prev && has_next) {
      const double h0 = t_[i] - t_[i - 1];
      const double h1 = t_[i + 1] - t_[i];
      const Eigen::Vector3d d0 = (p_[i] - p_[i - 1]) / h0;
      const Eigen::Vector3d d1 = (p_[i + 1] - p_[i]) / h1;
      m_[i] = (h1 * d0 + h0 * d1) / (h0 + h1);
    } else if (has_next) {
      m_[i] = (p_[i + 1] - p_[i]) / (t_[i + 1] - t_[i]);
    } else if (has_prev) {
      m_[i] = (p_[i] - p_[i - 1]) / (t_[i] - t_[i - 1]);
    }
  }
}

int HermiteTrack::Locate(double t_s, bool* node_only) const {
  *node_only = false;
  const size_t n = t_.size();
  if (n == 0 || !std::isfinite(t_s)) return -1;
  if (t_s < t_.front() - kNodeToleranceS || t_s > t_.back() + kNodeToleranceS) return -1;
  if (n == 1) {
    *node_only = true;
    return 0;
  }
  const auto it = std::upper_bound(t_.begin(), t_.end(), t_s);
  int i = static_cast<int>(it - t_.begin()) - 1;
  i = std::clamp(i, 0, static_cast<int>(n) - 2);
  if (t_[i + 1] - t_[i] <= max_gap_s_) return i;
  // In a gap: only a time on one of the two samples has a value.
  if (std::abs(t_s - t_[i]) <= kNodeToleranceS) {
    *node_only = true;
    return i;
  }
  if (std::abs(t_s - t_[i + 1]) <= kNodeToleranceS) {
    *node_only = true;
    return i + 1;
  }
  return -1;
}

bool HermiteTrack::Evaluate(double t_s, Eigen::Vector3d* p, Eigen::Vector3d* v) const {
  bool node_only = false;
  const int i = Locate(t_s, &node_only);
  if (i < 0) return false;
  if (node_only) {
    if (p) *p = p_[i];
    if (v) *v = m_[i];
    return true;
  }
  double pos[3];
  Evaluate<double>(t_s, pos);
  if (p) *p = Eigen::Vector3d(pos[0], pos[1], pos[2]);
  if (v) {
    const double h = t_[i + 1] - t_[i];
    const double s = (t_s - t_[i]) / h;
    const double d00 = 6.0 * s * s - 6.0 * s;
    const double d10 = 3.0 * s * s - 4.0 * s + 1.0;
    const double d01 = -d00;
    const double d11 = 3.0 * s * s - 2.0 * s;
    *v = (d00 * p_[i] + d01 * p_[i + 1]) / h + d10 * m_[i] + d11 * m_[i + 1];
  }
  return true;
}

const char* ToString(VerticalSource source) {
  switch (source) {
    case VerticalSource::kAbsolute: return "absolute";
    case VerticalSource::kRelative: return "relative";
    case VerticalSource::kNone: return "none";
  }
  return "none";
}

bool GpsTrackOptions::Check(std::string* reason) const {
  if (!(default_hacc_m > 0.0) || !std::isfinite(default_hacc_m)) {
    *reason = "default_hacc_m: must be > 0, got " + std::to_string(default_hacc_m);
    return false;
  }
  if (!(default_vacc_m > 0.0) || !std::isfinite(default_vacc_m)) {
    *reason = "default_vacc_m: must be > 0, got " + std::to_string(default_vacc_m);
    return false;
  }
  if (!(max_gap_s > 0.0) || !std::isfinite(max_gap_s)) {
    *reason = "max_gap_s: must be > 0, got " + std::to_string(max_gap_s);
    return false;
  }
  return true;
}

GpsTrack::GpsTrack(const std::vector<GpsFix>& fixes, const LocalEnu& enu,
                   const GpsTrackOptions& options)
    : options_(options) {
  std::string reason;
  if (!options_.Check(&reason)) throw std::invalid_argument("GpsTrackOptions: " + reason);
  int with_alt = 0, with_rel = 0, valid = 0;
  for (const GpsFix& fix : fixes) {
    if (!std::isfinite(fix.lat_deg) || !std::isfinite(fix.lon_deg)) continue;
    ++valid;
    if (std::isfinite(fix.alt_m)) ++with_alt;
    if (fix.rel_alt_m && std::isfinite(*fix.rel_alt_m)) ++with_rel;
  }
  if (valid > 0 && 2 * with_alt >= valid) {
    vertical_ = VerticalSource::kAbsolute;
  } else if (valid > 0 && 2 * with_rel >= valid) {
    vertical_ = VerticalSource::kRelative;
  }
  const double origin_alt = enu.origin().alt_m;
  for (const GpsFix& fix : fixes) {
    if (!std::isfinite(fix.lat_deg) || !std::isfinite(fix.lon_deg)) {
      ++num_dropped_;
      continue;
    }
    // Readers sort and deduplicate; keep strictly increasing times regardless.
    if (!samples_.empty() && fix.t_g_ns <= samples_.back().t_g_ns) {
      ++num_dropped_;
      continue;
    }
    GpsSample s;
    s.t_g_ns = fix.t_g_ns;
    s.source_line = fix.source_line;
    double height = origin_alt;
    s.has_vertical = false;
    if (vertical_ == VerticalSource::kAbsolute && std::isfinite(fix.alt_m)) {
      height = fix.alt_m;
      s.has_vertical = true;
    } else if (vertical_ == VerticalSource::kRelative && fix.rel_alt_m &&
               std::isfinite(*fix.rel_alt_m)) {
      height = origin_alt + *fix.rel_alt_m;
      s.has_vertical = true;
    }
    s.p_in_enu = enu.Forward(Geodetic{fix.lat_deg, fix.lon_deg, height});
    if (!s.p_in_enu.allFinite()) {
      ++num_dropped_;
      continue;
    }
    // A reported accuracy of 0 would give an infinite weight: floor it at 1 cm.
    const double hacc =
        std::max(0.01, fix.hacc_m && std::isfinite(*fix.hacc_m) && *fix.hacc_m > 0.0
                           ? *fix.hacc_m : options_.default_hacc_m);
    const double vacc =
        std::max(0.01, fix.vacc_m && std::isfinite(*fix.vacc_m) && *fix.vacc_m > 0.0
                           ? *fix.vacc_m : options_.default_vacc_m);
    s.sigma_m = Eigen::Vector3d(hacc, hacc, s.has_vertical ? vacc : kNoVerticalSigmaM);
    samples_.push_back(s);
  }
  origin_ns_ = samples_.empty() ? 0 : samples_.front().t_g_ns;
  usable_.assign(samples_.size(), true);
  Rebuild();
}

void GpsTrack::SetUsable(const std::vector<bool>& usable) {
  if (usable.size() != samples_.size()) return;
  usable_ = usable;
  Rebuild();
}

void GpsTrack::Rebuild() {
  std::vector<double> times;
  std::vector<Eigen::Vector3d> points;
  usable_index_.clear();
  for (size_t i = 0; i < samples_.size(); ++i) {
    if (!usable_[i]) continue;
    usable_index_.push_back(i);
    times.push_back(ToTrackSeconds(samples_[i].t_g_ns));
    points.push_back(samples_[i].p_in_enu);
  }
  track_ = HermiteTrack(std::move(times), std::move(points), options_.max_gap_s);
}

bool GpsTrack::PositionAt(TimestampNs t_g_ns, Eigen::Vector3d* p_in_enu,
                          Eigen::Vector3d* v_in_enu) const {
  return track_.Evaluate(ToTrackSeconds(t_g_ns), p_in_enu, v_in_enu);
}

bool GpsTrack::CovarianceAt(TimestampNs t_g_ns, Eigen::Matrix3d* covariance) const {
  const double t = ToTrackSeconds(t_g_ns);
  if (!track_.Evaluate(t, nullptr, nullptr)) return false;
  const std::vector<double>& times = track_.times_s();
  const auto it = std::upper_bound(times.begin(), times.end(), t);
  size_t k = it == times.begin() ? 0 : static_cast<size_t>(it - times.begin()) - 1;
  k = std::min(k, times.size() - 1);
  const GpsSample& a = samples_[usable_index_[k]];
  Eigen::Vector3d var = a.sigma_m.cwiseAbs2();
  if (k + 1 < times.size() && times[k + 1] - times[k] <= options_.max_gap_s) {
    const double w = std::clamp((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0);
    const GpsSample& b = samples_[usable_index_[k + 1]];
    var = (1.0 - w) * var + w * b.sigma_m.cwiseAbs2();
  }
  *covariance = var.asDiagonal();
  return true;
}

bool GpsTrack::InOutage(TimestampNs t_g_ns) const {
  if (track_.empty() || t_g_ns < start_ns() || t_g_ns > end_ns()) return false;
  return !track_.Evaluate(ToTrackSeconds(t_g_ns), nullptr, nullptr);
}

std::vector<std::pair<TimestampNs, TimestampNs>> GpsTrack::Outages() const {
  std::vector<std::pair<TimestampNs, TimestampNs>> out;
  for (size_t k = 1; k < usable_index_.size(); ++k) {
    const TimestampNs a = samples_[usable_index_[k - 1]].t_g_ns;
    const TimestampNs b = samples_[usable_index_[k]].t_g_ns;
    if (NsToSeconds(b - a) > options_.max_gap_s) out.emplace_back(a, b);
  }
  return out;
}

TimestampNs GpsTrack::start_ns() const {
  return usable_index_.empty() ? 0 : samples_[usable_index_.front()].t_g_ns;
}

TimestampNs GpsTrack::end_ns() const {
  return usable_index_.empty() ? 0 : samples_[usable_index_.back()].t_g_ns;
}

}  // namespace orthofuse
