// The coarse stages of TimeSync::Estimate: the robust similarity at one offset, the grid
// around a centre, and the wide search over every feasible offset (issue 19) that hands its
// peaks to the grid (docs/gps_sync.md, "Coarse").
#include <glog/logging.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "core/base/median.h"
#include "gps_sync/time_sync_internal.h"

namespace orthofuse {
namespace time_sync_internal {
namespace {

// A Sim3 fit with inlier gating: `fit` on all points, then refit on the points within
// max(gate, 3 robust sigmas), three times. *score = mean of min(r, gate)^2 over all points
// (truncated quadratic, comparable across candidate offsets because it is a mean).
template <typename Fit>
bool GatedFit(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, double gate_m,
              const Fit& fit, Sim3d* dst_from_src, double* score) {
  Sim3d sim;
  if (!fit(src, dst, &sim)) return false;
  std::vector<double> r(src.size());
  for (int iter = 0; iter < 3; ++iter) {
    for (size_t i = 0; i < src.size(); ++i) r[i] = (sim * src[i] - dst[i]).norm();
    const double gate = std::max(gate_m, 3.0 * 1.4826 * Median(r));
    std::vector<Eigen::Vector3d> s_in, d_in;
    for (size_t i = 0; i < src.size(); ++i) {
      if (r[i] <= gate) {
        s_in.push_back(src[i]);
        d_in.push_back(dst[i]);
      }
    }
    if (s_in.size() < 3 || !fit(s_in, d_in, &sim)) break;
  }
  double sum = 0.0;
  for (size_t i = 0; i < src.size(); ++i) {
    const double ri = std::min((sim * src[i] - dst[i]).norm(), gate_m);
    sum += ri * ri;
  }
  *score = sum / static_cast<double>(src.size());
  *dst_from_src = sim;
  return true;
}

bool RobustUmeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                   double gate_m, Sim3d* dst_from_src, double* score) {
  return GatedFit(src, dst, gate_m,
                  [](const std::vector<Eigen::Vector3d>& s, const std::vector<Eigen::Vector3d>& d, Sim3d* out) {
                    return UmeyamaFit(s, d, true, out);
                  },
                  dst_from_src, score);
}

}  // namespace

// The map (index) and local position of the trajectory at t; also requires the curve at
// t +- margin so that the fine fit may move t.
bool Lookup(const std::vector<MapTrack>& maps, double t_s, double margin_s, int* map,
            Eigen::Vector3d* p_local) {
  for (size_t m = 0; m < maps.size(); ++m) {
    if (!maps[m].track.Evaluate(t_s, p_local)) continue;
    if (margin_s > 0.0 && (!maps[m].track.Evaluate(t_s - margin_s, nullptr) ||
                           !maps[m].track.Evaluate(t_s + margin_s, nullptr))) {
      continue;
    }
    *map = static_cast<int>(m);
    return true;
  }
  return false;
}

namespace {

// Mean squared distance of the points from their mean, m^2.
double Spread(const std::vector<Eigen::Vector3d>& p) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : p) mean += x;
  mean /= static_cast<double>(p.size());
  double sum = 0.0;
  for (const auto& x : p) sum += (x - mean).squaredNorm();
  return sum / static_cast<double>(p.size());
}

Eigen::Vector3d MeanAxis(const MapTrack& mt) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& a : mt.axes) mean += a;
  return mean;
}

}  // namespace

Candidate EvaluateOffset(double dt, const std::vector<MapTrack>& maps,
                         const std::vector<GpsSample>& samples, const std::vector<double>& t_base,
                         double gate_m) {
  Candidate c;
  c.dt = dt;
  std::vector<std::vector<Eigen::Vector3d>> src(maps.size()), dst(maps.size());
  // Only the fixes within the maps' span (t_base ascending, as the log's fixes are).
  double v0 = std::numeric_limits<double>::infinity(), v1 = -v0;
  for (const MapTrack& mt : maps) {
    v0 = std::min(v0, mt.track.start_s());
    v1 = std::max(v1, mt.track.end_s());
  }
  const size_t first = std::lower_bound(t_base.begin(), t_base.end(), v0 + dt) - t_base.begin();
  for (size_t i = first; i < samples.size() && t_base[i] <= v1 + dt; ++i) {
    int m = 0;
    Eigen::Vector3d p;
    if (!Lookup(maps, t_base[i] - dt, 0.0, &m, &p)) continue;
    src[m].push_back(p);
    dst[m].push_back(samples[i].p_in_enu);
  }
  double sum = 0.0, spread = 0.0;
  std::vector<double> sq;
  for (size_t m = 0; m < maps.size(); ++m) {
    if (static_cast<int>(src[m].size()) < kMinPairsPerMap) continue;
    Sim3d sim;
    double score = 0.0;
    const Eigen::Vector3d view = MeanAxis(maps[m]);
    const bool ok = maps[m].collinear ? LineSimFit(src[m], dst[m], view, gate_m, &sim, &score)
                                      : RobustUmeyama(src[m], dst[m], gate_m, &sim, &score);
    if (!ok) continue;
    // Upside down: at constant height a mirrored map fits as well (a lawnmower one lane on).
    if (view.squaredNorm() > 0.0 && (sim.rotation * view).z() > 0.0) continue;
    c.sims[static_cast<int>(m)] = sim;
    const double n = static_cast<double>(src[m].size());
    sum += score * n;
    spread += Spread(dst[m]) * n;
    c.pairs += static_cast<int>(src[m].size());
    for (size_t i = 0; i < src[m].size(); ++i) sq.push_back((sim * src[m][i] - dst[m][i]).squaredNorm());
  }
  if (c.pairs > 0) {
    c.score = sum / c.pairs;
    c.spread = spread / c.pairs;
    const size_t keep = std::max<size_t>(1, (sq.size() * 9) / 10);
    std::nth_element(sq.begin(), sq.begin() + (keep - 1), sq.end());
    double t = 0.0;
    for (size_t i = 0; i < keep; ++i) t += sq[i];
    c.trimmed = t / static_cast<double>(keep);
  }
  return c;
}

namespace {

// Best candidate of a grid, among those that pair at least half the fixes of the best-paired
// one (a candidate sliding the trajectory off the log must not win on a few points).
Candidate BestOf(const std::vector<Candidate>& cands) {
  int max_pairs = 0;
  for (const auto& c : cands) max_pairs = std::max(max_pairs, c.pairs);
  Candidate best;
  for (const auto& c : cands) {
    if (c.pairs * 2 < max_pairs || c.pairs < kMinPairsPerMap) continue;
    if (c.score < best.score) best = c;
  }
  return best;
}

}  // namespace

Candidate CoarseSearch(const std::vector<MapTrack>& maps, const std::vector<GpsSample>& samples,
                       const std::vector<double>& t_base, const TimeSyncOptions& options,
                       double centre_dt, double half_window_s, double lo, double hi) {
  const double gate = options.outlier_gate_m;
  if (options.known_t_vg_s) return EvaluateOffset(0.0, maps, samples, t_base, gate);
  const double step = options.coarse_step_s;
  std::vector<Candidate> cands;
  const int n = static_cast<int>(std::floor(half_window_s / step + 1e-9));
  for (int k = -n; k <= n; ++k) {
    const double dt = centre_dt + k * step;
    if (dt < lo - 1e-9 || dt > hi + 1e-9) continue;
    cands.push_back(EvaluateOffset(dt, maps, samples, t_base, gate));
  }
  Candidate best = BestOf(cands);
  if (best.sims.empty()) return best;
  cands.clear();
  for (int k = -10; k <= 10; ++k) {
    cands.push_back(EvaluateOffset(best.dt + k * step / 10.0, maps, samples, t_base, gate));
  }
  return BestOf(cands);
}

namespace {

// The similarity of one LineSimFit round on the given points; false when the line or the
// viewing direction leaves the rotation undetermined.
bool LineSimOnce(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                 const Eigen::Vector3d& down_in_src, Sim3d* dst_from_src) {
  const size_t n = src.size();
  if (n < 3) return false;
  Eigen::Vector3d ml = Eigen::Vector3d::Zero(), mg = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    ml += src[i];
    mg += dst[i];
  }
  ml /= static_cast<double>(n);
  mg /= static_cast<double>(n);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& l : src) scatter += (l - ml) * (l - ml).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(scatter, Eigen::ComputeFullU);
  const Eigen::Vector3d e1 = svd.matrixU().col(0);
  // g - mg ~ s R (l - ml): along the line, a_i = (l_i - ml) . e1 and sum a_i (g_i - mg) = s f1 sum a_i^2.
  double aa = 0.0;
  Eigen::Vector3d ag = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const double a = (src[i] - ml).dot(e1);
    aa += a * a;
    ag += a * (dst[i] - mg);
  }
  if (!(aa > 0.0) || !(ag.norm() > 0.0)) return false;
  const double scale = ag.norm() / aa;
  const Eigen::Vector3d f1 = ag.normalized();
  // TRIAD: the line onto the line, the viewing direction's part across it onto straight down's.
  const Eigen::Vector3d e2_raw = down_in_src - down_in_src.dot(e1) * e1;
  const Eigen::Vector3d down(0.0, 0.0, -1.0);
  const Eigen::Vector3d f2_raw = down - down.dot(f1) * f1;
  if (e2_raw.norm() < 0.1 * down_in_src.norm() || f2_raw.norm() < 0.1) return false;
  Eigen::Matrix3d e, f;
  e << e1, e2_raw.normalized(), e1.cross(e2_raw.normalized());
  f << f1, f2_raw.normalized(), f1.cross(f2_raw.normalized());
  const Eigen::Matrix3d r = f * e.transpose();
  *dst_from_src = Sim3d(scale, Eigen::Quaterniond(r).normalized(), mg - scale * (r * ml));
  return true;
}

}  // namespace

bool LineSimFit(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                const Eigen::Vector3d& down_in_src, double gate_m, Sim3d* dst_from_src,
                double* score) {
  if (src.size() != dst.size() || !(down_in_src.norm() > 0.0)) return false;
  return GatedFit(src, dst, gate_m,
                  [&](const std::vector<Eigen::Vector3d>& s, const std::vector<Eigen::Vector3d>& d, Sim3d* out) {
                    return LineSimOnce(s, d, down_in_src, out);
                  },
                  dst_from_src, score);
}

namespace {

// Among refined candidates (best relative misfit first) those the data cannot tell from the
// best; the prior (if any) picks the nearest of them. Says what it did in *note.
size_t ChooseCandidate(const std::vector<Candidate>& c, const TimeSyncOptions& options,
                       std::optional<double> prior_dt, bool* ambiguous, std::string* note) {
  std::vector<size_t> tied;
  double max_coverage = 0.0;
  for (size_t k = 0; k < c.size(); ++k) {
    if (c[k].RelativeMisfit() <= options.ambiguity_ratio * c[0].RelativeMisfit()) {
      tied.push_back(k);
      max_coverage = std::max(max_coverage, c[k].coverage);
    }
  }
  char buf[240];
  // A log normally spans the whole video: among offsets that fit alike, those that put over
  // a tenth more of it outside the log's span (a pattern repeated past the log's end) give
  // way. Outages inside the log do not count against an offset.
  const size_t num_tied = tied.size();
  tied.erase(std::remove_if(tied.begin(), tied.end(),
                            [&](size_t k) { return c[k].coverage < max_coverage - 0.1; }),
             tied.end());
  if (tied.size() < num_tied) {
    std::snprintf(buf, sizeof(buf), "; %zu offsets that fit as well put more of the video outside the log",
                  num_tied - tied.size());
    *note += buf;
  }
  *ambiguous = tied.size() > 1;
  if (!*ambiguous) {
    if (tied.front() != 0) return tied.front();
    if (c.size() > 1) {
      std::snprintf(buf, sizeof(buf), "; next offset %+.1f s fits %.1fx worse", c[1].dt - c[0].dt,
                    c[1].RelativeMisfit() / std::max(1e-12, c[0].RelativeMisfit()));
      *note += buf;
    }
    return 0;
  }
  size_t pick = tied.front();
  if (prior_dt) {
    for (size_t k : tied) {
      if (std::abs(c[k].dt - *prior_dt) < std::abs(c[pick].dt - *prior_dt)) pick = k;
    }
    int near = 0;
    for (size_t k : tied) near += std::abs(c[k].dt - *prior_dt) <= 3.0 * options.prior_sigma_s ? 1 : 0;
    *ambiguous = near != 1;
  }
  double lo = 0.0, hi = 0.0;
  for (size_t k : tied) {
    lo = std::min(lo, c[k].dt - c[pick].dt);
    hi = std::max(hi, c[k].dt - c[pick].dt);
  }
  std::snprintf(buf, sizeof(buf), "; %zu offsets fit within %.2fx of the best (from %+.1f s to %+.1f s of the one kept)%s",
                tied.size(), options.ambiguity_ratio, lo, hi,
                !prior_dt ? ": ambiguous, no prior" : *ambiguous ? ": the prior does not settle it" : ": the prior picked");
  *note += buf;
  return pick;
}

}  // namespace

WideOutcome SearchWide(const std::vector<MapTrack>& maps, const GpsTrack& track,
                       const std::vector<double>& t_base, const TimeSyncOptions& options, double lo,
                       double hi, std::optional<double> prior_dt) {
  const double start = ThreadCpuSeconds();
  WideOutcome out;
  OffsetSearchInput in;
  for (size_t i = 0; i < t_base.size(); ++i) {
    if (!track.usable(i)) continue;
    in.gps_t_s.push_back(t_base[i]);
    in.gps_p.push_back(track.samples()[i].p_in_enu);
  }
  double v0 = std::numeric_limits<double>::infinity(), v1 = -v0;
  for (const MapTrack& mt : maps) {
    v0 = std::min(v0, mt.track.start_s());
    v1 = std::max(v1, mt.track.end_s());
    in.maps.push_back({mt.track.start_s(), mt.track.end_s(),
                       [&mt](double t, Eigen::Vector3d* p) { return mt.track.Evaluate(t, p); }, MeanAxis(mt)});
  }
  if (in.gps_t_s.size() < 2 || maps.empty()) return out;
  // Every offset at which the video's span overlaps the log's.
  out.lo = std::max(lo, in.gps_t_s.front() - v1);
  out.hi = std::min(hi, in.gps_t_s.back() - v0);
  in.lo_s = out.lo;
  in.hi_s = out.hi;
  if (out.hi < out.lo) {
    out.note = "the offsets searched reach no offset at which the video overlaps the GPS log";
    return out;
  }
  const OffsetSearchResult wide = WideOffsetSearch(in, options.wide);
  VLOG(1) << "TimeSync: " << wide.BriefReport();
  std::vector<Candidate> refined;
  const double half = std::max(options.refine_window_s, 2.0 * wide.step_s);
  for (const OffsetPeak& p : wide.peaks) {
    Candidate c = CoarseSearch(maps, track.samples(), t_base, options, p.offset_s, half, out.lo, out.hi);
    if (c.sims.empty()) continue;
    const double inside = std::min(in.gps_t_s.back(), v1 + c.dt) - std::max(in.gps_t_s.front(), v0 + c.dt);
    c.coverage = v1 > v0 ? std::clamp(inside / (v1 - v0), 0.0, 1.0) : 1.0;
    refined.push_back(std::move(c));
  }
  int max_pairs = 0;
  for (const Candidate& c : refined) max_pairs = std::max(max_pairs, c.pairs);
  refined.erase(std::remove_if(refined.begin(), refined.end(),
                               [max_pairs](const Candidate& c) { return c.pairs * 2 < max_pairs; }),
                refined.end());
  std::sort(refined.begin(), refined.end(),
            [](const Candidate& a, const Candidate& b) { return a.RelativeMisfit() < b.RelativeMisfit(); });
  // Peaks that refined onto the same offset are one candidate.
  std::vector<Candidate> distinct;
  for (Candidate& c : refined) {
    bool seen = false;
    for (const Candidate& d : distinct) seen = seen || std::abs(d.dt - c.dt) < options.wide.peak_separation_s;
    if (!seen) distinct.push_back(std::move(c));
  }
  refined = std::move(distinct);
  std::string choice;
  if (!refined.empty()) {
    const size_t pick = ChooseCandidate(refined, options, prior_dt, &out.ambiguous, &choice);
    out.best = refined[pick];
  }
  out.seconds = ThreadCpuSeconds() - start;
  char buf[400];
  std::snprintf(buf, sizeof(buf), "wide search over %.0f s of offsets (%d lags, %zu peaks refined, %.0f ms)",
                out.hi - out.lo, wide.lags, wide.peaks.size(), 1e3 * out.seconds);
  out.note = buf + choice;
  if (!out.best.sims.empty() && out.best.RelativeMisfit() > options.max_relative_misfit) {
    // A hover, a parked drone, a log of another flight: the "best" offset is noise.
    std::snprintf(buf, sizeof(buf),
                  "; no offset explains the GPS track: the best (%+.1f s) leaves %.0f %% of its variance "
                  "(%.1f m RMS about its mean) unexplained (max_relative_misfit %.0f %%): too little "
                  "motion, or the log is of another flight",
                  out.best.dt, 100.0 * out.best.RelativeMisfit(), std::sqrt(out.best.spread),
                  100.0 * options.max_relative_misfit);
    out.note += buf;
    out.best = Candidate();
    out.ambiguous = false;
  }
  return out;
}

WideOutcome CoarseStage(const std::vector<MapTrack>& maps, const GpsTrack& track,
                        const std::vector<double>& t_base, const TimeSyncOptions& options,
                        std::optional<double> local_dt, double lo, double hi,
                        std::optional<double> prior_dt) {
  if (!options.known_t_vg_s && !local_dt && !options.WindowSearch()) {
    return SearchWide(maps, track, t_base, options, lo, hi, prior_dt);
  }
  const double start = ThreadCpuSeconds();
  WideOutcome out;
  out.lo = lo;
  out.hi = hi;
  if (options.known_t_vg_s) {
    out.best = CoarseSearch(maps, track.samples(), t_base, options, 0.0, 0.0, 0.0, 0.0);
  } else if (local_dt) {
    out.best = CoarseSearch(maps, track.samples(), t_base, options, *local_dt, options.local_search_s, lo, hi);
  } else {
    out.best = CoarseSearch(maps, track.samples(), t_base, options, 0.0, options.search_window_s, lo, hi);
  }
  out.seconds = ThreadCpuSeconds() - start;
  return out;
}

}  // namespace time_sync_internal
}  // namespace orthofuse
