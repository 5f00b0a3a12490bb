#include "core/slam/photo_bundle.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <glog/logging.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/slam/position_prior.h"

namespace orthofuse {
namespace {

// Brown–Conrady projection of a camera-frame point (OpenCV's formulas), fx = fy = f_rel * w,
// principal point at the centre of a w x h image.
template <typename T>
bool ProjectCam(const T* intr, double p1, double p2, double k3, double w, double h, const T* xc, T* uv) {
  if (!(xc[2] > T(1e-9))) return false;
  const T x = xc[0] / xc[2], y = xc[1] / xc[2];
  const T r2 = x * x + y * y;
  const T radial = T(1) + intr[1] * r2 + intr[2] * r2 * r2 + T(k3) * r2 * r2 * r2;
  const T xd = x * radial + T(2 * p1) * x * y + T(p2) * (r2 + T(2) * x * x);
  const T yd = y * radial + T(p1) * (r2 + T(2) * y * y) + T(2 * p2) * x * y;
  const T f = intr[0] * T(w);
  uv[0] = f * xd + T((w - 1) / 2.0);
  uv[1] = f * yd + T((h - 1) / 2.0);
  return true;
}

struct ReprojectionCost {
  ReprojectionCost(const PhotoCameraIntrinsics& c, int w, int h, const Eigen::Vector2d& obs, double sigma)
      : p1(c.p1), p2(c.p2), k3(c.k3), width(w), height(h), px(obs), inv_sigma(1.0 / sigma) {}
  template <typename T>
  bool operator()(const T* q, const T* t, const T* x, const T* intr, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rot(q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> xw(x), tr(t);
    const Eigen::Matrix<T, 3, 1> xc = rot * xw + tr;
    T uv[2];
    if (!ProjectCam(intr, p1, p2, k3, width, height, xc.data(), uv)) return false;
    r[0] = (uv[0] - T(px.x())) * T(inv_sigma);
    r[1] = (uv[1] - T(px.y())) * T(inv_sigma);
    return true;
  }
  double p1, p2, k3;
  double width, height;
  Eigen::Vector2d px;
  double inv_sigma;
};

struct IntrinsicsPriorCost {
  explicit IntrinsicsPriorCost(const PhotoCameraIntrinsics& c)
      : f0(c.f_rel_prior), inv_f(1.0 / (c.f_rel_sigma_fraction * c.f_rel_prior)), k10(c.k1_prior), k20(c.k2_prior),
        inv_k(1.0 / c.k_sigma) {}
  template <typename T>
  bool operator()(const T* intr, T* r) const {
    r[0] = (intr[0] - T(f0)) * T(inv_f);
    r[1] = (intr[1] - T(k10)) * T(inv_k);
    r[2] = (intr[2] - T(k20)) * T(inv_k);
    return true;
  }
  double f0, inv_f, k10, k20, inv_k;
};

// Ceres' blocks of one view (cam_from_world): quaternion x y z w, translation.
struct PoseBlock {
  double q[4];
  double t[3];
};

bool ValidInput(const PhotoBundleProblem& p, std::string* why) {
  if (p.views.empty() || p.observations.empty()) return *why = "no views or no observations", false;
  for (const PhotoCameraIntrinsics& c : p.cameras) {
    if (!(c.f_rel > 0 && c.f_rel_prior > 0 && c.f_rel_sigma_fraction > 0 && c.k_sigma > 0)) {
      return *why = "camera with f_rel, its prior or a sigma <= 0", false;
    }
  }
  for (const PhotoBaView& v : p.views) {
    if (v.camera < 0 || v.camera >= static_cast<int>(p.cameras.size()) || v.width < 1 || v.height < 1) {
      return *why = "view " + std::to_string(v.id) + " with a bad camera index or size", false;
    }
  }
  for (const PhotoBaObservation& o : p.observations) {
    if (o.view < 0 || o.view >= static_cast<int>(p.views.size()) || o.point < 0 ||
        o.point >= static_cast<int>(p.points.size()) || !(o.sigma_px > 0) || !o.px.allFinite()) {
      return *why = "observation with a bad index, sigma or pixel", false;
    }
  }
  for (const PhotoBaPrior& pr : p.priors) {
    if (pr.view < 0 || pr.view >= static_cast<int>(p.views.size()) || !pr.p.allFinite() || !(pr.weight >= 0)) {
      return *why = "prior with a bad view index, position or weight", false;
    }
  }
  return true;
}

}  // namespace

Camera PhotoCameraIntrinsics::ToCamera(int width, int height) const {
  const double f = f_rel * width;
  return Camera::BrownConrady(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0, {k1, k2, p1, p2, k3});
}

PhotoCameraIntrinsics PhotoCameraIntrinsics::FromCamera(const Camera& camera, double f_sigma_fraction, double k_sigma) {
  PhotoCameraIntrinsics c;
  c.f_rel = c.f_rel_prior = 0.5 * (camera.fx() + camera.fy()) / camera.width();
  if (camera.model() == CameraModel::kBrownConrady && camera.distortion().size() == 5) {
    const std::vector<double>& d = camera.distortion();
    c.k1 = c.k1_prior = d[0];
    c.k2 = c.k2_prior = d[1];
    c.p1 = d[2], c.p2 = d[3], c.k3 = d[4];
  }
  c.f_rel_sigma_fraction = f_sigma_fraction;
  c.k_sigma = k_sigma;
  return c;
}

bool PhotoBundleOptions::Check(std::string* reason) const {
  auto fail = [reason](const char* why) {
    if (reason) *reason = why;
    return false;
  };
  if (!(huber_sigmas > 0)) return fail("huber_sigmas: must be > 0");
  if (!(prior_huber_sigmas > 0)) return fail("prior_huber_sigmas: must be > 0");
  if (max_iterations < 1) return fail("max_iterations: must be >= 1");
  if (!(max_solver_time_s > 0)) return fail("max_solver_time_s: must be > 0");
  if (num_threads < 1) return fail("num_threads: must be >= 1");
  return true;
}

std::string PhotoBundleSummary::BriefReport() const {
  char buf[200];
  std::snprintf(buf, sizeof(buf), "photo BA: %d obs, rms %.3f px, cost %.4g -> %.4g, %d it, %.1f s", observations_used,
                rms_px, initial_cost, final_cost, iterations, solve_s);
  return usable ? buf : std::string(buf) + "; " + message;
}

bool ProjectPhotoPoint(const PhotoCameraIntrinsics& camera, const PhotoBaView& view, const Eigen::Vector3d& x,
                       Eigen::Vector2d* px) {
  const Eigen::Vector3d xc = view.cam_from_world * x;
  const double intr[3] = {camera.f_rel, camera.k1, camera.k2};
  double uv[2];
  if (!ProjectCam(intr, camera.p1, camera.p2, camera.k3, view.width, view.height, xc.data(), uv)) return false;
  *px = Eigen::Vector2d(uv[0], uv[1]);
  return true;
}

bool SolvePhotoBundle(const PhotoBundleOptions& options, PhotoBundleProblem* problem, PhotoBundleSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  PhotoBundleSummary local;
  PhotoBundleSummary& s = summary ? *summary : local;
  s = PhotoBundleSummary();
  if (!options.Check(&s.message) || !ValidInput(*problem, &s.message)) return false;
  const size_t nv = problem->views.size();
  std::vector<PoseBlock> poses(nv);
  for (size_t i = 0; i < nv; ++i) {
    const Rigid3d& p = problem->views[i].cam_from_world;
    const Eigen::Quaterniond q = p.rotation.normalized();
    poses[i] = PoseBlock{{q.x(), q.y(), q.z(), q.w()}, {p.translation.x(), p.translation.y(), p.translation.z()}};
  }
  std::vector<Eigen::Vector3d> points = problem->points;
  std::vector<std::array<double, 3>> intr(problem->cameras.size());
  for (size_t c = 0; c < intr.size(); ++c) {
    intr[c] = {problem->cameras[c].f_rel, problem->cameras[c].k1, problem->cameras[c].k2};
  }

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem cp(problem_options);
  ceres::Manifold* quaternion = new ceres::EigenQuaternionManifold;
  ceres::LossFunction* huber = new ceres::HuberLoss(options.huber_sigmas);  // shared; the problem deletes it once
  std::vector<bool> pose_added(nv, false), camera_used(intr.size(), false);
  for (const PhotoBaObservation& o : problem->observations) {
    const PhotoBaView& v = problem->views[o.view];
    if ((v.cam_from_world * points[o.point]).z() <= 1e-9) continue;
    PoseBlock& b = poses[o.view];
    auto* cost = new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 3, 3>(
        new ReprojectionCost(problem->cameras[v.camera], v.width, v.height, o.px, o.sigma_px));
    cp.AddResidualBlock(cost, huber, b.q, b.t, points[o.point].data(), intr[v.camera].data());
    if (!pose_added[o.view]) {
      cp.SetManifold(b.q, quaternion);
      if (v.fixed) cp.SetParameterBlockConstant(b.q), cp.SetParameterBlockConstant(b.t);
      pose_added[o.view] = true;
    }
    camera_used[v.camera] = true;
    ++s.observations_used;
  }
  if (s.observations_used == 0) return s.message = "every observation is behind its camera", false;
  for (size_t c = 0; c < intr.size(); ++c) {
    if (!camera_used[c]) continue;
    if (!options.refine_focal && !options.refine_distortion) {
      cp.SetParameterBlockConstant(intr[c].data());
      continue;
    }
    cp.AddResidualBlock(new ceres::AutoDiffCostFunction<IntrinsicsPriorCost, 3, 3>(
                            new IntrinsicsPriorCost(problem->cameras[c])),
                        nullptr, intr[c].data());
    if (!options.refine_focal) cp.SetManifold(intr[c].data(), new ceres::SubsetManifold(3, {0}));
    if (!options.refine_distortion) cp.SetManifold(intr[c].data(), new ceres::SubsetManifold(3, {1, 2}));
  }
  for (const PhotoBaPrior& pr : problem->priors) {
    if (!pose_added[pr.view] || pr.weight <= 0) continue;
    auto* cost = new ceres::AutoDiffCostFunction<CameraCentreCost, 3, 4, 3>(
        new CameraCentreCost(Sim3d(), pr.p, pr.weight * pr.sqrt_information));
    cp.AddResidualBlock(cost, new ceres::HuberLoss(options.prior_huber_sigmas), poses[pr.view].q, poses[pr.view].t);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.max_num_iterations = options.max_iterations;
  so.max_solver_time_in_seconds = options.max_solver_time_s;
  so.num_threads = options.num_threads;
  so.logging_type = ceres::SILENT;
  so.function_tolerance = 1e-7;
  auto* ordering = new ceres::ParameterBlockOrdering;
  for (Eigen::Vector3d& x : points) {
    if (cp.HasParameterBlock(x.data())) ordering->AddElementToGroup(x.data(), 0);
  }
  for (size_t i = 0; i < nv; ++i) {
    if (!pose_added[i]) continue;
    ordering->AddElementToGroup(poses[i].q, 1);
    ordering->AddElementToGroup(poses[i].t, 1);
  }
  for (size_t c = 0; c < intr.size(); ++c) {
    if (camera_used[c]) ordering->AddElementToGroup(intr[c].data(), 1);
  }
  so.linear_solver_ordering.reset(ordering);
  ceres::Solver::Summary cs;
  ceres::Solve(so, &cp, &cs);
  VLOG(3) << cs.FullReport();
  s.iterations = static_cast<int>(cs.iterations.size());
  s.initial_cost = cs.initial_cost;
  s.final_cost = cs.final_cost;
  s.solve_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!cs.IsSolutionUsable()) return s.message = cs.message, false;
  for (size_t i = 0; i < nv; ++i) {
    const PoseBlock& b = poses[i];
    problem->views[i].cam_from_world =
        Rigid3d(Eigen::Quaterniond(b.q[3], b.q[0], b.q[1], b.q[2]).normalized(), Eigen::Vector3d(b.t[0], b.t[1], b.t[2]));
  }
  problem->points = points;
  for (size_t c = 0; c < intr.size(); ++c) {
    problem->cameras[c].f_rel = intr[c][0];
    problem->cameras[c].k1 = intr[c][1];
    problem->cameras[c].k2 = intr[c][2];
  }
  double sum_sq = 0;
  int n = 0;
  for (const PhotoBaObservation& o : problem->observations) {
    Eigen::Vector2d px;
    const PhotoBaView& v = problem->views[o.view];
    if (!ProjectPhotoPoint(problem->cameras[v.camera], v, problem->points[o.point], &px)) continue;
    sum_sq += (px - o.px).squaredNorm();
    ++n;
  }
  s.rms_px = n > 0 ? std::sqrt(sum_sq / n) : 0;
  s.usable = true;
  return true;
}

}  // namespace orthofuse
