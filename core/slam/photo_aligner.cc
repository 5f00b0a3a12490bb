#include "core/slam/photo_aligner.h"

#include <glog/logging.h>

#include <Eigen/SVD>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>
#include <thread>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/slam/feature_matcher.h"

namespace orthofuse {
namespace {

OrbOptions OrbFor(const PhotoAlignerOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw std::invalid_argument("PhotoAlignerOptions: " + why);
  OrbOptions orb;
  orb.num_features = options.num_features;
  return orb;
}

// The rotation W minimising sum w |W u - v|^2 (Wahba's problem, by SVD).
Eigen::Matrix3d SolveWahba(const std::vector<Eigen::Vector3d>& u, const std::vector<Eigen::Vector3d>& v,
                           const std::vector<double>& w) {
  Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < u.size(); ++i) b += w[i] * v[i] * u[i].transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(b, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

// Sharpness (variance of the Laplacian), mean and clipped fraction of a grey image.
void ImageQuality(const cv::Mat& gray, double* sharpness, double* mean, double* clipped) {
  cv::Mat lap;
  cv::Laplacian(gray, lap, CV_32F, 3);
  cv::Scalar m, sd;
  cv::meanStdDev(lap, m, sd);
  *sharpness = sd[0] * sd[0];
  *mean = cv::mean(gray)[0];
  const double dark = cv::countNonZero(gray <= 3), bright = cv::countNonZero(gray >= 252);
  *clipped = (dark + bright) / static_cast<double>(gray.total());
}

}  // namespace

bool PhotoAlignerOptions::Check(std::string* reason) const {
  auto fail = [reason](const std::string& why) {
    if (reason) *reason = why;
    return false;
  };
  if (working_max_side < 320 || working_max_side > 4096) return fail("working_max_side: must be in [320, 4096]");
  if (num_features < 500 || num_features > 20000) return fail("num_features: must be in [500, 20000]");
  if (neighbours < 1) return fail("neighbours: must be >= 1");
  if (sequence_neighbours < 0) return fail("sequence_neighbours: must be >= 0");
  if (!(planar_ratio > 0)) return fail("planar_ratio: must be > 0");
  if (!(match_ratio > 0 && match_ratio <= 1)) return fail("match_ratio: must be in (0, 1]");
  if (!(ransac_px > 0)) return fail("ransac_px: must be > 0");
  if (min_pair_inliers < 8) return fail("min_pair_inliers: must be >= 8");
  if (!(max_prior_reprojection_px > 0)) return fail("max_prior_reprojection_px: must be > 0");
  if (!(loose_sigma_px >= 1)) return fail("loose_sigma_px: must be >= 1");
  if (!(outlier_px > 0)) return fail("outlier_px: must be > 0");
  if (min_photo_observations < 1) return fail("min_photo_observations: must be >= 1");
  if (max_iterations < 1) return fail("max_iterations: must be >= 1");
  if (!(loose_gps_factor >= 1)) return fail("loose_gps_factor: must be >= 1");
  if (!(f_sigma_fraction > 0)) return fail("f_sigma_fraction: must be > 0");
  if (!(k_sigma > 0)) return fail("k_sigma: must be > 0");
  if (!(focal_test_cost >= 0)) return fail("focal_test_cost: must be >= 0");
  if (!(distortion_test_cost >= 0)) return fail("distortion_test_cost: must be >= 0");
  if (!(nadir_prior_max_deg > 0 && nadir_prior_max_deg <= 90)) return fail("nadir_prior_max_deg: must be in (0, 90]");
  if (num_threads < 1) return fail("num_threads: must be >= 1");
  return true;
}

std::string PhotoAlignmentSummary::BriefReport() const {
  char buf[480];
  std::snprintf(buf, sizeof(buf),
                "%d/%d photos aligned in %d group(s), %d of %d pairs verified, %d tracks, %d points, %d observations, "
                "reprojection %.2f -> %.2f px (%.2f photo px), GPS residual %.2f m RMS (%.2f m over the %d kept fixes, "
                "%d rejected), %.1f s (matching %.1f s)",
                photos_aligned, photos, groups, pairs_verified, pairs_tried, tracks, points, observations, initial_rms_px,
                final_rms_px, final_rms_photo_px, prior_rms_m, prior_inlier_rms_m, kept_fixes, gps_outliers, solve_s,
                match_s);
  std::string out = buf;
  if (without_fix > 0) out += "; " + std::to_string(without_fix) + " photo(s) without a GPS fix";
  if (!calibration.empty()) out += "; " + calibration;
  return message.empty() ? out : out + "; " + message;
}

PhotoAligner::PhotoAligner(const Camera& camera, const PhotoAlignerOptions& options)
    : camera_(camera), options_(options), extractor_(OrbFor(options)) {
  scale_ = std::min(1.0, static_cast<double>(options.working_max_side) / std::max(camera.width(), camera.height()));
  const int w = std::max(1, static_cast<int>(std::lround(camera.width() * scale_)));
  const int h = std::max(1, static_cast<int>(std::lround(camera.height() * scale_)));
  working_camera_ = camera.PinholeEquivalent().Scaled(w, h);
}

bool PhotoAligner::AddPhoto(const cv::Mat& image, const PhotoPrior& prior) {
  const double aspect = static_cast<double>(camera_.width()) / camera_.height();
  if (image.empty() || (image.type() != CV_8UC3 && image.type() != CV_8UC1) ||
      std::abs(static_cast<double>(image.cols) / image.rows / aspect - 1) > 0.01) {
    LOG(WARNING) << "PhotoAligner: photo " << prior.id << " (" << prior.name << ") is not an 8-bit image with the camera's "
                 << camera_.width() << "x" << camera_.height() << " aspect ratio; skipped";
    return false;
  }
  // A photo of another size: the same lens, the image resized (its calibration is shared).
  const Camera camera = image.cols == camera_.width() && image.rows == camera_.height()
                            ? camera_ : camera_.Scaled(image.cols, image.rows);
  const double scale = std::min(1.0, static_cast<double>(options_.working_max_side) / std::max(image.cols, image.rows));
  const int ww = std::max(1, static_cast<int>(std::lround(image.cols * scale)));
  const int wh = std::max(1, static_cast<int>(std::lround(image.rows * scale)));
  cv::Mat gray = image;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  cv::Mat small;
  cv::resize(gray, small, cv::Size(ww, wh), 0, 0, cv::INTER_AREA);
  Photo photo;
  photo.prior = prior;
  photo.width = image.cols;
  photo.height = image.rows;
  photo.working = camera.PinholeEquivalent().Scaled(ww, wh);
  ImageQuality(small, &photo.sharpness, &photo.mean_intensity, &photo.clipped_fraction);
  photo.features = extractor_.Extract(small);
  const double sx = static_cast<double>(ww) / image.cols;
  const double sy = static_cast<double>(wh) / image.rows;
  photo.px.reserve(photo.features.keypoints.size());
  photo.raw.reserve(photo.features.keypoints.size());
  for (const cv::KeyPoint& kp : photo.features.keypoints) {
    // Working pixel → original pixel → undistorted original pixel → undistorted working pixel.
    const Eigen::Vector2d original((kp.pt.x + 0.5) / sx - 0.5, (kp.pt.y + 0.5) / sy - 0.5);
    const Eigen::Vector2d u = camera.UndistortPixel(original);
    photo.px.emplace_back((u.x() + 0.5) * sx - 0.5, (u.y() + 0.5) * sy - 0.5);
    photo.raw.emplace_back(kp.pt.x, kp.pt.y);
  }
  photos_.push_back(std::move(photo));
  return true;
}

std::vector<PhotoAligner::PairGeometry> PhotoAligner::MatchPairs(const std::vector<std::pair<int, int>>& pairs) const {
  MatchOptions match_options;
  match_options.ratio = options_.match_ratio;
  match_options.max_distance = 64;
  std::vector<std::optional<PairGeometry>> found(pairs.size());
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t p = next++; p < pairs.size(); p = next++) {
      const auto [a, b] = pairs[p];
      const Photo& pa = photos_[a];
      const Photo& pb = photos_[b];
      if (pa.features.descriptors.empty() || pb.features.descriptors.empty()) continue;
      const std::vector<std::pair<int, int>> matches =
          MatchBruteForce(pa.features.descriptors, pb.features.descriptors, match_options);
      if (static_cast<int>(matches.size()) < options_.min_pair_inliers) continue;
      // Normalised image coordinates (the photos may differ in size), threshold in them.
      std::vector<cv::Point2d> xa, xb;
      for (const auto& [ia, ib] : matches) {
        xa.emplace_back((pa.px[ia].x() - pa.working.cx()) / pa.working.fx(), (pa.px[ia].y() - pa.working.cy()) / pa.working.fy());
        xb.emplace_back((pb.px[ib].x() - pb.working.cx()) / pb.working.fx(), (pb.px[ib].y() - pb.working.cy()) / pb.working.fy());
      }
      const double threshold = options_.ransac_px / (0.5 * (pa.working.fx() + pb.working.fx()));
      const cv::Mat eye = cv::Mat::eye(3, 3, CV_64F);
      cv::Mat inlier_mask;
      const cv::Mat e = cv::findEssentialMat(xa, xb, eye, cv::RANSAC, 0.999, threshold, inlier_mask);
      if (e.rows != 3 || e.cols != 3 || cv::countNonZero(inlier_mask) < options_.min_pair_inliers) continue;
      PairGeometry g;
      g.a = a;
      g.b = b;
      // Flat ground (fields, a beach) makes the essential matrix ill-posed: a whole family
      // fits a plane, and RANSAC picks any, tens of degrees off. When a homography explains
      // the matches as well, the pose comes from it instead: of its decompositions, the one
      // with every point in front and the plane facing the camera (normal nearest the
      // optical axis; a survey looks down, fixed wings within ~30 degrees).
      cv::Mat h_mask;
      const cv::Mat h = cv::findHomography(xa, xb, cv::RANSAC, threshold, h_mask, 2000, 0.999);
      const int e_inliers = cv::countNonZero(inlier_mask);
      const int h_inliers = h.empty() ? 0 : cv::countNonZero(h_mask);
      bool from_h = false;
      if (h_inliers >= options_.min_pair_inliers && h_inliers >= options_.planar_ratio * e_inliers) {
        std::vector<cv::Mat> rs, ts, normals;
        cv::decomposeHomographyMat(h, eye, rs, ts, normals);
        double best_nz = -1;
        for (size_t k = 0; k < rs.size(); ++k) {
          const double nz = normals[k].at<double>(2);
          if (nz <= best_nz) continue;
          // n^T m > 0 for the inliers' rays in a: the points are in front of camera a.
          int behind = 0;
          for (size_t m = 0; m < matches.size(); ++m) {
            if (!h_mask.at<uchar>(static_cast<int>(m))) continue;
            const double d = normals[k].at<double>(0) * xa[m].x + normals[k].at<double>(1) * xa[m].y + nz;
            behind += d <= 0 ? 1 : 0;
          }
          if (behind > h_inliers / 10) continue;
          const double tn = cv::norm(ts[k]);
          if (!(tn > 1e-9)) continue;
          best_nz = nz;
          for (int u = 0; u < 3; ++u) {
            g.t_ba(u) = ts[k].at<double>(u) / tn;
            for (int v = 0; v < 3; ++v) g.r_ba(u, v) = rs[k].at<double>(u, v);
          }
        }
        from_h = best_nz > 0;
      }
      if (from_h) {
        g.inliers = h_inliers;
        g.planar = true;
        for (size_t m = 0; m < matches.size(); ++m) {
          if (h_mask.at<uchar>(static_cast<int>(m))) g.matches.push_back(matches[m]);
        }
      } else {
        // The pair's relative pose (cam_b_from_cam_a; t: camera a's centre in b, unit length).
        cv::Mat r_cv, t_cv, pose_mask = inlier_mask.clone();
        const int in_front = cv::recoverPose(e, xa, xb, eye, r_cv, t_cv, pose_mask);
        if (in_front < options_.min_pair_inliers) continue;
        g.inliers = in_front;
        for (int u = 0; u < 3; ++u) {
          g.t_ba(u) = t_cv.at<double>(u);
          for (int v = 0; v < 3; ++v) g.r_ba(u, v) = r_cv.at<double>(u, v);
        }
        for (size_t m = 0; m < matches.size(); ++m) {
          if (pose_mask.at<uchar>(static_cast<int>(m))) g.matches.push_back(matches[m]);
        }
      }
      found[p] = std::move(g);
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < options_.num_threads; ++t) threads.emplace_back(work);
  work();
  for (std::thread& t : threads) t.join();
  std::vector<PairGeometry> out;
  for (std::optional<PairGeometry>& g : found) {
    if (g) out.push_back(std::move(*g));
  }
  return out;
}

void PhotoAligner::OrientFromPairs(const std::vector<PairGeometry>& pairs, std::vector<Rigid3d>* world_from_cam,
                                   std::vector<int>* group) const {
  const int n = num_photos();
  std::vector<int>& block = *group;
  block.assign(n, -1);
  std::vector<Eigen::Matrix3d> q(n, Eigen::Matrix3d::Identity());  // root_from_cam within a block
  std::vector<int> order(pairs.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int x, int y) { return pairs[x].inliers > pairs[y].inliers; });
  int blocks = 0;
  for (int root = 0; root < n; ++root) {
    if (block[root] >= 0) continue;
    block[root] = blocks;
    bool grew = true;
    while (grew) {  // Prim's tree: the strongest pair leaving the block, until none is left
      grew = false;
      for (const int e : order) {
        const PairGeometry& g = pairs[e];
        if ((block[g.a] == blocks) == (block[g.b] == blocks)) continue;
        if (block[g.a] == blocks) {
          q[g.b] = q[g.a] * g.r_ba.transpose();
          block[g.b] = blocks;
        } else {
          q[g.a] = q[g.b] * g.r_ba;
          block[g.a] = blocks;
        }
        grew = true;
        break;
      }
    }
    ++blocks;
  }
  for (int c = 0; c < blocks; ++c) {
    // Baselines: the pairs' directions against the GPS baselines.
    std::vector<Eigen::Vector3d> bu, bv;
    std::vector<int> members;
    for (int i = 0; i < n; ++i) {
      if (block[i] == c) members.push_back(i);
    }
    if (members.size() < 2) continue;  // a lone photo keeps its prior attitude
    for (const PairGeometry& g : pairs) {
      if (block[g.a] != c) continue;
      const PhotoPrior& pa = photos_[g.a].prior;
      const PhotoPrior& pb = photos_[g.b].prior;
      if (!pa.has_fix || !pb.has_fix) continue;
      const Eigen::Vector3d baseline = pa.position - pb.position;
      const double sigma = std::hypot(pa.sigma_h_m, pb.sigma_h_m);
      if (baseline.norm() < 3 * sigma) continue;  // direction lost in the GPS noise
      bu.push_back(q[g.b] * g.t_ba);
      bv.push_back(baseline.normalized());
    }
    // Optical axes against the attitude priors (or nadir). Without an attitude prior the
    // nadir guess is kept, after a first solve, only for the photos that look down within
    // nadir_prior_max_deg: a fixed wing without a gimbal banks by 30 degrees in turns.
    Eigen::Matrix3d world_from_root = Eigen::Matrix3d::Identity();
    for (int round = 0; round < 2; ++round) {
      std::vector<Eigen::Vector3d> u = bu, v = bv;
      std::vector<double> w(u.size(), 1.0);
      for (const int i : members) {
        const Eigen::Vector3d axis_prior = (*world_from_cam)[i].rotation * Eigen::Vector3d::UnitZ();
        if (round == 1 && !photos_[i].prior.world_from_cam_rotation) {
          const Eigen::Vector3d axis = world_from_root * q[i] * Eigen::Vector3d::UnitZ();
          if (axis.dot(axis_prior) < std::cos(options_.nadir_prior_max_deg * M_PI / 180)) continue;
        }
        u.push_back(q[i] * Eigen::Vector3d::UnitZ());
        v.push_back(axis_prior);
        w.push_back(1.0);
      }
      world_from_root = SolveWahba(u, v, w);
    }
    for (const int i : members) (*world_from_cam)[i].rotation = Eigen::Quaterniond(world_from_root * q[i]).normalized();
    VLOG(1) << "PhotoAligner: block " << c << " of " << members.size() << " photos oriented from " << bu.size()
            << " baselines";
  }
}

}  // namespace orthofuse
