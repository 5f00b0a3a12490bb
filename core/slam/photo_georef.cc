#include "core/slam/photo_georef.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/slam/position_prior.h"
#include "core/base/random.h"

namespace orthofuse {
namespace {

double MedianOf(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Median of the norm of a 3-D standard normal vector (chi with 3 degrees of freedom).
constexpr double kChi3Median = 1.5382;

double SigmaV(const GeorefInput& in, size_t i) { return in.sigma_v_m.empty() ? in.sigma_m[i] : in.sigma_v_m[i]; }

// Least-squares fit on the points where use[i]: the similarity (or, for collinear centres,
// scale and translation with the rotation held) to the lag-corrected targets, then the lag.
bool FitOn(const GeorefInput& in, const std::vector<bool>& use, const RobustGeorefOptions& o, bool planar, Sim3d* s,
           double* lag) {
  std::vector<Eigen::Vector3d> src, dst;
  for (size_t i = 0; i < in.source.size(); ++i) {
    if (!use[i]) continue;
    src.push_back(in.source[i]);
    dst.push_back(in.target[i] - *lag * in.velocity[i]);
  }
  if (src.empty()) return false;
  if (planar && src.size() >= 3) {
    if (!UmeyamaFit(src, dst, true, s)) return false;
  } else {
    // Rotation held: scale from the spreads, translation from the means.
    Eigen::Vector3d ms = Eigen::Vector3d::Zero(), md = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < src.size(); ++i) ms += src[i], md += dst[i];
    ms /= static_cast<double>(src.size()), md /= static_cast<double>(dst.size());
    double ss = 0, sd = 0;
    for (size_t i = 0; i < src.size(); ++i) ss += (src[i] - ms).squaredNorm(), sd += (dst[i] - md).squaredNorm();
    const double scale = ss > 1e-12 && sd > 1e-12 ? std::sqrt(sd / ss) : 1.0;
    *s = Sim3d(scale, Eigen::Quaterniond::Identity(), md - scale * ms);
  }
  if (o.max_lag_s <= 0) return true;
  double num = 0, den = 0;
  for (size_t i = 0; i < in.source.size(); ++i) {
    if (!use[i]) continue;
    num += in.velocity[i].dot(in.target[i] - *s * in.source[i]);
    den += in.velocity[i].squaredNorm();
  }
  *lag = den > 1e-9 ? std::clamp(num / den, -o.max_lag_s, o.max_lag_s) : 0.0;
  return true;
}

}  // namespace

bool RobustGeorefOptions::Check(std::string* reason) const {
  auto fail = [reason](const char* why) {
    if (reason) *reason = why;
    return false;
  };
  if (ransac_iterations < 1) return fail("ransac_iterations: must be >= 1");
  if (!(inlier_sigmas > 0)) return fail("inlier_sigmas: must be > 0");
  if (!(min_inlier_m > 0)) return fail("min_inlier_m: must be > 0");
  if (!(full_weight_sigmas > 0)) return fail("full_weight_sigmas: must be > 0");
  if (!(max_lag_s >= 0)) return fail("max_lag_s: must be >= 0");
  if (!(min_planarity >= 0)) return fail("min_planarity: must be >= 0");
  return true;
}

std::string RobustGeoreference::BriefReport() const {
  char buf[260];
  std::snprintf(buf, sizeof(buf),
                "%d/%zu fixes inliers, %.2f m RMS (robust sigma %.2f m, %.2fx the fixes' own), scale %.4f, GPS lag %.2f s",
                inliers, residual_m.size(), inlier_rms_m, robust_sigma_m, robust_scale, target_from_source.scale, lag_s);
  return message.empty() ? buf : std::string(buf) + "; " + message;
}

RobustGeoreference FitRobustGeoreference(const GeorefInput& in, const RobustGeorefOptions& options) {
  RobustGeoreference g;
  const size_t n = in.source.size();
  if (!options.Check(&g.message)) return g;
  if (n == 0 || in.target.size() != n || in.sigma_m.size() != n || in.velocity.size() != n ||
      (!in.sigma_v_m.empty() && in.sigma_v_m.size() != n)) {
    g.message = "empty or mismatched input";
    return g;
  }
  for (size_t i = 0; i < n; ++i) {
    if (!(in.sigma_m[i] > 0) || !(SigmaV(in, i) > 0) || !in.source[i].allFinite() || !in.target[i].allFinite()) {
      g.message = "fix " + std::to_string(i) + ": sigma <= 0 or a position not finite";
      return g;
    }
  }
  const Eigen::Vector3d sv = CentredSingularValues(in.source);
  const bool planar = n >= 3 && sv[0] > 0 && sv[1] / sv[0] >= options.min_planarity;
  if (!planar) g.message = "centres (nearly) collinear: rotation held";
  // Residual of fix i in its sigmas (Mahalanobis), and whether it is within the gate at `scale`.
  auto residual = [&](const Sim3d& t, double l, size_t i) -> Eigen::Vector3d {
    return t * in.source[i] + l * in.velocity[i] - in.target[i];
  };
  auto sigmas = [&](const Eigen::Vector3d& r, size_t i) {
    const double sh = in.sigma_m[i], svv = SigmaV(in, i);
    return std::sqrt(r.head<2>().squaredNorm() / (sh * sh) + r.z() * r.z() / (svv * svv));
  };
  auto gate = [&](const Eigen::Vector3d& r, size_t i, double scale) {
    return r.norm() <= options.min_inlier_m || sigmas(r, i) <= options.inlier_sigmas * scale;
  };
  // MSAC cost of a candidate (truncated squared distance) and its inlier set.
  auto score = [&](const Sim3d& t, double l, double scale, std::vector<bool>* in_set) {
    double cost = 0;
    const double cap = options.inlier_sigmas * options.inlier_sigmas;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d r = residual(t, l, i);
      (*in_set)[i] = gate(r, i, scale);
      const double m = sigmas(r, i) / scale;
      cost += std::min(m * m, cap);
    }
    return cost;
  };
  // 1. Least squares over all (a first lag, which the samples cannot see).
  std::vector<bool> all(n, true);
  Sim3d s;
  double lag = 0;
  for (int it = 0; it < 4; ++it) FitOn(in, all, options, planar, &s, &lag);
  // 2. MSAC over well-spread 3-photo samples (lag from step 1).
  std::vector<bool> best(n, true), cand(n);
  double best_cost = score(s, lag, 1.0, &best);
  if (planar && n > 3) {
    Rng rng(options.seed);
    for (int it = 0; it < options.ransac_iterations; ++it) {
      std::vector<Eigen::Vector3d> a, b;
      for (int k = 0; k < 3; ++k) {
        const int i = rng.Int(0, static_cast<int>(n) - 1);
        a.push_back(in.source[i]);
        b.push_back(in.target[i] - lag * in.velocity[i]);
      }
      const Eigen::Vector3d ssv = CentredSingularValues(a);
      if (!(ssv[0] > 0) || ssv[1] / ssv[0] < 0.2) continue;  // three photos of one lane: rotation ill-posed
      Sim3d t;
      if (!UmeyamaFit(a, b, true, &t)) continue;
      const double cost = score(t, lag, 1.0, &cand);
      if (cost < best_cost) best_cost = cost, best = cand, s = t;
    }
  }
  // 3. Refit on the inliers, the gate widened by the robust scale, until stable.
  for (int it = 0; it < 8; ++it) {
    for (int k = 0; k < 2; ++k) FitOn(in, best, options, planar, &s, &lag);
    std::vector<double> m, metres;
    for (size_t i = 0; i < n; ++i) {
      if (!best[i]) continue;
      const Eigen::Vector3d r = residual(s, lag, i);
      m.push_back(sigmas(r, i));
      metres.push_back(r.norm());
    }
    g.robust_scale = std::max(1.0, MedianOf(m) / kChi3Median);
    g.robust_sigma_m = 1.4826 * MedianOf(metres);
    std::vector<bool> next(n);
    int count = 0;
    for (size_t i = 0; i < n; ++i) {
      next[i] = gate(residual(s, lag, i), i, g.robust_scale);
      count += next[i] ? 1 : 0;
    }
    if (count < 3 && n >= 3) break;
    const bool same = next == best;
    best = next;
    if (same) break;
  }
  g.target_from_source = s;
  g.lag_s = lag;
  g.inlier = best;
  g.residual_m.resize(n);
  g.weight.assign(n, 0.0);
  double sum_sq = 0;
  for (size_t i = 0; i < n; ++i) {
    g.residual_m[i] = residual(s, lag, i);
    if (!best[i]) continue;
    ++g.inliers;
    sum_sq += g.residual_m[i].squaredNorm();
    const double m = sigmas(g.residual_m[i], i) / g.robust_scale;
    g.weight[i] = (1.0 / g.robust_scale) * std::min(1.0, options.full_weight_sigmas / std::max(m, 1e-9));
  }
  g.inlier_rms_m = g.inliers > 0 ? std::sqrt(sum_sq / g.inliers) : 0;
  g.valid = g.inliers > 0;
  if (!g.valid) g.message = "no inlier fix";
  return g;
}

}  // namespace orthofuse
