#include "core/slam/position_prior.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <Eigen/SVD>
#include <cmath>
#include <vector>

namespace orthofuse {

Eigen::Vector3d CameraCentreOf(const BaPoseBlock& block) {
  const Eigen::Quaterniond q(block.q[3], block.q[0], block.q[1], block.q[2]);
  return -(q.normalized().conjugate() * Eigen::Vector3d(block.t[0], block.t[1], block.t[2]));
}

PositionPrior PositionPrior::Diagonal(const Eigen::Vector3d& p, double sigma_h_m, double sigma_v_m) {
  PositionPrior prior;
  prior.p = p;
  prior.sqrt_information = Eigen::Vector3d(1.0 / sigma_h_m, 1.0 / sigma_h_m, 1.0 / sigma_v_m).asDiagonal();
  return prior;
}

Eigen::Vector3d CentredSingularValues(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 2) return Eigen::Vector3d::Zero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::MatrixXd a(points.size(), 3);
  for (size_t i = 0; i < points.size(); ++i) a.row(static_cast<long>(i)) = (points[i] - mean).transpose();
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(a).singularValues();  // min(n, 3) values
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  s.head(sv.size()) = sv;
  return s;
}

namespace {

// At least three points, not all on one line (second / first singular value above
// min_planarity).
bool NotCollinear(const std::vector<Eigen::Vector3d>& points, double min_planarity) {
  if (points.size() < 3) return false;
  const Eigen::Vector3d s = CentredSingularValues(points);
  return s[0] > 0.0 && s[1] / s[0] > min_planarity;
}

}  // namespace

PositionPriorExtension::PositionPriorExtension(std::map<int64_t, PositionPrior> priors, double huber_threshold,
                                               double min_planarity)
    : priors_(std::move(priors)), huber_threshold_(huber_threshold), min_planarity_(min_planarity) {
  // SolveBundleAdjustment asks before AddResiduals: assume every prior will be used.
  std::vector<Eigen::Vector3d> all;
  for (const auto& [id, prior] : priors_) all.push_back(prior.p);
  fixes_gauge_ = NotCollinear(all, min_planarity_);
}

void PositionPriorExtension::AddResiduals(const std::map<int64_t, BaPoseBlock*>& poses, ceres::Problem* problem) {
  num_added_ = 0;
  std::vector<Eigen::Vector3d> used;
  ceres::LossFunction* loss = nullptr;
  for (const auto& [id, block] : poses) {
    const auto prior = priors_.find(id);
    if (prior == priors_.end() || block == nullptr) continue;
    if (loss == nullptr) loss = new ceres::HuberLoss(huber_threshold_);  // the problem owns it
    auto* cost = new ceres::AutoDiffCostFunction<CameraCentreCost, 3, 4, 3>(
        new CameraCentreCost(Sim3d(), prior->second.p, prior->second.sqrt_information));
    problem->AddResidualBlock(cost, loss, block->q, block->t);
    used.push_back(prior->second.p);
    ++num_added_;
  }
  fixes_gauge_ = NotCollinear(used, min_planarity_);
}

void PositionPriorExtension::OnSolved(const std::map<int64_t, BaPoseBlock*>& poses) {
  double sum_sq = 0.0;
  int n = 0;
  for (const auto& [id, block] : poses) {
    const auto prior = priors_.find(id);
    if (prior == priors_.end() || block == nullptr) continue;
    sum_sq += (CameraCentreOf(*block) - prior->second.p).squaredNorm();
    ++n;
  }
  rms_m_ = n > 0 ? std::sqrt(sum_sq / n) : 0.0;
}

}  // namespace orthofuse
