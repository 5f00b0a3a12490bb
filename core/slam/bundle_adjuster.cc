#include "core/slam/bundle_adjuster.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <utility>

#include "core/slam/internal/bundle_adjuster_cost.h"

namespace orthofuse {
namespace {

using ba_internal::kMinDepth;
// ORB-SLAM's pose optimisation: 4 rounds of 10 iterations.
constexpr int kPoseRounds = 4;
constexpr int kPoseIterationsPerRound = 10;
constexpr int kMinPoseObservations = 3;

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

bool AllFinite(const Eigen::Ref<const Eigen::VectorXd>& v) { return v.allFinite(); }

bool IntrinsicsValid(const PinholeIntrinsics& k, std::string* reason) {
  if (!(k.fx > 0.0) || !(k.fy > 0.0) || !std::isfinite(k.fx) || !std::isfinite(k.fy) ||
      !std::isfinite(k.cx) || !std::isfinite(k.cy)) {
    *reason = "intrinsics must be finite with fx, fy > 0";
    return false;
  }
  return true;
}

bool PoseValid(const Rigid3d& pose) {
  return AllFinite(pose.rotation.coeffs()) && AllFinite(pose.translation) &&
         pose.rotation.coeffs().norm() > 1e-6;
}

// Id -> index into the problem's vector, as a sorted array (one allocation, cache friendly;
// a few thousand ids per solve).
class IdIndex {
 public:
  // False (with the id named in *reason) when an id appears twice.
  template <typename T>
  bool Build(const std::vector<T>& items, const char* what, std::string* reason) {
    sorted_.resize(items.size());
    for (size_t i = 0; i < items.size(); ++i) sorted_[i] = {items[i].id, static_cast<int>(i)};
    std::sort(sorted_.begin(), sorted_.end());
    for (size_t i = 1; i < sorted_.size(); ++i) {
      if (sorted_[i].first == sorted_[i - 1].first) {
        *reason = std::string("duplicate ") + what + " id " + std::to_string(sorted_[i].first);
        return false;
      }
    }
    return true;
  }
  // The index of `id`, or -1.
  int Find(int64_t id) const {
    auto it = std::lower_bound(sorted_.begin(), sorted_.end(), std::make_pair(id, -1));
    return (it != sorted_.end() && it->first == id) ? it->second : -1;
  }

 private:
  std::vector<std::pair<int64_t, int>> sorted_;
};

using ba_internal::ReprojectionCostFunction;
using ba_internal::ReprojectionResidual;

void ToBlock(const Rigid3d& pose, BaPoseBlock* block) {
  const Eigen::Quaterniond q = pose.rotation.normalized();
  Eigen::Map<Eigen::Vector4d>(block->q) = q.coeffs();
  Eigen::Map<Eigen::Vector3d>(block->t) = pose.translation;
}

Rigid3d FromBlock(const BaPoseBlock& block) {
  return Rigid3d(Eigen::Quaterniond(block.q).normalized(), Eigen::Vector3d(block.t));
}

// Checks everything SolveBundleAdjustment needs before Ceres sees it (Ceres CHECK-fails on
// bad input) and resolves the observations' ids to indices.
bool ValidateProblem(const BundleAdjustmentProblem& problem, IdIndex* keyframe_index,
                     IdIndex* point_index, std::vector<int>* obs_keyframe,
                     std::vector<int>* obs_point, std::string* reason) {
  if (problem.keyframes.empty() || problem.observations.empty()) {
    *reason = "the problem has no keyframes or no observations";
    return false;
  }
  if (!IntrinsicsValid(problem.intrinsics, reason)) return false;
  if (!keyframe_index->Build(problem.keyframes, "keyframe", reason) ||
      !point_index->Build(problem.points, "point", reason)) {
    return false;
  }
  for (const BaKeyframe& kf : problem.keyframes) {
    if (!PoseValid(kf.cam_from_world)) {
      *reason = "keyframe " + std::to_string(kf.id) + " has a non-finite or zero pose";
      return false;
    }
  }
  for (const BaPoint& point : problem.points) {
    if (!AllFinite(point.p_in_world)) {
      *reason = "point " + std::to_string(point.id) + " is not finite";
      return false;
    }
  }
  obs_keyframe->resize(problem.observations.size());
  obs_point->resize(problem.observations.size());
  for (size_t i = 0; i < problem.observations.size(); ++i) {
    const BaObservation& obs = problem.observations[i];
    const std::string name = "observation " + std::to_string(i);
    (*obs_keyframe)[i] = keyframe_index->Find(obs.keyframe_id);
    (*obs_point)[i] = point_index->Find(obs.point_id);
    if ((*obs_keyframe)[i] < 0) {
      *reason = name + ": unknown keyframe id " + std::to_string(obs.keyframe_id);
      return false;
    }
    if ((*obs_point)[i] < 0) {
      *reason = name + ": unknown point id " + std::to_string(obs.point_id);
      return false;
    }
    if (!AllFinite(obs.pixel) || !(obs.sigma_px > 0.0) || !std::isfinite(obs.sigma_px)) {
      *reason = name + ": non-finite pixel or sigma_px not finite and > 0";
      return false;
    }
  }
  return true;
}

// The pixel error |projection - pixel| and the normalised chi2 of one observation; false
// when the point is behind the camera.
bool ObservationError(const PinholeIntrinsics& k, const BaPoseBlock& pose, const double* point,
                      const BaObservation& obs, double* error_sq_px, double* chi2) {
  const Eigen::Map<const Eigen::Quaterniond> q(pose.q);
  const Eigen::Vector3d p_in_cam =
      q * Eigen::Map<const Eigen::Vector3d>(point) + Eigen::Map<const Eigen::Vector3d>(pose.t);
  if (!(p_in_cam.z() > kMinDepth)) return false;
  const Eigen::Vector2d d(k.fx * p_in_cam.x() / p_in_cam.z() + k.cx - obs.pixel.x(),
                          k.fy * p_in_cam.y() / p_in_cam.z() + k.cy - obs.pixel.y());
  *error_sq_px = d.squaredNorm();
  *chi2 = *error_sq_px / (obs.sigma_px * obs.sigma_px);
  return true;
}

// The parameter blocks of one solve and what is needed to evaluate the observations.
struct BaState {
  std::vector<BaPoseBlock> poses;  // one per problem keyframe
  std::vector<double> points;      // 3 per problem point
  std::vector<int> obs_keyframe;   // per observation: index into poses
  std::vector<int> obs_point;      // per observation: index into points / 3
  std::vector<char> behind;        // per observation: behind the camera before solving
};

struct ErrorStats {
  double rms_px = 0.0;
  double inlier_rms_px = 0.0;
  int num_behind = 0;
};

// Evaluates every observation at the current blocks; fills `outliers` when given.
ErrorStats EvaluateObservations(const BundleAdjustmentProblem& problem, const BaState& state,
                                double outlier_chi2, std::vector<char>* behind,
                                std::vector<int>* outliers) {
  ErrorStats stats;
  double sum_sq = 0.0, inlier_sum_sq = 0.0;
  int n_front = 0, n_inlier = 0;
  for (size_t i = 0; i < problem.observations.size(); ++i) {
    double error_sq = 0.0, chi2 = 0.0;
    const bool front = ObservationError(problem.intrinsics, state.poses[state.obs_keyframe[i]],
                                        &state.points[3 * state.obs_point[i]],
                                        problem.observations[i], &error_sq, &chi2);
    if (behind != nullptr) (*behind)[i] = front ? 0 : 1;
    if (!front) {
      ++stats.num_behind;
      if (outliers != nullptr) outliers->push_back(static_cast<int>(i));
      continue;
    }
    sum_sq += error_sq;
    ++n_front;
    if (chi2 > outlier_chi2) {
      if (outliers != nullptr) outliers->push_back(static_cast<int>(i));
    } else {
      inlier_sum_sq += error_sq;
      ++n_inlier;
    }
  }
  stats.rms_px = n_front > 0 ? std::sqrt(sum_sq / n_front) : 0.0;
  stats.inlier_rms_px = n_inlier > 0 ? std::sqrt(inlier_sum_sq / n_inlier) : 0.0;
  return stats;
}

// Adds the pose and point blocks and the reprojection residuals; returns the number of
// non-fixed keyframes. `gauge_keyframe` (>= 0) is held constant in addition to fixed ones.
int BuildCeresProblem(const BundleAdjustmentProblem& problem, int gauge_keyframe,
                      double huber_threshold, BaState* state,
                      std::vector<ReprojectionResidual>* functors,
                      ceres::ParameterBlockOrdering* ordering, ceres::Problem* ceres_problem) {
  // One manifold and one loss for all blocks: the problem deletes shared objects once.
  ceres::Manifold* quaternion_manifold = new ceres::EigenQuaternionManifold;
  ceres::LossFunction* loss = new ceres::HuberLoss(huber_threshold);
  int num_free_keyframes = 0;
  for (size_t k = 0; k < problem.keyframes.size(); ++k) {
    BaPoseBlock& block = state->poses[k];
    ceres_problem->AddParameterBlock(block.q, 4, quaternion_manifold);
    ceres_problem->AddParameterBlock(block.t, 3);
    ordering->AddElementToGroup(block.q, 1);
    ordering->AddElementToGroup(block.t, 1);
    if (problem.keyframes[k].fixed || static_cast<int>(k) == gauge_keyframe) {
      ceres_problem->SetParameterBlockConstant(block.q);
      ceres_problem->SetParameterBlockConstant(block.t);
    } else {
      ++num_free_keyframes;
    }
  }
  std::vector<char> point_added(problem.points.size(), 0);
  functors->reserve(problem.observations.size());
  for (size_t i = 0; i < problem.observations.size(); ++i) {
    if (state->behind[i]) continue;
    const BaObservation& obs = problem.observations[i];
    const int pi = state->obs_point[i];
    double* point = &state->points[3 * pi];
    if (!point_added[pi]) {
      point_added[pi] = 1;
      ceres_problem->AddParameterBlock(point, 3);
      ordering->AddElementToGroup(point, 0);
      if (problem.points[pi].fixed) ceres_problem->SetParameterBlockConstant(point);
    }
    functors->emplace_back(problem.intrinsics, obs.pixel, obs.sigma_px, static_cast<int>(i));
    BaPoseBlock& pose = state->poses[state->obs_keyframe[i]];
    ceres_problem->AddResidualBlock(new ReprojectionCostFunction(&functors->back()), loss, pose.q,
                                    pose.t, point);
  }
  return num_free_keyframes;
}

// Blocks the extension added are neither points nor poses: they join the pose group so that
// the points stay the eliminated (independent) set.
void CompleteOrdering(const ceres::Problem& ceres_problem,
                      ceres::ParameterBlockOrdering* ordering) {
  std::vector<double*> blocks;
  ceres_problem.GetParameterBlocks(&blocks);
  for (double* block : blocks) {
    if (!ordering->IsMember(block)) ordering->AddElementToGroup(block, 1);
  }
}

// Pose-only optimisation: Levenberg-Marquardt on SE(3) with a left perturbation
// cam_from_world <- (Exp(w), v) * cam_from_world, i.e. p_in_cam <- Exp(w) p_in_cam + v.
class PoseSolver {
 public:
  PoseSolver(const PinholeIntrinsics& k, const std::vector<PoseObservation>& observations,
             double huber_threshold)
      : k_(k), obs_(observations), huber_(huber_threshold) {}

  // Runs up to `max_iterations` steps over the observations marked in `active`.
  void Run(const std::vector<bool>& active, int max_iterations, Eigen::Quaterniond* q,
           Eigen::Vector3d* t) const {
    Eigen::Matrix<double, 6, 6> h;
    Eigen::Matrix<double, 6, 1> g;
    double cost = Evaluate(active, *q, *t, &h, &g);
    double lambda = 1e-4;
    for (int it = 0; it < max_iterations; ++it) {
      Eigen::Matrix<double, 6, 6> damped = h;
      damped.diagonal() *= 1.0 + lambda;
      damped.diagonal().array() += 1e-12;
      const Eigen::Matrix<double, 6, 1> delta = damped.ldlt().solve(-g);
      if (!delta.allFinite()) return;
      const double angle = delta.head<3>().norm();
      const Eigen::Quaterniond dq =
          angle > 1e-15 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, delta.head<3>() / angle))
                        : Eigen::Quaterniond::Identity();
      const Eigen::Quaterniond q_new = (dq * *q).normalized();
      const Eigen::Vector3d t_new = dq * *t + delta.tail<3>();
      Eigen::Matrix<double, 6, 6> h_new;
      Eigen::Matrix<double, 6, 1> g_new;
      const double cost_new = Evaluate(active, q_new, t_new, &h_new, &g_new);
      if (cost_new <= cost) {
        const bool converged = cost - cost_new <= 1e-10 * cost || delta.norm() < 1e-12;
        *q = q_new;
        *t = t_new;
        h = h_new;
        g = g_new;
        cost = cost_new;
        lambda = std::max(lambda * 0.1, 1e-9);
        if (converged) return;
      } else {
        lambda *= 10.0;
        if (lambda > 1e8) return;
      }
    }
  }

  // The normalised chi2 of observation i, or a negative value when it is behind the camera.
  double Chi2(size_t i, const Eigen::Matrix3d& r, const Eigen::Vector3d& t) const {
    const Eigen::Vector3d p = r * obs_[i].p_in_world + t;
    if (!(p.z() > kMinDepth)) return -1.0;
    const double inv_sigma = 1.0 / obs_[i].sigma_px;
    const double ex = (k_.fx * p.x() / p.z() + k_.cx - obs_[i].pixel.x()) * inv_sigma;
    const double ey = (k_.fy * p.y() / p.z() + k_.cy - obs_[i].pixel.y()) * inv_sigma;
    return ex * ex + ey * ey;
  }

 private:
  // Robust cost sum rho(chi2) and the IRLS normal equations (g2o's robust-kernel weighting).
  double Evaluate(const std::vector<bool>& active, const Eigen::Quaterniond& q,
                  const Eigen::Vector3d& t, Eigen::Matrix<double, 6, 6>* h,
                  Eigen::Matrix<double, 6, 1>* g) const {
    const Eigen::Matrix3d r = q.toRotationMatrix();
    h->setZero();
    g->setZero();
    double cost = 0.0;
    const double huber_sq = huber_ * huber_;
    for (size_t i = 0; i < obs_.size(); ++i) {
      if (!active[i]) continue;
      const Eigen::Vector3d p = r * obs_[i].p_in_world + t;
      if (!(p.z() > kMinDepth)) {
        // No gradient there, but a high constant cost, so that a step that pushes an active
        // point behind the camera does not look like progress; re-classified after the round.
        cost += 2.0 * huber_ * 1e3 - huber_sq;
        continue;
      }
      const double inv_sigma = 1.0 / obs_[i].sigma_px;
      const double inv_z = 1.0 / p.z();
      const Eigen::Vector2d e((k_.fx * p.x() * inv_z + k_.cx - obs_[i].pixel.x()) * inv_sigma,
                              (k_.fy * p.y() * inv_z + k_.cy - obs_[i].pixel.y()) * inv_sigma);
      const double chi2 = e.squaredNorm();
      double weight = 1.0;
      if (chi2 <= huber_sq) {
        cost += chi2;
      } else {
        const double norm = std::sqrt(chi2);
        cost += 2.0 * huber_ * norm - huber_sq;
        weight = huber_ / norm;
      }
      // d e / d p_in_cam, then d p_in_cam / d (w, v) = [-[p]x | I].
      Eigen::Matrix<double, 2, 3> de_dp;
      de_dp << k_.fx * inv_z, 0.0, -k_.fx * p.x() * inv_z * inv_z, 0.0, k_.fy * inv_z,
          -k_.fy * p.y() * inv_z * inv_z;
      de_dp *= inv_sigma;
      Eigen::Matrix<double, 2, 6> j;
      j.leftCols<3>() << de_dp.col(2) * p.y() - de_dp.col(1) * p.z(),
          de_dp.col(0) * p.z() - de_dp.col(2) * p.x(), de_dp.col(1) * p.x() - de_dp.col(0) * p.y();
      j.rightCols<3>() = de_dp;
      h->noalias() += weight * j.transpose() * j;
      g->noalias() += weight * j.transpose() * e;
    }
    return cost;
  }

  const PinholeIntrinsics& k_;
  const std::vector<PoseObservation>& obs_;
  const double huber_;
};

bool PoseInputValid(const PinholeIntrinsics& intrinsics,
                    const std::vector<PoseObservation>& observations,
                    const BundleAdjustmentOptions& options, const Rigid3d& cam_from_world,
                    std::string* reason) {
  if (!options.Check(reason) || !IntrinsicsValid(intrinsics, reason)) return false;
  if (!PoseValid(cam_from_world)) {
    *reason = "non-finite or zero initial pose";
    return false;
  }
  for (size_t i = 0; i < observations.size(); ++i) {
    const PoseObservation& obs = observations[i];
    if (!AllFinite(obs.p_in_world) || !AllFinite(obs.pixel) || !(obs.sigma_px > 0.0) ||
        !std::isfinite(obs.sigma_px)) {
      *reason = "observation " + std::to_string(i) + " is not finite or has sigma_px <= 0";
      return false;
    }
  }
  return true;
}

void LoadState(const BundleAdjustmentProblem& problem, BaState* state) {
  state->poses.resize(problem.keyframes.size());
  for (size_t k = 0; k < problem.keyframes.size(); ++k) {
    ToBlock(problem.keyframes[k].cam_from_world, &state->poses[k]);
  }
  state->points.resize(3 * problem.points.size());
  for (size_t i = 0; i < problem.points.size(); ++i) {
    Eigen::Map<Eigen::Vector3d>(&state->points[3 * i]) = problem.points[i].p_in_world;
  }
}

// Writes the solved blocks back; fixed keyframes and points (and the gauge keyframe) keep
// their exact input values.
void StoreState(const BaState& state, int gauge_keyframe, BundleAdjustmentProblem* problem) {
  for (size_t k = 0; k < problem->keyframes.size(); ++k) {
    if (!problem->keyframes[k].fixed && static_cast<int>(k) != gauge_keyframe) {
      problem->keyframes[k].cam_from_world = FromBlock(state.poses[k]);
    }
  }
  for (size_t i = 0; i < problem->points.size(); ++i) {
    if (!problem->points[i].fixed) {
      problem->points[i].p_in_world = Eigen::Map<const Eigen::Vector3d>(&state.points[3 * i]);
    }
  }
}

// Stops the solve once options.abort reads true (after min_iterations_before_abort).
class AbortCallback : public ceres::IterationCallback {
 public:
  AbortCallback(const std::atomic<bool>* abort, int min_iterations)
      : abort_(abort), min_iterations_(min_iterations) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (summary.iteration < min_iterations_ || !abort_->load(std::memory_order_relaxed)) {
      return ceres::SOLVER_CONTINUE;
    }
    aborted = true;
    return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
  }
  bool aborted = false;

 private:
  const std::atomic<bool>* abort_;
  const int min_iterations_;
};

// Runs Ceres once, then (options.refine_without_outliers) once more with the first pass's
// outliers switched off, as ORB-SLAM's local BA does: the Huber loss bounds an outlier's pull
// but does not remove it. False (with Ceres' message in s->message) when a pass fails.
bool RunSolver(const BundleAdjustmentOptions& options, const BundleAdjustmentProblem& problem,
               int num_free_keyframes, std::shared_ptr<ceres::ParameterBlockOrdering> ordering,
               Clock::time_point start, BaState* state, std::vector<ReprojectionResidual>* functors,
               ceres::Problem* ceres_problem, BundleAdjustmentSummary* s) {
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = num_free_keyframes <= options.dense_schur_max_keyframes
                                          ? ceres::DENSE_SCHUR
                                          : ceres::SPARSE_SCHUR;
  solver_options.linear_solver_ordering = std::move(ordering);
  // The first pass only has to bring the outliers out (ORB-SLAM: 5 iterations); running it
  // to convergence costs many iterations when points with a gross observation drift.
  solver_options.max_num_iterations =
      options.refine_without_outliers
          ? std::min(options.max_iterations, options.first_pass_iterations)
          : options.max_iterations;
  solver_options.max_solver_time_in_seconds = options.max_solver_time_s;
  solver_options.num_threads = options.num_threads;
  solver_options.logging_type = VLOG_IS_ON(3) ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = VLOG_IS_ON(3);
  const int passes = options.refine_without_outliers ? 2 : 1;
  std::vector<int> outliers;
  std::unique_ptr<AbortCallback> abort;
  if (options.abort != nullptr) {
    abort = std::make_unique<AbortCallback>(options.abort, options.min_iterations_before_abort);
    solver_options.callbacks.push_back(abort.get());
  }
  for (int pass = 0; pass < passes; ++pass) {
    if (pass > 0) {
      if (options.abort != nullptr && options.abort->load(std::memory_order_relaxed)) {
        s->aborted = true;
        break;
      }
      EvaluateObservations(problem, *state, options.outlier_chi2, nullptr, &outliers);
      const double remaining_s = options.max_solver_time_s - SecondsSince(start);
      if (outliers.empty() || remaining_s <= 0.0) break;
      // Both lists are in ascending observation order.
      auto next = outliers.begin();
      for (ReprojectionResidual& f : *functors) {
        while (next != outliers.end() && *next < f.observation) ++next;
        f.active = next == outliers.end() || *next != f.observation;
      }
      solver_options.max_solver_time_in_seconds = remaining_s;
      solver_options.max_num_iterations = options.max_iterations;
    }
    ceres::Solver::Summary ceres_summary;
    ceres::Solve(solver_options, ceres_problem, &ceres_summary);
    VLOG(2) << "pass " << pass << ": " << ceres_summary.FullReport();
    s->iterations += ceres_summary.num_successful_steps + ceres_summary.num_unsuccessful_steps;
    if (abort != nullptr && abort->aborted) s->aborted = true;
    if (!ceres_summary.IsSolutionUsable()) {
      s->message = "Ceres: " + ceres_summary.message;
      return false;
    }
  }
  return true;
}

}  // namespace

int OptimizePose(const PinholeIntrinsics& intrinsics,
                 const std::vector<PoseObservation>& observations,
                 const BundleAdjustmentOptions& options, Rigid3d* cam_from_world,
                 std::vector<bool>* inliers) {
  if (cam_from_world == nullptr || inliers == nullptr) {
    LOG(WARNING) << "OptimizePose: null output";
    return 0;
  }
  inliers->assign(observations.size(), false);
  if (static_cast<int>(observations.size()) < kMinPoseObservations) return 0;
  std::string reason;
  if (!PoseInputValid(intrinsics, observations, options, *cam_from_world, &reason)) {
    LOG(WARNING) << "OptimizePose: invalid input: " << reason;
    return 0;
  }
  const PoseSolver solver(intrinsics, observations, options.huber_threshold);
  Eigen::Quaterniond q = cam_from_world->rotation.normalized();
  Eigen::Vector3d t = cam_from_world->translation;
  inliers->assign(observations.size(), true);
  const int iterations = std::min(options.max_iterations, kPoseIterationsPerRound);
  int num_inliers = 0;
  for (int round = 0; round < kPoseRounds; ++round) {
    solver.Run(*inliers, iterations, &q, &t);
    // Re-classify every observation with the new pose, as ORB-SLAM does.
    const Eigen::Matrix3d r = q.toRotationMatrix();
    num_inliers = 0;
    for (size_t i = 0; i < observations.size(); ++i) {
      const double chi2 = solver.Chi2(i, r, t);
      (*inliers)[i] = chi2 >= 0.0 && chi2 <= options.outlier_chi2;
      num_inliers += (*inliers)[i] ? 1 : 0;
    }
    if (num_inliers < kMinPoseObservations) break;
  }
  *cam_from_world = Rigid3d(q, t);
  return num_inliers;
}

bool BundleAdjustmentOptions::Check(std::string* reason) const {
  std::string why;
  if (!(huber_threshold > 0.0) || !std::isfinite(huber_threshold)) {
    why = "huber_threshold must be finite and > 0";
  } else if (!(outlier_chi2 > 0.0) || !std::isfinite(outlier_chi2)) {
    why = "outlier_chi2 must be finite and > 0";
  } else if (max_iterations < 1) {
    why = "max_iterations must be >= 1";
  } else if (num_threads < 1) {
    why = "num_threads must be >= 1";
  } else if (!(max_solver_time_s > 0.0)) {
    why = "max_solver_time_s must be > 0";
  } else if (dense_schur_max_keyframes < 0) {
    why = "dense_schur_max_keyframes must be >= 0";
  } else if (first_pass_iterations < 1) {
    why = "first_pass_iterations must be >= 1";
  } else if (min_iterations_before_abort < 0) {
    why = "min_iterations_before_abort must be >= 0";
  }
  if (reason != nullptr) *reason = why;
  return why.empty();
}

std::string BundleAdjustmentSummary::BriefReport() const {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer),
                "BA: %d kf (%d fixed), %d pts, rms %.2f -> %.2f px, %d it, %d outliers, %.1f ms",
                num_keyframes, num_fixed_keyframes, num_points, initial_rms_px, final_rms_px,
                iterations, num_outliers, 1e3 * solve_time_s);
  std::string report = buffer;
  if (aborted) report += ", aborted";
  if (!usable) report += ", not usable: " + message;
  return report;
}

bool SolveBundleAdjustment(const BundleAdjustmentOptions& options, BundleAdjustmentProblem* problem,
                           BundleAdjustmentExtension* extension, BundleAdjustmentSummary* summary,
                           std::vector<int>* outlier_observations) {
  const Clock::time_point start = Clock::now();
  BundleAdjustmentSummary local_summary;
  BundleAdjustmentSummary& s = summary != nullptr ? *summary : local_summary;
  s = BundleAdjustmentSummary();
  if (outlier_observations != nullptr) outlier_observations->clear();
  std::string reason;
  IdIndex keyframe_index, point_index;
  BaState state;
  if (problem == nullptr) {
    reason = "no problem given";
  } else if (options.Check(&reason)) {
    ValidateProblem(*problem, &keyframe_index, &point_index, &state.obs_keyframe, &state.obs_point,
                    &reason);
  }
  if (!reason.empty()) {
    s.message = "invalid bundle adjustment input: " + reason;
    LOG(WARNING) << s.message;
    return false;
  }

  s.num_keyframes = static_cast<int>(problem->keyframes.size());
  s.num_points = static_cast<int>(problem->points.size());
  s.num_observations = static_cast<int>(problem->observations.size());
  LoadState(*problem, &state);
  for (const BaKeyframe& kf : problem->keyframes) s.num_fixed_keyframes += kf.fixed ? 1 : 0;
  state.behind.resize(problem->observations.size());
  const ErrorStats before =
      EvaluateObservations(*problem, state, options.outlier_chi2, &state.behind, nullptr);
  s.initial_rms_px = before.rms_px;
  s.num_skipped_observations = before.num_behind;

  const bool extension_fixes_gauge = extension != nullptr && extension->FixesGauge();
  const int gauge_keyframe = (s.num_fixed_keyframes == 0 && !extension_fixes_gauge) ? 0 : -1;
  if (gauge_keyframe >= 0) ++s.num_fixed_keyframes;

  // Declared before the problem: the cost functions point at the functors.
  std::vector<ReprojectionResidual> functors;
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  ceres::Problem ceres_problem;
  const int num_free_keyframes =
      BuildCeresProblem(*problem, gauge_keyframe, options.huber_threshold, &state, &functors,
                        ordering.get(), &ceres_problem);
  std::map<int64_t, BaPoseBlock*> pose_map;
  if (extension != nullptr) {
    for (size_t k = 0; k < problem->keyframes.size(); ++k) {
      pose_map[problem->keyframes[k].id] = &state.poses[k];
    }
    extension->AddResiduals(pose_map, &ceres_problem);
    CompleteOrdering(ceres_problem, ordering.get());
  }

  s.usable = RunSolver(options, *problem, num_free_keyframes, ordering, start, &state, &functors,
                       &ceres_problem, &s);
  if (!s.usable) {
    s.final_rms_px = s.initial_rms_px;
    s.solve_time_s = SecondsSince(start);
    LOG(WARNING) << s.BriefReport();
    return false;
  }

  if (extension != nullptr) extension->OnSolved(pose_map);
  std::vector<int> local_outliers;
  std::vector<int>& outliers =
      outlier_observations != nullptr ? *outlier_observations : local_outliers;
  const ErrorStats after =
      EvaluateObservations(*problem, state, options.outlier_chi2, nullptr, &outliers);
  s.final_rms_px = after.rms_px;
  s.final_inlier_rms_px = after.inlier_rms_px;
  s.num_outliers = static_cast<int>(outliers.size());
  StoreState(state, gauge_keyframe, problem);
  s.solve_time_s = SecondsSince(start);
  VLOG(1) << s.BriefReport();
  return true;
}

bool ProjectPinhole(const PinholeIntrinsics& intrinsics, const Rigid3d& cam_from_world,
                    const Eigen::Vector3d& p_in_world, Eigen::Vector2d* pixel) {
  const Eigen::Vector3d p_in_cam = cam_from_world * p_in_world;
  if (!(p_in_cam.z() > 0.0)) return false;
  *pixel = Eigen::Vector2d(intrinsics.fx * p_in_cam.x() / p_in_cam.z() + intrinsics.cx,
                           intrinsics.fy * p_in_cam.y() / p_in_cam.z() + intrinsics.cy);
  return true;
}

}  // namespace orthofuse
