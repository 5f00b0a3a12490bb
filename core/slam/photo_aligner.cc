#include "core/slam/photo_aligner.h"

#include <glog/logging.h>

#include <Eigen/SVD>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <set>
#include <stdexcept>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/slam/bundle_adjuster.h"
#include "core/slam/feature_matcher.h"
#include "core/slam/position_prior.h"
#include "core/slam/two_view_initializer.h"

namespace orthofuse {
namespace {

OrbOptions OrbFor(const PhotoAlignerOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw std::invalid_argument("PhotoAlignerOptions: " + why);
  OrbOptions orb;
  orb.num_features = options.num_features;
  return orb;
}

// Nadir camera whose image top points along `heading` (ENU, horizontal): z down, y (image
// down) backwards, x = y × z.
Eigen::Quaterniond NadirAlong(Eigen::Vector3d heading) {
  heading.z() = 0;
  if (heading.norm() < 1e-9) heading = Eigen::Vector3d::UnitY();
  heading.normalize();
  Eigen::Matrix3d r;
  r.col(1) = -heading;
  r.col(2) = -Eigen::Vector3d::UnitZ();
  r.col(0) = r.col(1).cross(r.col(2));
  return Eigen::Quaterniond(r).normalized();
}

Eigen::Matrix<double, 3, 4> Projection(const PinholeIntrinsics& k, const Rigid3d& cam_from_world) {
  Eigen::Matrix3d kk;
  kk << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1;
  Eigen::Matrix<double, 3, 4> rt;
  rt.leftCols<3>() = cam_from_world.rotation.toRotationMatrix();
  rt.col(3) = cam_from_world.translation;
  return kk * rt;
}

// Union-find over the keypoints of all photos.
class Components {
 public:
  explicit Components(size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  size_t Find(size_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void Join(size_t a, size_t b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<size_t> parent_;
};

struct Observation {
  int photo = 0;
  int keypoint = 0;
};

}  // namespace

struct PhotoAligner::PairGeometry {
  int a = 0, b = 0;
  int inliers = 0;
  Eigen::Matrix3d r_ba = Eigen::Matrix3d::Identity();  // cam_b_from_cam_a
  Eigen::Vector3d t_ba = Eigen::Vector3d::Zero();      // camera a's centre in camera b, unit
};

namespace {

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

}  // namespace

bool PhotoAlignerOptions::Check(std::string* reason) const {
  auto fail = [reason](const std::string& why) {
    if (reason) *reason = why;
    return false;
  };
  if (working_max_side < 320 || working_max_side > 4096) return fail("working_max_side: must be in [320, 4096]");
  if (num_features < 500 || num_features > 20000) return fail("num_features: must be in [500, 20000]");
  if (neighbours < 1) return fail("neighbours: must be >= 1");
  if (!(match_ratio > 0 && match_ratio <= 1)) return fail("match_ratio: must be in (0, 1]");
  if (!(ransac_px > 0)) return fail("ransac_px: must be > 0");
  if (min_pair_inliers < 8) return fail("min_pair_inliers: must be >= 8");
  if (!(max_prior_reprojection_px > 0)) return fail("max_prior_reprojection_px: must be > 0");
  if (!(loose_sigma_px >= 1)) return fail("loose_sigma_px: must be >= 1");
  if (!(outlier_px > 0)) return fail("outlier_px: must be > 0");
  if (min_photo_observations < 1) return fail("min_photo_observations: must be >= 1");
  if (max_iterations < 1) return fail("max_iterations: must be >= 1");
  return true;
}

std::string PhotoAlignmentSummary::BriefReport() const {
  char buf[320];
  std::snprintf(buf, sizeof(buf),
                "%d/%d photos aligned, %d of %d pairs verified, %d tracks, %d points, %d observations, "
                "reprojection %.2f -> %.2f px, %.2f m RMS from the GPS priors, %.1f s (matching %.1f s)",
                photos_aligned, photos, pairs_verified, pairs_tried, tracks, points, observations, initial_rms_px,
                final_rms_px, prior_rms_m, solve_s, match_s);
  return message.empty() ? buf : std::string(buf) + "; " + message;
}

PhotoAligner::PhotoAligner(const Camera& camera, const PhotoAlignerOptions& options)
    : camera_(camera), options_(options), extractor_(OrbFor(options)) {
  scale_ = std::min(1.0, static_cast<double>(options.working_max_side) / std::max(camera.width(), camera.height()));
  const int w = std::max(1, static_cast<int>(std::lround(camera.width() * scale_)));
  const int h = std::max(1, static_cast<int>(std::lround(camera.height() * scale_)));
  working_camera_ = camera.PinholeEquivalent().Scaled(w, h);
}

bool PhotoAligner::AddPhoto(const cv::Mat& image, const PhotoPrior& prior) {
  if (image.empty() || (image.type() != CV_8UC3 && image.type() != CV_8UC1) || image.cols != camera_.width() ||
      image.rows != camera_.height()) {
    LOG(WARNING) << "PhotoAligner: photo " << prior.id << " is not an 8-bit image of the camera's size "
                 << camera_.width() << "x" << camera_.height() << "; skipped";
    return false;
  }
  cv::Mat gray = image;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  cv::Mat small;
  cv::resize(gray, small, cv::Size(working_camera_.width(), working_camera_.height()), 0, 0, cv::INTER_AREA);
  Photo photo;
  photo.prior = prior;
  photo.features = extractor_.Extract(small);
  const double sx = static_cast<double>(working_camera_.width()) / camera_.width();
  const double sy = static_cast<double>(working_camera_.height()) / camera_.height();
  photo.px.reserve(photo.features.keypoints.size());
  for (const cv::KeyPoint& kp : photo.features.keypoints) {
    // Working pixel → original pixel → undistorted original pixel → undistorted working pixel.
    const Eigen::Vector2d original((kp.pt.x + 0.5) / sx - 0.5, (kp.pt.y + 0.5) / sy - 0.5);
    const Eigen::Vector2d u = camera_.UndistortPixel(original);
    photo.px.emplace_back((u.x() + 0.5) * sx - 0.5, (u.y() + 0.5) * sy - 0.5);
  }
  photos_.push_back(std::move(photo));
  return true;
}

void PhotoAligner::OrientFromPairs(const std::vector<PairGeometry>& pairs, std::vector<Rigid3d>* world_from_cam) const {
  const int n = num_photos();
  std::vector<int> block(n, -1);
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
    std::vector<Eigen::Vector3d> u, v;
    std::vector<double> w;
    int members = 0;
    for (int i = 0; i < n; ++i) {
      if (block[i] != c) continue;
      ++members;
      u.push_back(q[i] * Eigen::Vector3d::UnitZ());  // the optical axis, down for a nadir photo
      v.push_back((*world_from_cam)[i].rotation * Eigen::Vector3d::UnitZ());
      w.push_back(1.0);
    }
    if (members < 2) continue;  // a lone photo keeps its prior attitude
    for (const PairGeometry& g : pairs) {
      if (block[g.a] != c) continue;
      const PhotoPrior& pa = photos_[g.a].prior;
      const PhotoPrior& pb = photos_[g.b].prior;
      const Eigen::Vector3d baseline = pa.position - pb.position;
      const double sigma = std::hypot(pa.sigma_h_m, pb.sigma_h_m);
      if (baseline.norm() < 3 * sigma) continue;  // direction lost in the GPS noise
      u.push_back(q[g.b] * g.t_ba);
      v.push_back(baseline.normalized());
      w.push_back(1.0);
    }
    const Eigen::Matrix3d world_from_root = SolveWahba(u, v, w);
    for (int i = 0; i < n; ++i) {
      if (block[i] == c) (*world_from_cam)[i].rotation = Eigen::Quaterniond(world_from_root * q[i]).normalized();
    }
    VLOG(1) << "PhotoAligner: block " << c << " of " << members << " photos oriented from " << u.size() - members
            << " baselines";
  }
}

PhotoAlignment PhotoAligner::Solve() const {
  const auto start = std::chrono::steady_clock::now();
  const int n = num_photos();
  PhotoAlignment out;
  PhotoAlignmentSummary& s = out.summary;
  s.photos = n;
  out.points.resize(n);
  const PinholeIntrinsics k{working_camera_.fx(), working_camera_.fy(), working_camera_.cx(), working_camera_.cy()};

  // Prior poses.
  std::vector<Rigid3d> world_from_cam(n);
  for (int i = 0; i < n; ++i) {
    const PhotoPrior& p = photos_[i].prior;
    Eigen::Quaterniond r;
    if (p.world_from_cam_rotation) {
      r = p.world_from_cam_rotation->normalized();
    } else {
      const Eigen::Vector3d a = photos_[std::max(0, i - 1)].prior.position;
      const Eigen::Vector3d b = photos_[std::min(n - 1, i + 1)].prior.position;
      r = NadirAlong(b - a);
    }
    world_from_cam[i] = Rigid3d(r, p.position);
    out.photos.push_back(AlignedPhoto{p.id, world_from_cam[i], false, 0});
  }
  if (n < 2) {
    s.message = "fewer than two photos";
    return out;
  }

  // Candidate pairs: each photo with its nearest neighbours.
  std::set<std::pair<int, int>> pairs;
  for (int i = 0; i < n; ++i) {
    std::vector<int> order;
    for (int j = 0; j < n; ++j) {
      if (j != i) order.push_back(j);
    }
    const Eigen::Vector3d c = photos_[i].prior.position;
    std::sort(order.begin(), order.end(), [&](int a, int b) {
      return (photos_[a].prior.position - c).squaredNorm() < (photos_[b].prior.position - c).squaredNorm();
    });
    for (int m = 0; m < std::min<int>(options_.neighbours, static_cast<int>(order.size())); ++m) {
      pairs.insert({std::min(i, order[m]), std::max(i, order[m])});
    }
  }

  // Match and verify.
  std::vector<size_t> offset(n + 1, 0);
  for (int i = 0; i < n; ++i) offset[i + 1] = offset[i] + photos_[i].px.size();
  Components components(offset[n]);
  MatchOptions match_options;
  match_options.ratio = options_.match_ratio;
  match_options.max_distance = 64;
  const cv::Mat kmat = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  std::vector<PairGeometry> geometry;
  for (const auto& [a, b] : pairs) {
    ++s.pairs_tried;
    const Photo& pa = photos_[a];
    const Photo& pb = photos_[b];
    if (pa.features.descriptors.empty() || pb.features.descriptors.empty()) continue;
    const std::vector<std::pair<int, int>> matches =
        MatchBruteForce(pa.features.descriptors, pb.features.descriptors, match_options);
    if (static_cast<int>(matches.size()) < options_.min_pair_inliers) continue;
    std::vector<cv::Point2d> xa, xb;
    for (const auto& [ia, ib] : matches) {
      xa.emplace_back(pa.px[ia].x(), pa.px[ia].y());
      xb.emplace_back(pb.px[ib].x(), pb.px[ib].y());
    }
    cv::Mat inlier_mask;
    const cv::Mat e = cv::findEssentialMat(xa, xb, kmat, cv::RANSAC, 0.999, options_.ransac_px, inlier_mask);
    if (e.empty() || cv::countNonZero(inlier_mask) < options_.min_pair_inliers) continue;
    // The pair's relative pose (cam_b_from_cam_a; t: camera a's centre in b, unit length).
    cv::Mat r_cv, t_cv, pose_mask = inlier_mask.clone();
    const int in_front = cv::recoverPose(e, xa, xb, kmat, r_cv, t_cv, pose_mask);
    if (in_front < options_.min_pair_inliers) continue;
    ++s.pairs_verified;
    PairGeometry g;
    g.a = a;
    g.b = b;
    g.inliers = in_front;
    for (int u = 0; u < 3; ++u) {
      g.t_ba(u) = t_cv.at<double>(u);
      for (int v = 0; v < 3; ++v) g.r_ba(u, v) = r_cv.at<double>(u, v);
    }
    geometry.push_back(g);
    inlier_mask = pose_mask;
    for (size_t m = 0; m < matches.size(); ++m) {
      if (inlier_mask.at<uchar>(static_cast<int>(m))) {
        components.Join(offset[a] + matches[m].first, offset[b] + matches[m].second);
      }
    }
  }

  s.match_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  // Orientations from the images: relative rotations chained along a maximum spanning tree
  // (most inliers first), each connected block then turned into the world by the rotation
  // that best maps its baseline directions onto the GPS baselines and its optical axes onto
  // the attitude priors' (Wahba's problem). Attitude priors are only trusted for the tilt:
  // DJI photo grids can report the gimbal yaw 180 degrees off on alternate lanes.
  OrientFromPairs(geometry, &world_from_cam);

  // Tracks: components over >= 2 photos with one keypoint per photo.
  std::map<size_t, std::vector<Observation>> by_root;
  for (int i = 0; i < n; ++i) {
    for (size_t kp = 0; kp < photos_[i].px.size(); ++kp) {
      by_root[components.Find(offset[i] + kp)].push_back(Observation{i, static_cast<int>(kp)});
    }
  }
  std::vector<std::vector<Observation>> tracks;
  for (auto& [root, obs] : by_root) {
    if (obs.size() < 2) continue;
    std::set<int> seen;
    bool consistent = true;
    for (const Observation& o : obs) consistent = consistent && seen.insert(o.photo).second;
    if (consistent) tracks.push_back(std::move(obs));
  }
  s.tracks = static_cast<int>(tracks.size());

  // Triangulate from the priors: the two views with the widest baseline.
  std::vector<Rigid3d> cam_from_world(n);
  std::vector<Eigen::Matrix<double, 3, 4>> proj(n);
  for (int i = 0; i < n; ++i) {
    cam_from_world[i] = world_from_cam[i].Inverse();
    proj[i] = Projection(k, cam_from_world[i]);
  }
  BundleAdjustmentProblem problem;
  problem.intrinsics = k;
  double sum_sq = 0;
  int num_sq = 0;
  for (const std::vector<Observation>& track : tracks) {
    size_t best_a = 0, best_b = 1;
    double best = -1;
    for (size_t u = 0; u < track.size(); ++u) {
      for (size_t v = u + 1; v < track.size(); ++v) {
        const double d =
            (photos_[track[u].photo].prior.position - photos_[track[v].photo].prior.position).squaredNorm();
        if (d > best) best = d, best_a = u, best_b = v;
      }
    }
    const Observation& oa = track[best_a];
    const Observation& ob = track[best_b];
    Eigen::Vector3d x;
    if (!TriangulateLinear(proj[oa.photo], proj[ob.photo], photos_[oa.photo].px[oa.keypoint],
                           photos_[ob.photo].px[ob.keypoint], &x)) {
      continue;
    }
    bool good = true;
    double track_sq = 0;
    for (const Observation& o : track) {
      Eigen::Vector2d px;
      if (!ProjectPinhole(k, cam_from_world[o.photo], x, &px)) {
        good = false;
        break;
      }
      const double e = (px - photos_[o.photo].px[o.keypoint]).norm();
      good = good && e < options_.max_prior_reprojection_px;
      track_sq += e * e;
    }
    if (!good) continue;
    const int64_t point_id = static_cast<int64_t>(problem.points.size());
    problem.points.push_back(BaPoint{point_id, x, false});
    for (const Observation& o : track) {
      const double level_scale = photos_[o.photo].features.level_scale[photos_[o.photo].features.keypoints[o.keypoint].octave];
      problem.observations.push_back(
          BaObservation{o.photo, point_id, photos_[o.photo].px[o.keypoint], options_.loose_sigma_px * level_scale});
    }
    sum_sq += track_sq;
    num_sq += static_cast<int>(track.size());
  }
  s.initial_rms_px = num_sq > 0 ? std::sqrt(sum_sq / num_sq) : 0;

  std::vector<int> per_photo(n, 0);
  for (const BaObservation& o : problem.observations) ++per_photo[o.keyframe_id];
  std::map<int64_t, PositionPrior> priors;
  for (int i = 0; i < n; ++i) {
    if (per_photo[i] == 0) continue;
    problem.keyframes.push_back(BaKeyframe{i, cam_from_world[i], false});
    const PhotoPrior& p = photos_[i].prior;
    priors[i] = PositionPrior::Diagonal(p.position, p.sigma_h_m, p.sigma_v_m);
  }
  if (problem.keyframes.size() < 2 || problem.points.empty()) {
    s.message = "no photos could be tied together (" + std::to_string(s.pairs_verified) + " verified pairs)";
    s.solve_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return out;
  }

  BundleAdjustmentOptions ba;
  ba.max_iterations = options_.max_iterations;
  ba.first_pass_iterations = options_.max_iterations;
  ba.max_solver_time_s = 120.0;
  ba.refine_without_outliers = false;
  ba.dense_schur_max_keyframes = 60;
  for (int pass = 0; pass < 2; ++pass) {
    PositionPriorExtension gps(priors);
    BundleAdjustmentSummary summary;
    std::vector<int> outliers;
    if (!SolveBundleAdjustment(ba, &problem, &gps, &summary, &outliers)) {
      s.message = "bundle adjustment failed: " + summary.message;
      break;
    }
    VLOG(1) << "PhotoAligner: pass " << pass << ": " << summary.BriefReport() << "; " << gps.rms_m() << " m from GPS";
    s.prior_rms_m = gps.rms_m();
    // Keep the observations within outlier_px of the adjusted geometry, at full weight.
    std::map<int64_t, Rigid3d> poses;
    for (const BaKeyframe& kf : problem.keyframes) poses[kf.id] = kf.cam_from_world;
    std::vector<BaObservation> kept;
    sum_sq = 0;
    for (BaObservation o : problem.observations) {
      Eigen::Vector2d px;
      if (!ProjectPinhole(k, poses.at(o.keyframe_id), problem.points[o.point_id].p_in_world, &px)) continue;
      const double e = (px - o.pixel).norm();
      const double level_scale = o.sigma_px / (pass == 0 ? options_.loose_sigma_px : 1.0);
      if (e > options_.outlier_px * level_scale) continue;
      o.sigma_px = level_scale;
      kept.push_back(o);
      sum_sq += e * e;
    }
    problem.observations = std::move(kept);
    s.final_rms_px = problem.observations.empty() ? 0 : std::sqrt(sum_sq / problem.observations.size());
  }

  // Results.
  std::vector<int> point_views(problem.points.size(), 0);
  for (const BaObservation& o : problem.observations) ++point_views[o.point_id];
  std::fill(per_photo.begin(), per_photo.end(), 0);
  for (const BaObservation& o : problem.observations) {
    if (point_views[o.point_id] >= 2) ++per_photo[o.keyframe_id];
  }
  std::map<int64_t, Rigid3d> solved;
  for (const BaKeyframe& kf : problem.keyframes) solved[kf.id] = kf.cam_from_world;
  for (int i = 0; i < n; ++i) {
    AlignedPhoto& a = out.photos[i];
    a.observations = per_photo[i];
    a.aligned = per_photo[i] >= options_.min_photo_observations && solved.count(i);
    if (a.aligned) a.world_from_cam = solved.at(i).Inverse();
    s.photos_aligned += a.aligned ? 1 : 0;
  }
  std::vector<bool> counted(problem.points.size(), false);
  for (const BaObservation& o : problem.observations) {
    if (point_views[o.point_id] < 2 || !out.photos[o.keyframe_id].aligned) continue;
    out.points[o.keyframe_id].push_back(problem.points[o.point_id].p_in_world);
    if (!counted[o.point_id]) ++s.points, counted[o.point_id] = true;
    ++s.observations;
  }
  s.solve_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  LOG(INFO) << "PhotoAligner: " << s.BriefReport();
  return out;
}

}  // namespace orthofuse
