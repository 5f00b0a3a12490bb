#include "core/geometry/ground_plane.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/base/random.h"

namespace orthofuse {
namespace {

// Least-squares plane through `points[idx]`: centroid and smallest principal axis.
bool Refit(const std::vector<Eigen::Vector3d>& points, const std::vector<int>& idx, GroundPlane* plane) {
  if (idx.size() < 3) return false;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int i : idx) centroid += points[i];
  centroid /= static_cast<double>(idx.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (int i : idx) scatter += (points[i] - centroid) * (points[i] - centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  if (eig.info() != Eigen::Success || eig.eigenvalues()(1) <= 1e-12 * std::max(1.0, eig.eigenvalues()(2))) {
    return false;  // collinear: no unique plane
  }
  Eigen::Vector3d n = eig.eigenvectors().col(0);
  if (n.z() < 0) n = -n;
  plane->point_in_enu = centroid;
  plane->normal_in_enu = n.normalized();
  return true;
}

std::vector<int> Inliers(const std::vector<Eigen::Vector3d>& points, const GroundPlane& plane, double threshold) {
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(points.size()); ++i)
    if (std::fabs(plane.DistanceTo(points[i])) <= threshold) idx.push_back(i);
  return idx;
}

}  // namespace

double GroundPlane::HeightAt(double x, double y) const {
  // n · (p − p0) = 0  →  z = z0 − (nx (x − x0) + ny (y − y0)) / nz
  return point_in_enu.z() - (normal_in_enu.x() * (x - point_in_enu.x()) +
                             normal_in_enu.y() * (y - point_in_enu.y())) / normal_in_enu.z();
}

bool GroundPlane::Intersect(const Eigen::Vector3d& centre, const Eigen::Vector3d& ray, Eigen::Vector3d* p,
                            double* t) const {
  const double down = -ray.dot(normal_in_enu);
  if (!(down > 1e-9)) return false;
  const double s = DistanceTo(centre) / down;
  if (!(s > 0)) return false;
  *p = centre + s * ray;
  if (t) *t = s;
  return true;
}

GroundPlane GroundPlane::FromPose(const Rigid3d& enu_from_plane) {
  GroundPlane plane;
  plane.point_in_enu = enu_from_plane.translation;
  plane.normal_in_enu = enu_from_plane.rotation * Eigen::Vector3d::UnitZ();
  if (plane.normal_in_enu.z() < 0) plane.normal_in_enu = -plane.normal_in_enu;
  return plane;
}

bool PlaneFitOptions::Check(std::string* reason) const {
  if (!(inlier_threshold_m > 0)) return *reason = "inlier_threshold_m: must be > 0 m", false;
  if (max_iterations < 1) return *reason = "max_iterations: must be >= 1", false;
  if (!(confidence > 0 && confidence < 1)) return *reason = "confidence: must be in (0, 1)", false;
  return true;
}

std::string PlaneFitSummary::BriefReport() const {
  char buf[128];
  std::snprintf(buf, sizeof(buf), "plane: %d/%d inliers, rms %.3f m, %d iterations", num_inliers,
                num_points, rms_m, iterations);
  return buf;
}

bool FitGroundPlane(const std::vector<Eigen::Vector3d>& points, const PlaneFitOptions& options,
                    GroundPlane* plane, PlaneFitSummary* summary) {
  PlaneFitSummary s;
  s.num_points = static_cast<int>(points.size());
  if (summary) *summary = s;
  if (points.size() < 3) return false;
  Rng rng(options.seed, 41);
  const int n = static_cast<int>(points.size());
  std::vector<int> best;
  int needed = options.max_iterations;
  for (int it = 0; it < std::min(options.max_iterations, needed); ++it) {
    s.iterations = it + 1;
    const int a = rng.Int(0, n - 1), b = rng.Int(0, n - 1), c = rng.Int(0, n - 1);
    const Eigen::Vector3d normal = (points[b] - points[a]).cross(points[c] - points[a]);
    if (normal.norm() < 1e-9) continue;  // repeated or collinear sample
    GroundPlane candidate;
    candidate.point_in_enu = points[a];
    candidate.normal_in_enu = normal.normalized() * (normal.z() < 0 ? -1.0 : 1.0);
    std::vector<int> inliers = Inliers(points, candidate, options.inlier_threshold_m);
    if (inliers.size() <= best.size()) continue;
    best = std::move(inliers);
    // Samples needed for `confidence` of drawing one all-inlier triple at this inlier ratio.
    const double w = static_cast<double>(best.size()) / n;
    const double p_good = std::pow(w, 3);
    if (p_good >= 1.0 - 1e-12) break;
    needed = static_cast<int>(std::ceil(std::log(1 - options.confidence) / std::log(1 - p_good)));
  }
  GroundPlane refined;
  if (best.size() < 3 || !Refit(points, best, &refined)) return false;
  best = Inliers(points, refined, options.inlier_threshold_m);  // once more on the refit
  if (!Refit(points, best, &refined)) return false;
  double sq = 0;
  for (int i : best) sq += std::pow(refined.DistanceTo(points[i]), 2);
  s.num_inliers = static_cast<int>(best.size());
  s.rms_m = std::sqrt(sq / best.size());
  *plane = refined;
  if (summary) *summary = s;
  return true;
}

}  // namespace orthofuse
