// TimeSync::Estimate: the coarse search over t_vg and the fine Ceres fit of t_vg and the
// per-map Sim3s, with outlier rejection, sigma and observability (docs/gps_sync.md).
#include "gps_sync/time_sync.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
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
namespace {

// Fixes closer than this (s) to an end of a map trajectory are not paired: the fine fit moves
// t_vg, and a fix whose evaluation time slid off the curve would fail the cost.
constexpr double kEdgeMarginS = 0.3;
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
};

// A fix paired with a map: the map trajectory is evaluated at t_base_s - dt.
struct Pair {
  int fix = 0;
  int map = 0;  // index into the MapTrack vector
  double t_base_s = 0.0;
};

// Sim3 parameters of one map as Ceres blocks.
struct SimBlocks {
  double log_scale[1] = {0.0};
  double q[4] = {0.0, 0.0, 0.0, 1.0};  // Eigen order x y z w
  double t[3] = {0.0, 0.0, 0.0};

  void Set(const Sim3d& s) {
    log_scale[0] = std::log(s.scale);
    const Eigen::Quaterniond r = s.rotation.normalized();
    q[0] = r.x(); q[1] = r.y(); q[2] = r.z(); q[3] = r.w();
    for (int k = 0; k < 3; ++k) t[k] = s.translation[k];
  }
  Sim3d Get() const {
    return Sim3d(std::exp(log_scale[0]), Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized(),
                 Eigen::Vector3d(t[0], t[1], t[2]));
  }
};

// r = L^-1 (p_gps - S * P_map(t_base - dt)), L = diag(sigma).
struct FixCost {
  FixCost(const HermiteTrack* track, double t_base_s, const Eigen::Vector3d& p_in_enu,
          const Eigen::Vector3d& sigma_m)
      : track_(track), t_base_s_(t_base_s), p_(p_in_enu), inv_sigma_(sigma_m.cwiseInverse()) {}

  template <typename T>
  bool operator()(const T* dt, const T* log_scale, const T* q, const T* t, T* r) const {
    const T t_v = T(t_base_s_) - dt[0];
    T m[3];
    if (!track_->Evaluate(t_v, m)) return false;
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
    const Eigen::Matrix<T, 3, 1> p_local(m[0], m[1], m[2]);
    const Eigen::Matrix<T, 3, 1> p_pred =
        exp(log_scale[0]) * (rotation * p_local) + Eigen::Map<const Eigen::Matrix<T, 3, 1>>(t);
    for (int k = 0; k < 3; ++k) r[k] = (T(p_[k]) - p_pred[k]) * T(inv_sigma_[k]);
    return true;
  }

  const HermiteTrack* track_;
  double t_base_s_;
  Eigen::Vector3d p_;
  Eigen::Vector3d inv_sigma_;
};

// r = (R a)_{east, north} / sigma: a keyframe's viewing direction a (SLAM frame) turned into
// ENU by the map's Sim3 rotation points straight down (the components are the tilt, rad).
struct NadirCost {
  NadirCost(const Eigen::Vector3d& axis, double inv_sigma) : axis_(axis), inv_sigma_(inv_sigma) {}

  template <typename T>
  bool operator()(const T* q, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
    const Eigen::Matrix<T, 3, 1> a = rotation * axis_.cast<T>();
    r[0] = a[0] * T(inv_sigma_);
    r[1] = a[1] * T(inv_sigma_);
    return true;
  }

  Eigen::Vector3d axis_;
  double inv_sigma_;
};

// Umeyama with inlier gating: refit on the points within max(gate, 3 robust sigmas), three
// times. *score = mean of min(r, gate)^2 over all points (truncated quadratic, comparable
// across candidate offsets because it is a mean).
bool RobustUmeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                   double gate_m, Sim3d* dst_from_src, double* score) {
  Sim3d sim;
  if (!UmeyamaFit(src, dst, true, &sim)) return false;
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
    if (s_in.size() < 3 || !UmeyamaFit(s_in, d_in, true, &sim)) break;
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

// Second / first singular value of the centred points (0 for fewer than 3).
double Planarity(const std::vector<Eigen::Vector3d>& p) {
  if (p.size() < 3) return 0.0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : p) mean += x;
  mean /= static_cast<double>(p.size());
  Eigen::MatrixXd a(p.size(), 3);
  for (size_t i = 0; i < p.size(); ++i) a.row(static_cast<long>(i)) = (p[i] - mean).transpose();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a);
  const Eigen::Vector3d s = svd.singularValues();
  return s[0] > 0.0 ? s[1] / s[0] : 0.0;
}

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

struct Candidate {
  double dt = 0.0;
  double score = std::numeric_limits<double>::infinity();
  int pairs = 0;
  std::map<int, Sim3d> sims;  // by map index
};

Candidate EvaluateOffset(double dt, const std::vector<MapTrack>& maps,
                         const std::vector<GpsSample>& samples, const std::vector<double>& t_base,
                         double gate_m) {
  Candidate c;
  c.dt = dt;
  std::vector<std::vector<Eigen::Vector3d>> src(maps.size()), dst(maps.size());
  for (size_t i = 0; i < samples.size(); ++i) {
    int m = 0;
    Eigen::Vector3d p;
    if (!Lookup(maps, t_base[i] - dt, 0.0, &m, &p)) continue;
    src[m].push_back(p);
    dst[m].push_back(samples[i].p_in_enu);
  }
  double sum = 0.0;
  for (size_t m = 0; m < maps.size(); ++m) {
    if (static_cast<int>(src[m].size()) < kMinPairsPerMap) continue;
    Sim3d sim;
    double score = 0.0;
    if (!RobustUmeyama(src[m], dst[m], gate_m, &sim, &score)) continue;
    c.sims[static_cast<int>(m)] = sim;
    sum += score * static_cast<double>(src[m].size());
    c.pairs += static_cast<int>(src[m].size());
  }
  if (c.pairs > 0) c.score = sum / c.pairs;
  return c;
}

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

namespace {

// The state of the fine fit: the offset from the search centre and one Sim3 per fitted map.
struct FineFit {
  double dt[1] = {0.0};
  std::vector<SimBlocks> sims;
};

// Fixes paired with the map trajectories at offset dt; with margin_s (the offset will move)
// only those whose evaluation time stays on the curve within +- margin_s.
std::vector<Pair> MakePairs(const std::vector<MapTrack>& maps, const std::vector<double>& t_base,
                            double dt, double margin_s) {
  std::vector<Pair> pairs;
  for (size_t i = 0; i < t_base.size(); ++i) {
    int m = 0;
    Eigen::Vector3d p;
    if (Lookup(maps, t_base[i] - dt, margin_s, &m, &p)) {
      pairs.push_back({static_cast<int>(i), m, t_base[i]});
    }
  }
  return pairs;
}

// The problem over the inlier pairs; the offset is constant unless dt_free.
std::unique_ptr<ceres::Problem> BuildProblem(const std::vector<MapTrack>& maps,
                                             const std::vector<GpsSample>& samples,
                                             const std::vector<Pair>& pairs,
                                             const std::vector<bool>& inlier, bool dt_free,
                                             double loss_scale, FineFit* fit) {
  auto problem = std::make_unique<ceres::Problem>();
  problem->AddParameterBlock(fit->dt, 1);
  for (SimBlocks& s : fit->sims) {
    problem->AddParameterBlock(s.log_scale, 1);
    problem->AddParameterBlock(s.q, 4, new ceres::EigenQuaternionManifold());
    problem->AddParameterBlock(s.t, 3);
  }
  // Shared by the residuals, owned by the problem; none (plain least squares) when
  // loss_scale <= 0, for the covariance over the inliers.
  ceres::LossFunction* loss = loss_scale > 0.0 ? new ceres::CauchyLoss(loss_scale) : nullptr;
  for (const Pair& pr : pairs) {
    if (!inlier[pr.fix]) continue;
    const GpsSample& s = samples[pr.fix];
    auto* cost = new ceres::AutoDiffCostFunction<FixCost, 3, 1, 1, 4, 3>(
        new FixCost(&maps[pr.map].track, pr.t_base_s, s.p_in_enu, s.sigma_m));
    SimBlocks& b = fit->sims[pr.map];
    problem->AddResidualBlock(cost, loss, fit->dt, b.log_scale, b.q, b.t);
  }
  for (size_t m = 0; m < maps.size(); ++m) {
    if (!(maps[m].nadir_inv_sigma > 0.0)) continue;
    for (const Eigen::Vector3d& a : maps[m].axes) {
      problem->AddResidualBlock(new ceres::AutoDiffCostFunction<NadirCost, 2, 4>(
                                    new NadirCost(a, maps[m].nadir_inv_sigma)),
                                nullptr, fit->sims[m].q);
    }
  }
  if (!dt_free) problem->SetParameterBlockConstant(fit->dt);
  return problem;
}

bool Solve(ceres::Problem* problem, int max_iterations) {
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = max_iterations;
  options.logging_type = ceres::SILENT;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, problem, &summary);
  VLOG(2) << summary.BriefReport();
  return summary.IsSolutionUsable();
}

// Residual of one pair at the current fit: metres (ENU) into *r; false off the trajectory.
bool PairResidual(const std::vector<MapTrack>& maps, const std::vector<GpsSample>& samples,
                  const Pair& pr, const FineFit& fit, Eigen::Vector3d* r) {
  Eigen::Vector3d p_local;
  if (!maps[pr.map].track.Evaluate(pr.t_base_s - fit.dt[0], &p_local)) return false;
  *r = samples[pr.fix].p_in_enu - fit.sims[pr.map].Get() * p_local;
  return true;
}

struct Classification {
  int inliers = 0;
  int outliers = 0;
  double sum_sq_m = 0.0;    // inliers, axes used
  double sum_chi2 = 0.0;    // inliers, normalised
  int components = 0;       // inlier residual components that carry information
};

// Outlier: farther than gate_m (on the axes with information) AND chi2 above chi2_gate.
Classification Classify(const std::vector<MapTrack>& maps, const std::vector<GpsSample>& samples,
                        const std::vector<Pair>& pairs, const FineFit& fit, double gate_m,
                        double chi2_gate, std::vector<bool>* inlier) {
  Classification c;
  for (const Pair& pr : pairs) {
    const GpsSample& s = samples[pr.fix];
    Eigen::Vector3d r;
    if (!PairResidual(maps, samples, pr, fit, &r)) {
      (*inlier)[pr.fix] = false;
      continue;
    }
    const double dist_sq = s.has_vertical ? r.squaredNorm() : r.head<2>().squaredNorm();
    const double chi2 = r.cwiseQuotient(s.sigma_m).squaredNorm();
    const bool out = dist_sq > gate_m * gate_m && chi2 > chi2_gate;
    (*inlier)[pr.fix] = !out;
    if (out) {
      ++c.outliers;
      continue;
    }
    ++c.inliers;
    c.sum_sq_m += dist_sq;
    c.sum_chi2 += chi2;
    c.components += s.has_vertical ? 3 : 2;
  }
  return c;
}

// Observability of the offset: the variance inflation factor of its Jacobian column against
// the Sim3 columns, 1 / (1 - R^2) = H00 / (H00 - h^T Hrr^-1 h), from J^T J (robust weights
// applied). Infinite when the column is explained by the others. *info = H00 - h^T Hrr^-1 h
// (the information on dt with the Sim3s free).
double OffsetVif(ceres::Problem* problem, FineFit* fit, double* info) {
  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks.push_back(fit->dt);
  for (SimBlocks& s : fit->sims) {
    eval.parameter_blocks.push_back(s.log_scale);
    eval.parameter_blocks.push_back(s.q);
    eval.parameter_blocks.push_back(s.t);
  }
  eval.apply_loss_function = true;
  ceres::CRSMatrix crs;
  *info = 0.0;
  if (!problem->Evaluate(eval, nullptr, nullptr, nullptr, &crs)) {
    return std::numeric_limits<double>::infinity();
  }
  Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int row = 0; row < crs.num_rows; ++row) {
    for (int k = crs.rows[row]; k < crs.rows[row + 1]; ++k) jac(row, crs.cols[k]) = crs.values[k];
  }
  const Eigen::MatrixXd h = jac.transpose() * jac;
  const long n = h.rows() - 1;
  const double h00 = h(0, 0);
  if (!(h00 > 0.0)) return std::numeric_limits<double>::infinity();
  const Eigen::VectorXd hr0 = h.block(1, 0, n, 1);
  const Eigen::MatrixXd hrr = h.block(1, 1, n, n);
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(hrr);
  if (ldlt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  *info = h00 - hr0.dot(ldlt.solve(hr0));
  if (!(*info > 1e-12 * h00)) return std::numeric_limits<double>::infinity();
  return h00 / *info;
}

// Dense SVD copes with a rank-deficient Sim3 (a map whose rotation the fixes do not fix).
ceres::Covariance::Options DenseCovarianceOptions() {
  ceres::Covariance::Options options;
  options.algorithm_type = ceres::DENSE_SVD;
  options.null_space_rank = -1;
  options.min_reciprocal_condition_number = 1e-14;
  return options;
}

// 1-sigma of the offset from ceres::Covariance (dense SVD: copes with a rank-deficient
// Sim3); NaN when it cannot be computed.
double OffsetSigma(ceres::Problem* problem, FineFit* fit) {
  ceres::Covariance covariance(DenseCovarianceOptions());
  const std::vector<std::pair<const double*, const double*>> blocks = {{fit->dt, fit->dt}};
  double var = std::numeric_limits<double>::quiet_NaN();
  if (!covariance.Compute(blocks, problem) || !covariance.GetCovarianceBlock(fit->dt, fit->dt, &var)) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return var >= 0.0 ? std::sqrt(var) : std::numeric_limits<double>::quiet_NaN();
}

// One trajectory per SLAM map on seconds from the earliest keyframe (*kf_origin); maps with
// fewer than 3 keyframes or collinear ones are left out and named in *notes.
std::vector<MapTrack> BuildMapTracks(const std::map<int64_t, SyncKeyframe>& keyframes,
                                     const TimeSyncOptions& options, TimestampNs* kf_origin,
                                     std::string* notes) {
  *kf_origin = keyframes.begin()->second.t_v_ns;
  std::map<int, std::vector<const SyncKeyframe*>> by_map;
  for (const auto& [id, kf] : keyframes) {
    *kf_origin = std::min(*kf_origin, kf.t_v_ns);
    by_map[kf.map_id].push_back(&kf);
  }
  std::vector<MapTrack> maps;
  char buf[200];
  for (auto& [map_id, kfs] : by_map) {
    std::sort(kfs.begin(), kfs.end(),
              [](const SyncKeyframe* a, const SyncKeyframe* b) { return a->t_v_ns < b->t_v_ns; });
    MapTrack mt;
    mt.map_id = map_id;
    std::vector<double> times;
    for (const SyncKeyframe* kf : kfs) {
      if (!mt.t_v_ns.empty() && kf->t_v_ns == mt.t_v_ns.back()) continue;  // same instant
      mt.t_v_ns.push_back(kf->t_v_ns);
      times.push_back(NsToSeconds(kf->t_v_ns - *kf_origin));
      mt.positions.push_back(kf->position_in_local);
      if (kf->optical_axis_in_local.squaredNorm() > 0.0) mt.axes.push_back(kf->optical_axis_in_local.normalized());
    }
    const double planarity = Planarity(mt.positions);
    if (mt.positions.size() < 3 || planarity <= options.min_planarity) {
      std::snprintf(buf, sizeof(buf), "%smap %d not fitted: %zu keyframes, %s (planarity %.2g)",
                    notes->empty() ? "" : "; ", map_id, mt.positions.size(),
                    mt.positions.size() < 3 ? "too few" : "collinear", planarity);
      *notes += buf;
      continue;
    }
    mt.track = HermiteTrack(std::move(times), mt.positions, options.max_keyframe_gap_s);
    maps.push_back(std::move(mt));
  }
  return maps;
}

// Coarse search: the grid over `centre_dt` +- `half_window_s` (offsets from the search
// centre; kept inside the window), then a grid ten times finer around the best; the single
// offset 0 when t_vg is known.
Candidate CoarseSearch(const std::vector<MapTrack>& maps, const std::vector<GpsSample>& samples,
                       const std::vector<double>& t_base, const TimeSyncOptions& options,
                       double centre_dt, double half_window_s) {
  const double gate = options.outlier_gate_m;
  if (options.known_t_vg_s) return EvaluateOffset(0.0, maps, samples, t_base, gate);
  const double step = options.coarse_step_s;
  std::vector<Candidate> cands;
  const int n = static_cast<int>(std::floor(half_window_s / step + 1e-9));
  for (int k = -n; k <= n; ++k) {
    const double dt = centre_dt + k * step;
    if (std::abs(dt) > options.search_window_s + 1e-9) continue;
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

// Two rounds of pair + solve + classify from the current fit; the second round without the
// outliers of the first. False when a solve fails or too few fixes pair.
bool FitRounds(const std::vector<MapTrack>& maps, const std::vector<GpsSample>& samples,
               const std::vector<double>& t_base, bool dt_free, double margin_s,
               const TimeSyncOptions& options, FineFit* fit, std::vector<bool>* inlier,
               std::vector<Pair>* pairs, Classification* cls) {
  for (int round = 0; round < 2; ++round) {
    *pairs = MakePairs(maps, t_base, fit->dt[0], margin_s);
    std::unique_ptr<ceres::Problem> problem =
        BuildProblem(maps, samples, *pairs, *inlier, dt_free, options.robust_loss_scale, fit);
    if (problem->NumResiduals() < 3 * kMinPairsPerMap ||
        !Solve(problem.get(), options.max_iterations)) {
      return false;
    }
    *cls = Classify(maps, samples, *pairs, *fit, options.outlier_gate_m, options.chi2_gate, inlier);
  }
  return true;
}

// Turns the nadir prior on (MapTrack::nadir_inv_sigma) for each map whose keyframes' mean
// viewing direction, under the GPS-only fit in *fit, is within 3 sigma of straight down:
// sigma from the fit's tilt covariance (times variance_factor) and the prior's on the mean
// (nadir_sigma / sqrt(n)). Says what it decided in *notes; true when some map takes it.
bool ChooseNadirPrior(std::vector<MapTrack>* maps, const std::vector<GpsSample>& samples,
                      const std::vector<Pair>& pairs, const std::vector<bool>& inlier, bool dt_free,
                      double variance_factor, const TimeSyncOptions& options, FineFit* fit,
                      std::string* notes) {
  constexpr int kMinAxes = 5;
  const double sigma_rad = options.nadir_sigma_deg * M_PI / 180.0;
  if (!(sigma_rad > 0.0)) return false;
  std::unique_ptr<ceres::Problem> problem = BuildProblem(*maps, samples, pairs, inlier, dt_free, 0.0, fit);
  ceres::Covariance covariance(DenseCovarianceOptions());
  std::vector<std::pair<const double*, const double*>> blocks;
  for (SimBlocks& b : fit->sims) blocks.push_back({b.q, b.q});
  const bool have_cov = covariance.Compute(blocks, problem.get());
  bool any = false;
  char buf[240];
  for (size_t m = 0; m < maps->size(); ++m) {
    MapTrack& mt = (*maps)[m];
    if (static_cast<int>(mt.axes.size()) < kMinAxes) continue;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& a : mt.axes) mean += a;
    const Eigen::Vector3d down_local = fit->sims[m].Get().rotation * mean.normalized();
    const double tilt = std::acos(std::clamp(-down_local.z(), -1.0, 1.0));
    // Tangent of EigenQuaternionManifold: Plus(q, d) = [cos|d|, sin|d| d/|d|] * q, so a
    // rotation by angle 2|d| about d in ENU; the tilt is about east and north.
    double cov[9];
    double gps_var = std::numeric_limits<double>::infinity();
    if (have_cov && covariance.GetCovarianceBlockInTangentSpace(fit->sims[m].q, fit->sims[m].q, cov)) {
      const Eigen::Matrix2d c = Eigen::Map<Eigen::Matrix3d>(cov).topLeftCorner<2, 2>();
      gps_var = 4.0 * variance_factor * Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(c).eigenvalues().maxCoeff();
    }
    const double prior_var = sigma_rad * sigma_rad / static_cast<double>(mt.axes.size());
    const double gate = 3.0 * std::sqrt(gps_var + prior_var);
    if (tilt <= gate) {
      mt.nadir_inv_sigma = 1.0 / sigma_rad;
      any = true;
      std::snprintf(buf, sizeof(buf), "%snadir prior on map %d (the GPS alone tilts its cameras %.2f deg)",
                    notes->empty() ? "" : "; ", mt.map_id, tilt * 180.0 / M_PI);
    } else {
      std::snprintf(buf, sizeof(buf),
                    "%sno nadir prior on map %d: its cameras look %.2f deg from straight down, more "
                    "than the GPS fit allows (%.2f deg)",
                    notes->empty() ? "" : "; ", mt.map_id, tilt * 180.0 / M_PI, gate * 180.0 / M_PI);
    }
    *notes += buf;
  }
  return any;
}

}  // namespace

Georeference TimeSync::Estimate(bool local) {
  Georeference g;
  g.vertical = ToString(track_.vertical());
  const std::vector<GpsSample>& samples = track_.samples();
  if (samples.empty()) {
    g.status = "no GPS fixes";
    return g;
  }
  if (keyframes_.size() < 3) {
    g.status = "fewer than 3 keyframes";
    return g;
  }
  TimestampNs kf_origin = 0;
  std::string notes;
  char buf[200];
  std::vector<MapTrack> maps = BuildMapTracks(keyframes_, options_, &kf_origin, &notes);
  if (maps.empty()) {
    g.status = "no map to fit: " + notes;
    return g;
  }
  std::vector<double> t_base(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) {
    t_base[i] = NsToSeconds(samples[i].t_g_ns - center_ns_ - kf_origin);
  }

  const bool known = options_.known_t_vg_s.has_value();
  const Candidate best =
      local ? CoarseSearch(maps, samples, t_base, options_, NsToSeconds(observable_t_vg_ns_ - center_ns_),
                           options_.local_search_s)
            : CoarseSearch(maps, samples, t_base, options_, 0.0, options_.search_window_s);
  if (best.sims.empty()) {
    g.status = "GPS and keyframes do not overlap in time within the search window";
    if (!notes.empty()) g.status += "; " + notes;
    return g;
  }
  // Keep the maps the coarse stage could fit.
  std::vector<MapTrack> fitted;
  FineFit fit;
  fit.dt[0] = best.dt;
  for (size_t m = 0; m < maps.size(); ++m) {
    const auto it = best.sims.find(static_cast<int>(m));
    if (it == best.sims.end()) {
      std::snprintf(buf, sizeof(buf), "%smap %d not fitted: too few fixes",
                    notes.empty() ? "" : "; ", maps[m].map_id);
      notes += buf;
      continue;
    }
    fitted.push_back(std::move(maps[m]));
    fit.sims.emplace_back();
    fit.sims.back().Set(it->second);
  }

  // Fine: two rounds of solve + classify; the second without the outliers of the first.
  std::vector<bool> inlier(samples.size(), true);
  std::vector<Pair> pairs;
  Classification cls;
  if (!FitRounds(fitted, samples, t_base, !known, known ? 0.0 : kEdgeMarginS, options_, &fit,
                 &inlier, &pairs, &cls)) {
    g.status = "fine fit failed (" + std::to_string(pairs.size()) + " fixes paired)";
    return g;
  }
  const int num_params = (known ? 0 : 1) + 7 * static_cast<int>(fit.sims.size());
  auto variance_factor_of = [num_params](const Classification& c) {
    return std::max(1.0, c.sum_chi2 / std::max(1, c.components - num_params));
  };
  if (ChooseNadirPrior(&fitted, samples, pairs, inlier, !known, variance_factor_of(cls), options_, &fit, &notes) &&
      !FitRounds(fitted, samples, t_base, !known, known ? 0.0 : kEdgeMarginS, options_, &fit, &inlier,
                 &pairs, &cls)) {
    g.status = "fine fit with the nadir prior failed (" + std::to_string(pairs.size()) + " fixes paired)";
    return g;
  }
  const double variance_factor = variance_factor_of(cls);
  // The covariance and observability on the inliers without the robust loss: the outliers are
  // out, and Cauchy's down-weighting of good fixes would inflate sigma by ~15-30 %.
  std::unique_ptr<ceres::Problem> problem =
      BuildProblem(fitted, samples, pairs, inlier, !known, 0.0, &fit);
  if (known) {
    g.t_vg_known = true;
    g.t_vg_observable = true;
    g.t_vg_sigma_s = 0.0;
  } else {
    double info = 0.0;
    g.t_vg_vif = OffsetVif(problem.get(), &fit, &info);
    double sigma = OffsetSigma(problem.get(), &fit);
    if (!std::isfinite(sigma) && info > 0.0) sigma = 1.0 / std::sqrt(info);
    sigma *= std::sqrt(variance_factor);
    g.t_vg_sigma_s = sigma;
    g.t_vg_observable = std::isfinite(g.t_vg_vif) && g.t_vg_vif <= options_.max_t_vg_vif &&
                        std::isfinite(sigma) && sigma <= options_.max_t_vg_sigma_s;
    const double edge = options_.search_window_s - 0.5 * options_.coarse_step_s;
    if (g.t_vg_observable && options_.search_window_s > 0.0 && std::abs(fit.dt[0]) >= edge) {
      std::snprintf(buf, sizeof(buf),
                    "t_vg %.3f s from the search centre, at the edge of the window (+-%.1f s): "
                    "the offset is probably outside; widen search_window_s or set "
                    "search_center_s", fit.dt[0], options_.search_window_s);
      g.status = buf;
      return g;
    }
    if (!g.t_vg_observable) {
      // Do not invent an offset: keep the last observable one (same clocks), else the prior,
      // and fit the Sim3s alone.
      g.t_vg_sigma_s = std::numeric_limits<double>::quiet_NaN();
      fit.dt[0] = (published_.valid && published_.t_vg_observable)
                      ? NsToSeconds(published_t_vg_ns_ - center_ns_) : 0.0;
      std::fill(inlier.begin(), inlier.end(), true);
      if (!FitRounds(fitted, samples, t_base, false, 0.0, options_, &fit, &inlier, &pairs, &cls)) {
        g.status = "Sim3 fit at the prior offset failed";
        return g;
      }
      std::snprintf(buf, sizeof(buf), "%st_vg not observable (vif %.3g): kept at the prior",
                    notes.empty() ? "" : "; ", g.t_vg_vif);
      notes += buf;
    }
  }
  // Results; the GPS track forgets the outliers among the fixes this fit judged.
  last_t_vg_ns_ = center_ns_ + SecondsToNs(fit.dt[0]);
  g.t_vg_s = NsToSeconds(last_t_vg_ns_);
  if (g.t_vg_observable && !known) {
    have_observable_ = true;
    observable_t_vg_ns_ = last_t_vg_ns_;
  }
  for (size_t m = 0; m < fitted.size(); ++m) g.enu_from_local[fitted[m].map_id] = fit.sims[m].Get();
  g.fixes_used = cls.inliers;
  g.fixes_rejected = cls.outliers;
  g.residual_rms_m = cls.components > 0
      ? std::sqrt(cls.sum_sq_m / std::max(1, cls.inliers)) : 0.0;
  std::vector<bool> usable(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) usable[i] = track_.usable(i);
  for (const Pair& pr : pairs) usable[pr.fix] = inlier[pr.fix];
  track_.SetUsable(usable);
  for (const auto& [id, kf] : keyframes_) {
    if (g.enu_from_local.count(kf.map_id) && track_.PositionAt(kf.t_v_ns + last_t_vg_ns_, nullptr)) {
      ++g.keyframes_used;
    }
  }
  g.valid = true;
  g.status = notes;
  return g;
}


}  // namespace orthofuse
