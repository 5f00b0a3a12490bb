#include "core/geometry/sim3.h"

#include <Eigen/SVD>

#include <cmath>

namespace orthofuse {

Eigen::Matrix4d Sim3d::ToMatrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = scale * rotation.toRotationMatrix();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Sim3d Interpolate(const Sim3d& b_from_a_0, const Sim3d& b_from_a_1, double t) {
  const double log_s = (1.0 - t) * std::log(b_from_a_0.scale) + t * std::log(b_from_a_1.scale);
  const Eigen::Quaterniond r =
      b_from_a_0.rotation.normalized().slerp(t, b_from_a_1.rotation.normalized());
  const Eigen::Vector3d p = (1.0 - t) * b_from_a_0.translation + t * b_from_a_1.translation;
  return Sim3d(std::exp(log_s), r.normalized(), p);
}

double RmsResidual(const Sim3d& dst_from_src, const std::vector<Eigen::Vector3d>& src,
                   const std::vector<Eigen::Vector3d>& dst) {
  if (src.empty() || src.size() != dst.size()) return 0.0;
  double sum_sq = 0.0;
  for (size_t i = 0; i < src.size(); ++i) sum_sq += (dst_from_src * src[i] - dst[i]).squaredNorm();
  return std::sqrt(sum_sq / static_cast<double>(src.size()));
}

bool UmeyamaFit(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                bool with_scale, Sim3d* dst_from_src, double* rms_residual) {
  const size_t n = src.size();
  if (n < 3 || dst.size() != n || dst_from_src == nullptr) return false;
  Eigen::Vector3d src_mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d dst_mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    if (!src[i].allFinite() || !dst[i].allFinite()) return false;
    src_mean += src[i];
    dst_mean += dst[i];
  }
  src_mean /= static_cast<double>(n);
  dst_mean /= static_cast<double>(n);

  // Cross-covariance dst x src^T and source scatter, both over n.
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d src_scatter = Eigen::Matrix3d::Zero();
  double src_var = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d s = src[i] - src_mean;
    cov += (dst[i] - dst_mean) * s.transpose();
    src_scatter += s * s.transpose();
    src_var += s.squaredNorm();
  }
  cov /= static_cast<double>(n);
  src_var /= static_cast<double>(n);

  // Degenerate when the source spans less than a plane: the rotation about the line (or
  // everything, for coincident points) is free.
  const Eigen::JacobiSVD<Eigen::Matrix3d> src_svd(src_scatter);
  const Eigen::Vector3d sv = src_svd.singularValues();
  if (!(sv(0) > 0.0) || sv(1) < 1e-9 * sv(0)) return false;

  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d d = Eigen::Vector3d::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) d(2) = -1.0;  // no mirror
  const Eigen::Matrix3d r = svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose();
  const double scale = with_scale ? svd.singularValues().dot(d) / src_var : 1.0;
  if (!(scale > 0.0) || !std::isfinite(scale)) return false;

  const Eigen::Quaterniond q = Eigen::Quaterniond(r).normalized();
  const Sim3d fit(scale, q, dst_mean - scale * (q * src_mean));
  *dst_from_src = fit;
  if (rms_residual != nullptr) *rms_residual = RmsResidual(fit, src, dst);
  return true;
}

}  // namespace orthofuse
