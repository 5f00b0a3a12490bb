#include "core/slam/two_view_initializer.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <glog/logging.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include <algorithm>
#include <limits>
#include <array>
#include <cmath>
#include <cstdio>
#include <future>
#include <numeric>
#include <system_error>

#include "core/base/random.h"

namespace orthofuse {
bool TriangulateLinear(const Eigen::Matrix<double, 3, 4>& P0, const Eigen::Matrix<double, 3, 4>& P1,
                       const Eigen::Vector2d& x0, const Eigen::Vector2d& x1, Eigen::Vector3d* p) {
  Eigen::Matrix4d A;
  A.row(0) = x0.x() * P0.row(2) - P0.row(0);
  A.row(1) = x0.y() * P0.row(2) - P0.row(1);
  A.row(2) = x1.x() * P1.row(2) - P1.row(0);
  A.row(3) = x1.y() * P1.row(2) - P1.row(1);
  Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  if (std::abs(X(3)) < 1e-12) return false;
  *p = X.head<3>() / X(3);
  return p->allFinite();
}

namespace {

using Points = std::vector<Eigen::Vector2d>;
using Sample = std::array<int, 8>;

constexpr double kChi2OneDof = 3.841;   // 95 %, one degree of freedom (point to epipolar line)
constexpr double kChi2TwoDof = 5.991;   // 95 %, two degrees of freedom (point to point)
constexpr double kMinCosParallax = 0.99998;  // below this a point counts as triangulated (~0.36 deg)

std::string Format(const char* fmt, double a, double b = 0) {
  char buf[160];
  std::snprintf(buf, sizeof(buf), fmt, a, b);
  return buf;
}

// Hartley-style normalisation (mean to the origin, mean absolute deviation 1 per axis), so
// that the linear systems below are well conditioned. normalized = T * pixel.
Points Normalize(const Points& px, Eigen::Matrix3d* T) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : px) mean += p;
  mean /= static_cast<double>(px.size());
  Eigen::Vector2d dev = Eigen::Vector2d::Zero();
  for (const auto& p : px) dev += (p - mean).cwiseAbs();
  dev /= static_cast<double>(px.size());
  const double sx = dev.x() > 1e-12 ? 1.0 / dev.x() : 1.0, sy = dev.y() > 1e-12 ? 1.0 / dev.y() : 1.0;
  *T << sx, 0, -mean.x() * sx, 0, sy, -mean.y() * sy, 0, 0, 1;
  Points out(px.size());
  for (size_t i = 0; i < px.size(); ++i) out[i] = Eigen::Vector2d(sx * (px[i].x() - mean.x()), sy * (px[i].y() - mean.y()));
  return out;
}

// The unit vector minimising |A x| from the normal equations A^T A (9 x 9).
Eigen::Matrix<double, 9, 1> SmallestEigenvector(const Eigen::Matrix<double, 9, 9>& ata) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> solver(ata);
  return solver.eigenvectors().col(0);
}

// DLT homography x1 ~ H x0 over the given indices (normalised points).
template <typename Indices>
Eigen::Matrix3d SolveHomography(const Points& n0, const Points& n1, const Indices& idx) {
  Eigen::Matrix<double, 9, 9> ata = Eigen::Matrix<double, 9, 9>::Zero();
  for (int i : idx) {
    const double x0 = n0[i].x(), y0 = n0[i].y(), x1 = n1[i].x(), y1 = n1[i].y();
    Eigen::Matrix<double, 9, 1> a, b;
    a << 0, 0, 0, -x0, -y0, -1, y1 * x0, y1 * y0, y1;
    b << x0, y0, 1, 0, 0, 0, -x1 * x0, -x1 * y0, -x1;
    ata += a * a.transpose() + b * b.transpose();
  }
  const Eigen::Matrix<double, 9, 1> h = SmallestEigenvector(ata);
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(h.data());
}

// Eight-point fundamental matrix x1^T F x0 = 0 over the given indices, rank 2 enforced.
template <typename Indices>
Eigen::Matrix3d SolveFundamental(const Points& n0, const Points& n1, const Indices& idx) {
  Eigen::Matrix<double, 9, 9> ata = Eigen::Matrix<double, 9, 9>::Zero();
  for (int i : idx) {
    const double x0 = n0[i].x(), y0 = n0[i].y(), x1 = n1[i].x(), y1 = n1[i].y();
    Eigen::Matrix<double, 9, 1> a;
    a << x1 * x0, x1 * y0, x1, y1 * x0, y1 * y0, y1, x0, y0, 1;
    ata += a * a.transpose();
  }
  const Eigen::Matrix<double, 9, 1> f = SmallestEigenvector(ata);
  const Eigen::Matrix3d F = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(f.data());
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d s = svd.singularValues();
  s(2) = 0;
  return svd.matrixU() * s.asDiagonal() * svd.matrixV().transpose();
}

// Symmetric transfer score of H (x1 ~ H10 x0): each direction adds (chi2_2 - e^2 / sigma^2)
// when within the 95 % gate; a match is an inlier when both directions pass.
double ScoreHomography(const Eigen::Matrix3d& h10, const Points& p0, const Points& p1, double sigma,
                       std::vector<char>* inliers) {
  if (!h10.allFinite() || std::abs(h10.determinant()) < 1e-12) return 0;
  const Eigen::Matrix3d h01 = h10.inverse();
  const double inv_s2 = 1.0 / (sigma * sigma);
  double score = 0;
  inliers->assign(p0.size(), 0);
  for (size_t i = 0; i < p0.size(); ++i) {
    bool in = true;
    const Eigen::Vector3d q1 = h10 * p0[i].homogeneous();
    const Eigen::Vector3d q0 = h01 * p1[i].homogeneous();
    const double e1 = std::abs(q1.z()) > 1e-12 ? (q1.hnormalized() - p1[i]).squaredNorm() * inv_s2 : 1e30;
    const double e0 = std::abs(q0.z()) > 1e-12 ? (q0.hnormalized() - p0[i]).squaredNorm() * inv_s2 : 1e30;
    if (e1 > kChi2TwoDof) in = false; else score += kChi2TwoDof - e1;
    if (e0 > kChi2TwoDof) in = false; else score += kChi2TwoDof - e0;
    (*inliers)[i] = in;
  }
  return score;
}

// Symmetric epipolar score of F (x1^T F10 x0 = 0): point-to-line distances in both views,
// gated at chi2_1 (95 %) and scored against chi2_2, as ORB-SLAM, so that S_H and S_F compare.
double ScoreFundamental(const Eigen::Matrix3d& f10, const Points& p0, const Points& p1, double sigma,
                        std::vector<char>* inliers) {
  if (!f10.allFinite()) return 0;
  const double inv_s2 = 1.0 / (sigma * sigma);
  double score = 0;
  inliers->assign(p0.size(), 0);
  for (size_t i = 0; i < p0.size(); ++i) {
    bool in = true;
    const Eigen::Vector3d x0 = p0[i].homogeneous(), x1 = p1[i].homogeneous();
    const Eigen::Vector3d l1 = f10 * x0, l0 = f10.transpose() * x1;
    const double num = x1.dot(l1);  // == x0.dot(l0)
    const double n1 = l1.head<2>().squaredNorm(), n0 = l0.head<2>().squaredNorm();
    const double e1 = n1 > 1e-30 ? num * num / n1 * inv_s2 : 1e30;
    const double e0 = n0 > 1e-30 ? num * num / n0 * inv_s2 : 1e30;
    if (e1 > kChi2OneDof) in = false; else score += kChi2TwoDof - e1;
    if (e0 > kChi2OneDof) in = false; else score += kChi2TwoDof - e0;
    (*inliers)[i] = in;
  }
  return score;
}

struct Model {
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();  // pixels: H10 or F10
  double score = 0;
  std::vector<char> inliers;
};

std::vector<int> InlierIndices(const std::vector<char>& inliers) {
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(inliers.size()); ++i) {
    if (inliers[i]) idx.push_back(i);
  }
  return idx;
}

// RANSAC over the shared samples, then least-squares refits on the inliers while they improve
// the score (ORB-SLAM stops at the best sample; the refit buys accuracy for little time).
Model FindModel(bool homography, const Points& p0, const Points& p1, const std::vector<Sample>& samples,
                double sigma) {
  Eigen::Matrix3d t0, t1;
  const Points n0 = Normalize(p0, &t0), n1 = Normalize(p1, &t1);
  auto denormalize = [&](const Eigen::Matrix3d& mn) -> Eigen::Matrix3d {
    return homography ? Eigen::Matrix3d(t1.inverse() * mn * t0) : Eigen::Matrix3d(t1.transpose() * mn * t0);
  };
  auto score = [&](const Eigen::Matrix3d& m, std::vector<char>* in) {
    return homography ? ScoreHomography(m, p0, p1, sigma, in) : ScoreFundamental(m, p0, p1, sigma, in);
  };
  Model best;
  std::vector<char> in;
  for (const Sample& s : samples) {
    const Eigen::Matrix3d m = denormalize(homography ? SolveHomography(n0, n1, s) : SolveFundamental(n0, n1, s));
    const double sc = score(m, &in);
    if (sc > best.score) best = {m, sc, in};
  }
  for (int round = 0; round < 3 && best.score > 0; ++round) {
    const std::vector<int> idx = InlierIndices(best.inliers);
    if (idx.size() < 8) break;
    const Eigen::Matrix3d m = denormalize(homography ? SolveHomography(n0, n1, idx) : SolveFundamental(n0, n1, idx));
    const double sc = score(m, &in);
    if (!(sc > best.score)) break;
    best = {m, sc, in};
  }
  return best;
}

// Linear (DLT) triangulation from two 3 x 4 pixel projection matrices (NaN when degenerate).
Eigen::Vector3d Triangulate(const Eigen::Matrix<double, 3, 4>& P0, const Eigen::Matrix<double, 3, 4>& P1,
                            const Eigen::Vector2d& x0, const Eigen::Vector2d& x1) {
  Eigen::Vector3d p;
  if (!TriangulateLinear(P0, P1, x0, x1, &p)) p.setConstant(std::numeric_limits<double>::quiet_NaN());
  return p;
}

// What one motion hypothesis explains: ORB-SLAM's CheckRT.
struct Hypothesis {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam1_from_cam0
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  int num_good = 0;                  // inliers in front of both cameras (or at infinity) and reprojecting
  std::vector<int> point_match;      // good and with parallax: triangulated points
  std::vector<Eigen::Vector3d> points;
  double median_parallax_deg = 0;    // over the good points
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // homography only: the plane's normal in view 0
};

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double n = a.norm() * b.norm();
  if (!(n > 0)) return 180.0;
  return std::acos(std::clamp(a.dot(b) / n, -1.0, 1.0)) * 180.0 / M_PI;
}

void CheckMotion(const Eigen::Matrix3d& K, const Points& p0, const Points& p1, const std::vector<int>& inliers,
                 double max_reproj_px, Hypothesis* h) {
  Eigen::Matrix<double, 3, 4> P0 = Eigen::Matrix<double, 3, 4>::Zero(), P1;
  P0.leftCols<3>() = K;
  P1.leftCols<3>() = K * h->R;
  P1.col(3) = K * h->t;
  const Eigen::Vector3d o1 = -h->R.transpose() * h->t;
  const double th2 = max_reproj_px * max_reproj_px;
  std::vector<double> parallax_deg;
  for (int i : inliers) {
    const Eigen::Vector3d X = Triangulate(P0, P1, p0[i], p1[i]);
    if (!X.allFinite()) continue;
    const Eigen::Vector3d ray0 = X, ray1 = X - o1;
    const double cos_parallax = ray0.dot(ray1) / (ray0.norm() * ray1.norm());
    const bool has_parallax = cos_parallax < kMinCosParallax;
    const Eigen::Vector3d X1 = h->R * X + h->t;
    // Points at infinity may land behind by noise: only a measurable parallax decides.
    if (has_parallax && (X.z() <= 0 || X1.z() <= 0)) continue;
    const Eigen::Vector2d r0 = (K * X).hnormalized() - p0[i];
    const Eigen::Vector2d r1 = (K * X1).hnormalized() - p1[i];
    if (r0.squaredNorm() > th2 || r1.squaredNorm() > th2) continue;
    ++h->num_good;
    parallax_deg.push_back(std::acos(std::clamp(cos_parallax, -1.0, 1.0)) * 180.0 / M_PI);
    if (has_parallax) {
      h->point_match.push_back(i);
      h->points.push_back(X);
    }
  }
  if (!parallax_deg.empty()) {
    auto mid = parallax_deg.begin() + parallax_deg.size() / 2;
    std::nth_element(parallax_deg.begin(), mid, parallax_deg.end());
    h->median_parallax_deg = *mid;
  }
}

// Picks the best hypothesis and checks it is good enough and a clear winner.
// *ambiguous is set when the only objection is a runner-up as good as the best (hyps is then
// sorted best first).
bool SelectMotion(std::vector<Hypothesis>& hyps, int num_inliers, const TwoViewOptions& options, bool homography,
                  Hypothesis* chosen, bool* ambiguous, std::string* why_not) {
  *ambiguous = false;
  std::sort(hyps.begin(), hyps.end(), [](const Hypothesis& a, const Hypothesis& b) { return a.num_good > b.num_good; });
  const Hypothesis& best = hyps.front();
  const int second = hyps.size() > 1 ? hyps[1].num_good : 0;
  const int triangulated = static_cast<int>(best.points.size());
  // Many consistent points but little parallax is the rotation / short-baseline case: say so.
  if (best.num_good >= options.min_triangulated && best.median_parallax_deg < options.min_parallax_deg) {
    *why_not = Format("too little parallax: %.2f deg", best.median_parallax_deg);
    return false;
  }
  if (triangulated < options.min_triangulated) {
    *why_not = Format("only %.0f points triangulated (need %.0f)", triangulated, options.min_triangulated);
    return false;
  }
  if (best.median_parallax_deg < options.min_parallax_deg) {
    *why_not = Format("too little parallax: %.2f deg", best.median_parallax_deg);
    return false;
  }
  // E: ORB-SLAM wants no runner-up above 70 % of the best. H: ORB-SLAM asks below 75 %; here
  // 90 %, because the two decompositions that survive induce the same homography and so
  // reproject every point equally well: the runner-up loses points only by cheirality (a
  // region of the image behind its wrong plane), which is geometric evidence, not noise.
  // Nadir sequences otherwise wait long for a baseline that clears 75 %.
  if (second >= (homography ? 0.9 : 0.7) * best.num_good) {
    *why_not = Format(homography ? "ambiguous homography decomposition: %.0f vs %.0f points"
                                 : "ambiguous essential decomposition: %.0f vs %.0f points",
                      best.num_good, second);
    *ambiguous = best.num_good >= 0.9 * num_inliers;
    if (homography && hyps.size() > 1) {
      // How far apart the two tied motions are (phantom3-village's reversed start, a climb:
      // 1-4.5 deg and 5-26 deg, both normals within 21 deg of the axis). Picking the normal
      // nearer the axis there initialised 24 frames earlier but lost track 30 frames later,
      // so the tie is still refused (InitializeTwoView adds what F says, for diagnosis).
      const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
      const double rotation_deg =
          Eigen::AngleAxisd(Eigen::Quaterniond(hyps[0].R.transpose() * hyps[1].R)).angle() * 180 / M_PI;
      *why_not += Format(" (rotations %.2f deg apart, translations %.1f deg", rotation_deg, AngleDeg(hyps[0].t, hyps[1].t));
      *why_not += Format(", normals %.1f and %.1f deg from the optical axis)",
                         std::min(AngleDeg(hyps[0].normal, z), AngleDeg(-hyps[0].normal, z)),
                         std::min(AngleDeg(hyps[1].normal, z), AngleDeg(-hyps[1].normal, z)));
    }
    return false;
  }
  if (best.num_good < 0.9 * num_inliers) {
    *why_not = Format("the motion explains only %.0f of %.0f inliers", best.num_good, num_inliers);
    return false;
  }
  *chosen = best;
  return true;
}

std::vector<Hypothesis> HomographyHypotheses(const Eigen::Matrix3d& h10, const Eigen::Matrix3d& K) {
  cv::Mat H, Kcv;
  cv::eigen2cv(h10, H);
  cv::eigen2cv(K, Kcv);
  std::vector<cv::Mat> rotations, translations, normals;
  cv::decomposeHomographyMat(H, Kcv, rotations, translations, normals);
  std::vector<Hypothesis> hyps(rotations.size());
  for (size_t k = 0; k < rotations.size(); ++k) {
    cv::cv2eigen(rotations[k], hyps[k].R);
    cv::cv2eigen(translations[k], hyps[k].t);
    cv::cv2eigen(normals[k], hyps[k].normal);
  }
  return hyps;
}

std::vector<Hypothesis> EssentialHypotheses(const Eigen::Matrix3d& f10, const Eigen::Matrix3d& K) {
  const Eigen::Matrix3d E = K.transpose() * f10 * K;
  cv::Mat Ecv, R1cv, R2cv, tcv;
  cv::eigen2cv(E, Ecv);
  cv::decomposeEssentialMat(Ecv, R1cv, R2cv, tcv);
  Eigen::Matrix3d R1, R2;
  Eigen::Vector3d t;
  cv::cv2eigen(R1cv, R1);
  cv::cv2eigen(R2cv, R2);
  cv::cv2eigen(tcv, t);
  std::vector<Hypothesis> hyps(4);
  hyps[0].R = R1, hyps[0].t = t;
  hyps[1].R = R1, hyps[1].t = -t;
  hyps[2].R = R2, hyps[2].t = t;
  hyps[3].R = R2, hyps[3].t = -t;
  return hyps;
}

// The motion hypotheses of `model` (H or F) checked on its inliers; false with *why_not (and
// *ambiguous, see SelectMotion) when none is good enough. `hyps` keeps them, best first.
bool RecoverMotion(bool homography, const Model& model, const Eigen::Matrix3d& K, const Points& px0,
                   const Points& px1, const TwoViewOptions& options, std::vector<Hypothesis>* hyps,
                   Hypothesis* chosen, bool* ambiguous, std::string* why_not) {
  *ambiguous = false;
  const std::vector<int> inliers = InlierIndices(model.inliers);
  try {
    *hyps = homography ? HomographyHypotheses(model.m, K) : EssentialHypotheses(model.m, K);
  } catch (const cv::Exception& e) {  // a degenerate model that OpenCV refuses
    return *why_not = std::string("the model does not decompose: ") + e.what(), false;
  }
  if (hyps->empty()) return *why_not = "the homography does not decompose", false;
  for (Hypothesis& hyp : *hyps) CheckMotion(K, px0, px1, inliers, options.max_reprojection_px, &hyp);
  return SelectMotion(*hyps, static_cast<int>(inliers.size()), options, homography, chosen, ambiguous,
                      why_not);
}

// The largest of the rotation difference and the translation direction difference, degrees.
double MotionDifferenceDeg(const Hypothesis& a, const Hypothesis& b) {
  const double rotation_deg =
      Eigen::AngleAxisd(Eigen::Quaterniond(a.R.transpose() * b.R)).angle() * 180.0 / M_PI;
  return std::max(rotation_deg, AngleDeg(a.t, b.t));
}

bool ValidInput(const PinholeIntrinsics& k, const Points& px0, const Points& px1, const TwoViewOptions& options,
                std::string* why_not) {
  if (!options.Check(why_not)) return *why_not = "bad options: " + *why_not, false;
  if (!(k.fx > 0 && k.fy > 0 && std::isfinite(k.fx) && std::isfinite(k.fy) && std::isfinite(k.cx) &&
        std::isfinite(k.cy))) {
    return *why_not = "bad intrinsics: fx, fy must be finite and > 0", false;
  }
  if (px0.size() != px1.size()) {
    *why_not = Format("%.0f pixels in view 0 but %.0f in view 1", px0.size(), px1.size());
    return false;
  }
  if (px0.size() < 8) return *why_not = Format("only %.0f matches (need at least 8)", px0.size()), false;
  for (size_t i = 0; i < px0.size(); ++i) {
    if (!px0[i].allFinite() || !px1[i].allFinite()) return *why_not = Format("match %.0f is not finite", i), false;
  }
  return true;
}

}  // namespace

bool TwoViewOptions::Check(std::string* reason) const {
  if (!(ransac_threshold_px > 0)) return *reason = "ransac_threshold_px: must be > 0", false;
  if (ransac_iterations < 1 || ransac_iterations > 100000) return *reason = "ransac_iterations: must be in [1, 100000]", false;
  if (!(homography_ratio >= 0 && homography_ratio <= 1)) return *reason = "homography_ratio: must be in [0, 1]", false;
  if (!(min_parallax_deg >= 0)) return *reason = "min_parallax_deg: must be >= 0", false;
  if (min_triangulated < 1) return *reason = "min_triangulated: must be >= 1", false;
  if (!(max_reprojection_px > 0)) return *reason = "max_reprojection_px: must be > 0", false;
  return true;
}

std::string TwoViewResult::BriefReport() const {
  char buf[200];
  const double ratio = score_h + score_f > 0 ? score_h / (score_h + score_f) : 0;
  std::snprintf(buf, sizeof(buf), "%s (S_H/(S_H+S_F) %.2f): %d inliers, %zu points, parallax %.2f deg",
                used_homography ? "H" : "F", ratio, num_inliers, points_in_cam0.size(), median_parallax_deg);
  return buf;
}

bool InitializeTwoView(const PinholeIntrinsics& intrinsics, const std::vector<Eigen::Vector2d>& px0,
                       const std::vector<Eigen::Vector2d>& px1, const TwoViewOptions& options,
                       TwoViewResult* result, std::string* why_not) {
  std::string unused;
  if (why_not == nullptr) why_not = &unused;
  *result = TwoViewResult();
  if (!ValidInput(intrinsics, px0, px1, options, why_not)) return false;
  const int n = static_cast<int>(px0.size());

  // The same 8-point samples for both models (ORB-SLAM), each of distinct matches.
  Rng rng(options.seed, 17);
  std::vector<Sample> samples(options.ransac_iterations);
  std::vector<int> pool(n);
  for (Sample& s : samples) {
    std::iota(pool.begin(), pool.end(), 0);
    for (int k = 0; k < 8; ++k) {
      std::swap(pool[k], pool[rng.Int(k, n - 1)]);
      s[k] = pool[k];
    }
  }
  const double sigma = options.ransac_threshold_px;
  Model h, f;
  try {
    std::future<Model> f_future =
        std::async(std::launch::async, [&] { return FindModel(false, px0, px1, samples, sigma); });
    h = FindModel(true, px0, px1, samples, sigma);
    f = f_future.get();
  } catch (const std::system_error& e) {  // no thread to be had: do both here
    LOG(WARNING) << "two-view init: no second thread (" << e.what() << "), estimating F inline";
    h = FindModel(true, px0, px1, samples, sigma);
    f = FindModel(false, px0, px1, samples, sigma);
  }
  result->score_h = h.score;
  result->score_f = f.score;
  if (h.score + f.score <= 0) return *why_not = "neither a homography nor a fundamental matrix fits", false;
  result->used_homography = h.score / (h.score + f.score) > options.homography_ratio;
  Eigen::Matrix3d K;
  K << intrinsics.fx, 0, intrinsics.cx, 0, intrinsics.fy, intrinsics.cy, 0, 0, 1;
  std::vector<Hypothesis> hyps;
  Hypothesis chosen;
  bool ambiguous = false;
  const Model& model = result->used_homography ? h : f;
  const bool found =
      RecoverMotion(result->used_homography, model, K, px0, px1, options, &hyps, &chosen, &ambiguous, why_not);
  if (!found && ambiguous && result->used_homography && f.score > 0 && hyps.size() > 1) {
    // The two decompositions of H tie when the motion is nearly along the plane's normal (a
    // climb or a descent over flat ground: phantom3-village reversed): they induce the same
    // homography, so no point of the plane tells them apart. Diagnosis only: how far the
    // fundamental matrix's motion is from each. Taking the one F's motion is clearly nearer
    // (at most half the other's difference) was tried there: the map started at frame 405/403
    // instead of 380/379 but tracking was lost 57 frames later (BA windows shrinking to ~800
    // points at ~2 px RMS), so the tie is still refused.
    std::vector<Hypothesis> f_hyps;
    Hypothesis f_chosen;
    bool f_ambiguous = false;
    std::string f_why_not;
    if (RecoverMotion(false, f, K, px0, px1, options, &f_hyps, &f_chosen, &f_ambiguous, &f_why_not)) {
      *why_not += Format("; F's motion is %.1f and %.1f deg from them", MotionDifferenceDeg(f_chosen, hyps[0]),
                         MotionDifferenceDeg(f_chosen, hyps[1]));
    } else {
      *why_not += "; F: " + f_why_not;
    }
  }
  result->num_inliers = static_cast<int>(InlierIndices(model.inliers).size());
  if (!found) {
    if (!hyps.empty()) result->median_parallax_deg = hyps.front().median_parallax_deg;
    return false;
  }

  // Gauge: the median depth of the points in view 0 is 1.
  std::vector<double> depth;
  for (const Eigen::Vector3d& p : chosen.points) depth.push_back(p.z());
  std::nth_element(depth.begin(), depth.begin() + depth.size() / 2, depth.end());
  const double median_depth = depth[depth.size() / 2];
  if (!(median_depth > 0)) return *why_not = "the points are not in front of the camera", false;
  const double s = 1.0 / median_depth;
  result->cam1_from_cam0 = Rigid3d(Eigen::Quaterniond(chosen.R).normalized(), chosen.t * s);
  result->point_match = chosen.point_match;
  result->points_in_cam0.reserve(chosen.points.size());
  for (const Eigen::Vector3d& p : chosen.points) result->points_in_cam0.push_back(p * s);
  result->median_parallax_deg = chosen.median_parallax_deg;
  VLOG(1) << "two-view init: " << result->BriefReport();
  return true;
}

}  // namespace orthofuse
