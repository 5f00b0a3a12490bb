#include "gps_sync/gps_alignment_extension.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/base/median.h"
#include "core/slam/position_prior.h"

namespace orthofuse {

bool GpsAlignmentOptions::Check(std::string* reason) const {
  if (!(std::isfinite(huber_threshold) && huber_threshold > 0.0)) {
    *reason = "huber_threshold: must be > 0, got " + std::to_string(huber_threshold);
    return false;
  }
  if (!(min_planarity >= 0.0 && min_planarity < 1.0)) {
    *reason = "min_planarity: must be in [0, 1), got " + std::to_string(min_planarity);
    return false;
  }
  if (!(std::isfinite(spread_sigmas) && spread_sigmas >= 0.0)) {
    *reason = "spread_sigmas: must be >= 0, got " + std::to_string(spread_sigmas);
    return false;
  }
  if (!(std::isfinite(min_spread_m) && min_spread_m >= 0.0)) {
    *reason = "min_spread_m: must be >= 0, got " + std::to_string(min_spread_m);
    return false;
  }
  return true;
}

GpsAlignmentExtension::GpsAlignmentExtension(const TimeSync& sync,
                                             const std::map<int64_t, GpsKeyframeClock>& keyframes,
                                             const GpsAlignmentOptions& options)
    : options_(options) {
  std::string reason;
  if (!options_.Check(&reason)) throw std::invalid_argument("GpsAlignmentOptions: " + reason);
  const Georeference& georef = sync.published();
  std::vector<int64_t> ids;
  for (const auto& [id, clock] : keyframes) {
    const auto sim = georef.enu_from_local.find(clock.map_id);
    if (!georef.valid || sim == georef.enu_from_local.end()) continue;
    Term term;
    Eigen::Matrix3d covariance;
    if (!sync.GpsAtVideoTime(clock.t_v_ns, &term.p_in_enu, &covariance)) continue;  // outage
    const Eigen::LLT<Eigen::Matrix3d> llt(covariance);
    if (llt.info() != Eigen::Success) continue;
    const Eigen::Matrix3d l = llt.matrixL();
    term.sqrt_information = l.triangularView<Eigen::Lower>().solve(Eigen::Matrix3d::Identity());
    term.enu_from_local = sim->second;
    term.sigma_h_m = std::sqrt(0.5 * (covariance(0, 0) + covariance(1, 1)));
    terms_[id] = term;
    ids.push_back(id);
  }
  fixes_gauge_ = Spans(ids);
}

bool GpsAlignmentExtension::Spans(const std::vector<int64_t>& ids) const {
  if (ids.size() < 3) return false;
  std::vector<Eigen::Vector3d> positions;
  std::vector<double> sigmas;
  for (const int64_t id : ids) {
    positions.push_back(terms_.at(id).p_in_enu);
    sigmas.push_back(terms_.at(id).sigma_h_m);
  }
  const double sigma = Median(sigmas);
  const Eigen::Vector3d s = CentredSingularValues(positions);
  const double spread = s[1] / std::sqrt(static_cast<double>(ids.size()));
  return s[0] > 0.0 && s[1] / s[0] > options_.min_planarity &&
         spread > std::max(options_.min_spread_m, options_.spread_sigmas * sigma);
}

void GpsAlignmentExtension::AddResiduals(const std::map<int64_t, BaPoseBlock*>& poses,
                                         ceres::Problem* problem) {
  num_added_ = 0;
  std::vector<int64_t> ids;
  ceres::LossFunction* loss = nullptr;
  for (const auto& [id, block] : poses) {
    const auto term = terms_.find(id);
    if (term == terms_.end() || block == nullptr) continue;
    if (loss == nullptr) loss = new ceres::HuberLoss(options_.huber_threshold);  // problem owns
    auto* cost = new ceres::AutoDiffCostFunction<CameraCentreCost, 3, 4, 3>(new CameraCentreCost(
        term->second.enu_from_local, term->second.p_in_enu, term->second.sqrt_information));
    problem->AddResidualBlock(cost, loss, block->q, block->t);
    ids.push_back(id);
    ++num_added_;
  }
  fixes_gauge_ = Spans(ids);
  VLOG(1) << "GpsAlignmentExtension: " << num_added_ << " GPS terms of " << poses.size()
          << " keyframes" << (fixes_gauge_ ? " (fix the gauge)" : "");
}

void GpsAlignmentExtension::OnSolved(const std::map<int64_t, BaPoseBlock*>& poses) {
  double sum_sq = 0.0;
  int n = 0;
  for (const auto& [id, block] : poses) {
    const auto term = terms_.find(id);
    if (term == terms_.end() || block == nullptr) continue;
    sum_sq += (term->second.enu_from_local * CameraCentreOf(*block) - term->second.p_in_enu)
                  .squaredNorm();
    ++n;
  }
  solved_rms_m_ = n > 0 ? std::sqrt(sum_sq / n) : 0.0;
}

}  // namespace orthofuse
