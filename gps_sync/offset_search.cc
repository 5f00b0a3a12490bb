#include "gps_sync/offset_search.h"

#include <Eigen/LU>
#include <Eigen/SVD>

#include <algorithm>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <limits>

namespace orthofuse {
namespace {

// Fewer resampled pairs than this in a map: the map is left out at that lag.
constexpr int kMinSamplesPerMap = 6;

// Running sums of one map's pairs at one lag: the closed-form Umeyama fit with scale.
struct PairSums {
  int n = 0;
  Eigen::Vector3d sum_g = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_l = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cross = Eigen::Matrix3d::Zero();  // sum g l^T
  double sq_g = 0.0;
  double sq_l = 0.0;

  void Add(const Eigen::Vector3d& g, const Eigen::Vector3d& l) {
    ++n;
    sum_g += g;
    sum_l += l;
    cross.noalias() += g * l.transpose();
    sq_g += g.squaredNorm();
    sq_l += l.squaredNorm();
  }
  // Residual sum of squares of the best similarity l -> g, and the centred energy of g (m^2);
  // *rss = energy when the similarity turns `view` (local frame, zero: unknown) upwards.
  bool Fit(const Eigen::Vector3d& view, double* rss, double* energy_g) const {
    if (n < kMinSamplesPerMap) return false;
    const Eigen::Vector3d mg = sum_g / n, ml = sum_l / n;
    const Eigen::Matrix3d c = cross - n * mg * ml.transpose();
    const double eg = sq_g - n * mg.squaredNorm();
    const double el = sq_l - n * ml.squaredNorm();
    if (!(eg > 0.0) || !(el > 0.0)) return false;
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(c, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Vector3d s = svd.singularValues();
    const double d = svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0 ? -1.0 : 1.0;
    const double trace = s[0] + s[1] + d * s[2];
    *rss = std::max(0.0, eg - trace * trace / el);
    *energy_g = eg;
    if (view.squaredNorm() > 0.0) {
      const Eigen::Matrix3d r =
          svd.matrixU() * Eigen::Vector3d(1.0, 1.0, d).asDiagonal() * svd.matrixV().transpose();
      if ((r * view).z() > 0.0) *rss = eg;  // the cameras would look at the sky
    }
    return true;
  }
};

// Per-axis median of the fixes within +- half_s of each grid time b0 + i * step; *valid
// false where there is none.
void ResampleGps(const OffsetSearchInput& in, double step, double half_s, int count,
                 std::vector<Eigen::Vector3d>* p, std::vector<char>* valid) {
  p->assign(count, Eigen::Vector3d::Zero());
  valid->assign(count, 0);
  const double b0 = in.gps_t_s.front();
  size_t lo = 0, hi = 0;
  std::vector<double> axis;
  for (int i = 0; i < count; ++i) {
    const double t = b0 + i * step;
    while (lo < in.gps_t_s.size() && in.gps_t_s[lo] < t - half_s) ++lo;
    hi = std::max(hi, lo);
    while (hi < in.gps_t_s.size() && in.gps_t_s[hi] <= t + half_s) ++hi;
    if (hi == lo) continue;
    for (int a = 0; a < 3; ++a) {
      axis.clear();
      for (size_t j = lo; j < hi; ++j) axis.push_back(in.gps_p[j][a]);
      auto mid = axis.begin() + axis.size() / 2;
      std::nth_element(axis.begin(), mid, axis.end());
      double m = *mid;
      if (axis.size() % 2 == 0) m = 0.5 * (m + *std::max_element(axis.begin(), mid));
      (*p)[i][a] = m;
    }
    (*valid)[i] = 1;
  }
}

// Lags whose misfit is the lowest within +- sep lags among the competing ones, best first.
std::vector<int> LocalMinima(const std::vector<double>& misfit, int sep, int max_peaks) {
  std::vector<int> minima;
  const int n = static_cast<int>(misfit.size());
  for (int j = 0; j < n; ++j) {
    if (!std::isfinite(misfit[j])) continue;
    bool is_min = true;
    for (int k = std::max(0, j - sep); k <= std::min(n - 1, j + sep) && is_min; ++k) {
      if (k == j || !std::isfinite(misfit[k])) continue;
      // Ties go to the earlier lag, so a plateau gives one peak.
      is_min = misfit[k] > misfit[j] || (misfit[k] == misfit[j] && k > j);
    }
    if (is_min) minima.push_back(j);
  }
  std::sort(minima.begin(), minima.end(), [&](int a, int b) { return misfit[a] < misfit[b]; });
  if (static_cast<int>(minima.size()) > max_peaks) minima.resize(max_peaks);
  return minima;
}

}  // namespace

double ThreadCpuSeconds() {
  timespec ts{};
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0) return 0.0;
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

bool OffsetSearchOptions::Check(std::string* reason) const {
  auto fail = [reason](const char* field, const char* what) {
    *reason = std::string(field) + ": " + what;
    return false;
  };
  if (!(std::isfinite(step_s) && step_s > 0.0)) return fail("step_s", "must be > 0");
  if (!(std::isfinite(gps_median_s) && gps_median_s > 0.0)) return fail("gps_median_s", "must be > 0");
  if (max_video_samples < 10) return fail("max_video_samples", "must be >= 10");
  if (max_peaks < 1) return fail("max_peaks", "must be >= 1");
  if (!(std::isfinite(peak_separation_s) && peak_separation_s >= 0.0)) {
    return fail("peak_separation_s", "must be >= 0");
  }
  if (!(min_overlap_fraction > 0.0 && min_overlap_fraction <= 1.0)) {
    return fail("min_overlap_fraction", "must be in (0, 1]");
  }
  return true;
}

std::string OffsetSearchResult::BriefReport() const {
  char buf[400];
  int len = std::snprintf(buf, sizeof(buf), "wide offset search: %d lags at %.2f s (%d video, %d GPS samples) in %.1f ms",
                          lags, step_s, video_samples, gps_samples, 1e3 * seconds);
  for (size_t k = 0; k < peaks.size() && k < 3 && len < static_cast<int>(sizeof(buf)); ++k) {
    len += std::snprintf(buf + len, sizeof(buf) - len, "%s %.1f s (misfit %.3g)", k == 0 ? "; peaks" : ",",
                         peaks[k].offset_s, peaks[k].misfit);
  }
  return buf;
}

OffsetSearchResult WideOffsetSearch(const OffsetSearchInput& in, const OffsetSearchOptions& options) {
  const double start = ThreadCpuSeconds();
  OffsetSearchResult r;
  r.first_offset_s = in.lo_s;
  if (in.maps.empty() || in.gps_t_s.size() < 2 || !(in.hi_s >= in.lo_s)) return r;
  double v0 = in.maps.front().start_s, v1 = in.maps.front().end_s;
  for (const OffsetSearchMap& m : in.maps) {
    v0 = std::min(v0, m.start_s);
    v1 = std::max(v1, m.end_s);
  }
  const double step = std::max(options.step_s, (v1 - v0) / options.max_video_samples);
  r.step_s = step;
  // Video samples at v0 + k * step: the first map with a position there.
  std::vector<Eigen::Vector3d> vp;
  std::vector<int> vk, vmap;
  const int num_k = static_cast<int>(std::floor((v1 - v0) / step)) + 1;
  for (int k = 0; k < num_k; ++k) {
    Eigen::Vector3d p;
    for (size_t m = 0; m < in.maps.size(); ++m) {
      if (in.maps[m].position(v0 + k * step, &p)) {
        vp.push_back(p);
        vk.push_back(k);
        vmap.push_back(static_cast<int>(m));
        break;
      }
    }
  }
  r.video_samples = static_cast<int>(vp.size());
  const double b0 = in.gps_t_s.front();
  const int num_i = static_cast<int>(std::floor((in.gps_t_s.back() - b0) / step)) + 1;
  std::vector<Eigen::Vector3d> gp;
  std::vector<char> gvalid;
  ResampleGps(in, step, std::max(options.gps_median_s, 0.5 * step), num_i, &gp, &gvalid);
  r.gps_samples = static_cast<int>(std::count(gvalid.begin(), gvalid.end(), 1));
  // Lag L pairs video sample k with GPS sample k + L: offset b0 + L * step - v0.
  const double base = b0 - v0;
  const int l_lo = static_cast<int>(std::ceil((in.lo_s - base) / step - 1e-9));
  const int l_hi = static_cast<int>(std::floor((in.hi_s - base) / step + 1e-9));
  if (l_hi < l_lo || vp.empty()) return r;
  r.first_offset_s = base + l_lo * step;
  r.lags = l_hi - l_lo + 1;
  r.misfit.assign(r.lags, std::numeric_limits<double>::quiet_NaN());
  std::vector<int> pairs(r.lags, 0);
  std::vector<PairSums> sums(in.maps.size());
  for (int j = 0; j < r.lags; ++j) {
    const int lag = l_lo + j;
    std::fill(sums.begin(), sums.end(), PairSums());
    for (size_t s = 0; s < vp.size(); ++s) {
      const int i = vk[s] + lag;
      if (i < 0 || i >= num_i || !gvalid[i]) continue;
      sums[vmap[s]].Add(gp[i], vp[s]);
    }
    double rss = 0.0, energy = 0.0;
    for (size_t m = 0; m < sums.size(); ++m) {
      const PairSums& ps = sums[m];
      double a = 0.0, e = 0.0;
      if (!ps.Fit(in.maps[m].view_in_map, &a, &e)) continue;
      rss += a;
      energy += e;
      pairs[j] += ps.n;
    }
    if (energy > 0.0) r.misfit[j] = rss / energy;
  }
  const int max_pairs = *std::max_element(pairs.begin(), pairs.end());
  for (int j = 0; j < r.lags; ++j) {
    if (pairs[j] < options.min_overlap_fraction * max_pairs) r.misfit[j] = std::numeric_limits<double>::quiet_NaN();
  }
  const int sep = static_cast<int>(std::round(options.peak_separation_s / step));
  for (int j : LocalMinima(r.misfit, sep, options.max_peaks)) {
    r.peaks.push_back({r.first_offset_s + j * step, r.misfit[j], pairs[j]});
  }
  r.seconds = ThreadCpuSeconds() - start;
  return r;
}

}  // namespace orthofuse
