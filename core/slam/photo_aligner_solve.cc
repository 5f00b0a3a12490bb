// PhotoAligner::Solve: pairs → orientation → tracks → triangulation → loose BA → robust
// georeference per group → self-calibrating BA (see photo_aligner.h).
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <set>

#include <opencv2/calib3d.hpp>

#include "core/slam/bundle_adjuster.h"
#include "core/slam/photo_aligner.h"
#include "core/slam/photo_bundle.h"
#include "core/slam/photo_georef.h"
#include "core/slam/position_prior.h"
#include "core/slam/two_view_initializer.h"

namespace orthofuse {
namespace {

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

Eigen::Matrix<double, 3, 4> Projection(const Camera& k, const Rigid3d& cam_from_world) {
  Eigen::Matrix<double, 3, 4> rt;
  rt.leftCols<3>() = cam_from_world.rotation.toRotationMatrix();
  rt.col(3) = cam_from_world.translation;
  return k.K() * rt;
}

// Union-find.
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

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Keeps the observations within outlier_px × their octave's scale (sigma_px / sigma_scale)
// of the solved geometry, at sigma = the octave's scale; returns their RMS (px).
double DropOutliers(PhotoBundleProblem* p, double outlier_px, double sigma_scale) {
  std::vector<PhotoBaObservation> kept;
  double sum_sq = 0;
  for (PhotoBaObservation o : p->observations) {
    const PhotoBaView& v = p->views[o.view];
    Eigen::Vector2d px;
    if (!ProjectPhotoPoint(p->cameras[v.camera], v, p->points[o.point], &px)) continue;
    const double e = (px - o.px).norm();
    const double level_scale = o.sigma_px / sigma_scale;
    if (e > outlier_px * level_scale) continue;
    o.sigma_px = level_scale;
    kept.push_back(o);
    sum_sq += e * e;
  }
  p->observations = std::move(kept);
  return p->observations.empty() ? 0 : std::sqrt(sum_sq / p->observations.size());
}

// GPS velocity (ENU m/s) at each photo, from the fixes before and after it in time (within
// 10 s); zero when unknown.
std::vector<Eigen::Vector3d> Velocities(const std::vector<PhotoPrior>& priors) {
  std::vector<int> order;
  for (size_t i = 0; i < priors.size(); ++i) {
    if (std::isfinite(priors[i].t_s) && priors[i].has_fix) order.push_back(static_cast<int>(i));
  }
  std::sort(order.begin(), order.end(), [&](int a, int b) { return priors[a].t_s < priors[b].t_s; });
  std::vector<Eigen::Vector3d> v(priors.size(), Eigen::Vector3d::Zero());
  for (size_t k = 0; k < order.size(); ++k) {
    const PhotoPrior& a = priors[order[k > 0 ? k - 1 : k]];
    const PhotoPrior& b = priors[order[k + 1 < order.size() ? k + 1 : k]];
    const double dt = b.t_s - a.t_s;
    if (dt > 0 && dt <= 10) v[order[k]] = (b.position - a.position) / dt;
  }
  return v;
}

}  // namespace

void PhotoAligner::PlacePhotosWithoutFix() {
  const int n = num_photos();
  std::vector<int> with;
  for (int i = 0; i < n; ++i) {
    if (photos_[i].prior.has_fix) with.push_back(i);
  }
  if (with.empty()) return;
  // The key to interpolate on: capture time when every photo has one, else the id order.
  bool timed = true;
  for (const Photo& p : photos_) timed = timed && std::isfinite(p.prior.t_s);
  auto key = [&](int i) { return timed ? photos_[i].prior.t_s : static_cast<double>(i); };
  std::sort(with.begin(), with.end(), [&](int a, int b) { return key(a) < key(b); });
  for (int i = 0; i < n; ++i) {
    PhotoPrior& p = photos_[i].prior;
    if (p.has_fix) continue;
    const auto after = std::lower_bound(with.begin(), with.end(), key(i), [&](int j, double k) { return key(j) < k; });
    const int b = after == with.end() ? with.back() : *after;
    const int a = after == with.begin() ? with.front() : *(after - 1);
    const double span = key(b) - key(a);
    const double t = span > 0 ? std::clamp((key(i) - key(a)) / span, 0.0, 1.0) : 0.0;
    p.position = (1 - t) * photos_[a].prior.position + t * photos_[b].prior.position;
    p.sigma_h_m = std::max(p.sigma_h_m, 1e3);  // no measurement: only a start
    p.sigma_v_m = std::max(p.sigma_v_m, 1e3);
  }
}

PhotoAlignment PhotoAligner::Solve() {
  const auto start = std::chrono::steady_clock::now();
  PlacePhotosWithoutFix();
  const int n = num_photos();
  PhotoAlignment out;
  PhotoAlignmentSummary& s = out.summary;
  s.photos = n;
  for (const Photo& p : photos_) s.without_fix += p.prior.has_fix ? 0 : 1;
  out.points.resize(n);
  out.camera = camera_;

  // Prior poses.
  std::vector<Rigid3d> world_from_cam(n);
  for (int i = 0; i < n; ++i) {
    const Photo& ph = photos_[i];
    Eigen::Quaterniond r;
    if (ph.prior.world_from_cam_rotation) {
      r = ph.prior.world_from_cam_rotation->normalized();
    } else {
      const Eigen::Vector3d a = photos_[std::max(0, i - 1)].prior.position;
      const Eigen::Vector3d b = photos_[std::min(n - 1, i + 1)].prior.position;
      r = NadirAlong(b - a);
    }
    world_from_cam[i] = Rigid3d(r, ph.prior.position);
    AlignedPhoto a{ph.prior.id, world_from_cam[i], false, 0};
    a.sharpness = ph.sharpness;
    a.mean_intensity = ph.mean_intensity;
    a.clipped_fraction = ph.clipped_fraction;
    a.width = ph.width;
    a.height = ph.height;
    out.photos.push_back(a);
  }
  if (n < 2) {
    s.message = "fewer than two photos";
    return out;
  }

  // Candidate pairs: each photo with its nearest neighbours.
  std::set<std::pair<int, int>> pair_set;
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
      pair_set.insert({std::min(i, order[m]), std::max(i, order[m])});
    }
    // And the next photos in the order they were added (taken): a fix far off, or none,
    // must not cut a photo from the ones it overlaps.
    for (int d = 1; d <= options_.sequence_neighbours && i + d < n; ++d) pair_set.insert({i, i + d});
  }
  const std::vector<std::pair<int, int>> pairs(pair_set.begin(), pair_set.end());
  s.pairs_tried = static_cast<int>(pairs.size());
  const std::vector<PairGeometry> geometry = MatchPairs(pairs);
  s.pairs_verified = static_cast<int>(geometry.size());
  std::vector<size_t> offset(n + 1, 0);
  for (int i = 0; i < n; ++i) offset[i + 1] = offset[i] + photos_[i].px.size();
  Components components(offset[n]);
  for (const PairGeometry& g : geometry) {
    for (const auto& [ia, ib] : g.matches) components.Join(offset[g.a] + ia, offset[g.b] + ib);
  }
  s.match_s = Seconds(start);

  // Orientations from the images (see OrientFromPairs), one group per tied block.
  std::vector<int> group;
  OrientFromPairs(geometry, &world_from_cam, &group);

  // Tracks: components over >= 2 photos with one keypoint per photo.
  std::vector<std::vector<Observation>> tracks;
  {
    std::map<size_t, std::vector<Observation>> by_root;
    for (int i = 0; i < n; ++i) {
      for (size_t kp = 0; kp < photos_[i].px.size(); ++kp) {
        by_root[components.Find(offset[i] + kp)].push_back(Observation{i, static_cast<int>(kp)});
      }
    }
    for (auto& [root, obs] : by_root) {
      if (obs.size() < 2) continue;
      std::set<int> seen;
      bool consistent = true;
      for (const Observation& o : obs) consistent = consistent && seen.insert(o.photo).second;
      if (consistent) tracks.push_back(std::move(obs));
    }
  }
  s.tracks = static_cast<int>(tracks.size());

  // Triangulate from the priors: the two views with the widest baseline.
  std::vector<Rigid3d> cam_from_world(n);
  std::vector<Eigen::Matrix<double, 3, 4>> proj(n);
  for (int i = 0; i < n; ++i) {
    cam_from_world[i] = world_from_cam[i].Inverse();
    proj[i] = Projection(photos_[i].working, cam_from_world[i]);
  }
  PhotoBundleProblem problem;
  problem.cameras.push_back(PhotoCameraIntrinsics::FromCamera(camera_, options_.f_sigma_fraction, options_.k_sigma));
  std::vector<int> view_of(n, -1);
  std::vector<std::vector<PendingObservation>> pending(n);  // dropped from tracks: for resection
  double sum_sq = 0;
  int num_sq = 0;
  // Triangulates `obs` from its two widest-apart views; *kept: the observations that project
  // within max_prior_reprojection_px (in front of the camera). False when a view of the pair
  // is not among them.
  auto triangulate = [&](const std::vector<Observation>& obs, Eigen::Vector3d* x, std::vector<Observation>* kept,
                         double* kept_sq) {
    kept->clear();
    *kept_sq = 0;
    if (obs.size() < 2) return false;
    size_t best_a = 0, best_b = 1;
    double best = -1;
    for (size_t u = 0; u < obs.size(); ++u) {
      for (size_t v = u + 1; v < obs.size(); ++v) {
        const double d = (photos_[obs[u].photo].prior.position - photos_[obs[v].photo].prior.position).squaredNorm();
        if (d > best) best = d, best_a = u, best_b = v;
      }
    }
    const Observation& oa = obs[best_a];
    const Observation& ob = obs[best_b];
    if (!TriangulateLinear(proj[oa.photo], proj[ob.photo], photos_[oa.photo].px[oa.keypoint],
                           photos_[ob.photo].px[ob.keypoint], x)) {
      return false;
    }
    bool pair_kept = true;
    for (size_t u = 0; u < obs.size(); ++u) {
      const Observation& o = obs[u];
      const Eigen::Vector3d xc = cam_from_world[o.photo] * *x;
      bool good = xc.z() > 0;
      double e = 0;
      if (good) {
        const Camera& k = photos_[o.photo].working;
        const Eigen::Vector2d px(k.fx() * xc.x() / xc.z() + k.cx(), k.fy() * xc.y() / xc.z() + k.cy());
        e = (px - photos_[o.photo].px[o.keypoint]).norm();
        good = e < options_.max_prior_reprojection_px;
      }
      if (good) {
        kept->push_back(o);
        *kept_sq += e * e;
      } else if (u == best_a || u == best_b) {
        pair_kept = false;
      }
    }
    return pair_kept && kept->size() >= 2;
  };
  for (const std::vector<Observation>& track : tracks) {
    // A photo whose prior pose is far off (a bad fix) spoils the tracks it is in: drop its
    // observation, retrying without either view of the pair when the pair itself failed.
    Eigen::Vector3d x;
    std::vector<Observation> kept;
    double track_sq = 0;
    if (!triangulate(track, &x, &kept, &track_sq)) {
      std::vector<Observation> best_kept;
      Eigen::Vector3d best_x = Eigen::Vector3d::Zero();
      double best_sq = 0;
      for (size_t drop = 0; drop < track.size() && track.size() > 2; ++drop) {
        std::vector<Observation> rest;
        for (size_t u = 0; u < track.size(); ++u) {
          if (u != drop) rest.push_back(track[u]);
        }
        Eigen::Vector3d y;
        std::vector<Observation> k;
        double sq = 0;
        if (triangulate(rest, &y, &k, &sq) && k.size() > best_kept.size()) best_kept = k, best_x = y, best_sq = sq;
        if (drop >= 3) break;  // a few tries: long tracks rarely need more
      }
      if (best_kept.size() < 2) continue;
      kept = std::move(best_kept);
      x = best_x;
      track_sq = best_sq;
    }
    const int point = static_cast<int>(problem.points.size());
    problem.points.push_back(x);
    std::set<int> in_point;
    for (const Observation& o : kept) {
      in_point.insert(o.photo);
      if (view_of[o.photo] < 0) {
        view_of[o.photo] = static_cast<int>(problem.views.size());
        const Photo& ph = photos_[o.photo];
        problem.views.push_back(PhotoBaView{o.photo, 0, ph.working.width(), ph.working.height(), cam_from_world[o.photo]});
      }
      const FrameFeatures& f = photos_[o.photo].features;
      const double level_scale = f.level_scale[f.keypoints[o.keypoint].octave];
      problem.observations.push_back(PhotoBaObservation{view_of[o.photo], point, photos_[o.photo].raw[o.keypoint],
                                                        options_.loose_sigma_px * level_scale});
    }
    for (const Observation& o : track) {
      if (!in_point.count(o.photo)) pending[o.photo].push_back(PendingObservation{point, o.keypoint});
    }
    sum_sq += track_sq;
    num_sq += static_cast<int>(kept.size());
  }
  s.initial_rms_px = num_sq > 0 ? std::sqrt(sum_sq / num_sq) : 0;
  if (problem.views.size() < 2 || problem.points.empty()) {
    s.message = "no photos could be tied together (" + std::to_string(s.pairs_verified) + " verified pairs)";
    s.solve_s = Seconds(start);
    return out;
  }
  AdjustAndGeoreference(&problem, group, pending, &out);
  s.solve_s = Seconds(start);
  LOG(INFO) << "PhotoAligner: " << s.BriefReport();
  return out;
}

void PhotoAligner::AdjustAndGeoreference(PhotoBundleProblem* problem, const std::vector<int>& group,
                                         const std::vector<std::vector<PendingObservation>>& pending,
                                         PhotoAlignment* out) const {
  PhotoAlignmentSummary& s = out->summary;
  const int n = num_photos();
  std::vector<PhotoPrior> priors;
  for (const Photo& p : photos_) priors.push_back(p.prior);
  const std::vector<Eigen::Vector3d> velocity = Velocities(priors);
  int nv = static_cast<int>(problem->views.size());
  auto set_priors = [&](double factor, const std::vector<double>& weight, const std::vector<Eigen::Vector3d>& fix) {
    problem->priors.clear();
    for (int v = 0; v < nv; ++v) {
      const PhotoPrior& p = photos_[problem->views[v].id].prior;
      if (!p.has_fix) continue;
      const PositionPrior prior = PositionPrior::Diagonal(fix[v], factor * p.sigma_h_m, factor * p.sigma_v_m);
      problem->priors.push_back(PhotoBaPrior{v, prior.p, prior.sqrt_information, weight[v]});
    }
  };
  std::vector<Eigen::Vector3d> fix(nv);
  for (int v = 0; v < nv; ++v) fix[v] = priors[problem->views[v].id].position;
  std::vector<double> weight(nv, 1.0);
  for (int v = 0; v < nv; ++v) weight[v] = priors[problem->views[v].id].has_fix ? 1.0 : 0.0;

  PhotoBundleOptions ba;
  ba.max_iterations = options_.max_iterations;
  ba.num_threads = options_.num_threads;
  ba.refine_focal = false;  // held until the full-weight passes
  ba.refine_distortion = false;
  set_priors(options_.loose_gps_factor, weight, fix);
  PhotoBundleSummary bs;
  if (!SolvePhotoBundle(ba, problem, &bs)) {
    s.message = "bundle adjustment failed: " + bs.message;
    return;
  }
  VLOG(1) << "PhotoAligner: loose pass: " << bs.BriefReport();
  DropOutliers(problem, options_.outlier_px, options_.loose_sigma_px);
  s.resected = Resect(problem, pending);

  // Photos resected into the loose solution join with their fixes (weights from the georeference).
  nv = static_cast<int>(problem->views.size());
  fix.resize(nv);
  weight.resize(nv, 0.0);
  for (int v = 0; v < nv; ++v) fix[v] = priors[problem->views[v].id].position;
  // Robust georeference, one per group of tied photos.
  std::map<int, std::vector<int>> views_of_group;
  for (int v = 0; v < nv; ++v) views_of_group[group[problem->views[v].id]].push_back(v);
  s.groups = static_cast<int>(views_of_group.size());
  std::vector<int> point_group(problem->points.size(), -1);
  for (const PhotoBaObservation& o : problem->observations) point_group[o.point] = group[problem->views[o.view].id];
  std::map<int, RobustGeoreference> georef;
  for (const auto& [g, views] : views_of_group) {
    GeorefInput in;
    std::vector<int> fixed_views;  // the group's views with a fix, in `in` order
    for (const int v : views) {
      const int i = static_cast<int>(problem->views[v].id);
      if (!priors[i].has_fix) continue;
      fixed_views.push_back(v);
      in.source.push_back(problem->views[v].cam_from_world.Inverse().translation);
      in.target.push_back(priors[i].position);
      in.sigma_m.push_back(priors[i].sigma_h_m);
      in.sigma_v_m.push_back(priors[i].sigma_v_m);
      in.velocity.push_back(velocity[i]);
    }
    RobustGeoreference r = FitRobustGeoreference(in, RobustGeorefOptions());
    if (VLOG_IS_ON(2)) {
      for (size_t k = 0; k < fixed_views.size(); ++k) {
        const Eigen::Vector3d d = in.source[k] - in.target[k];
        VLOG(2) << "PhotoAligner: georef " << photos_[problem->views[fixed_views[k]].id].prior.name << ": loose centre - fix "
                << d.transpose() << ", after the fit " << r.residual_m[k].transpose() << (r.inlier[k] ? "" : " OUT");
      }
    }
    LOG(INFO) << "PhotoAligner: group " << g << " (" << views.size() << " photos, " << fixed_views.size()
              << " with a fix): " << r.BriefReport();
    if (!r.valid) r.target_from_source = Sim3d();  // no fix: the loose pass's placement stays
    for (const int v : views) {
      Rigid3d w = problem->views[v].cam_from_world.Inverse();
      w = Rigid3d(r.target_from_source.rotation * w.rotation, r.target_from_source * w.translation);
      problem->views[v].cam_from_world = w.Inverse();
    }
    for (size_t k = 0; k < fixed_views.size(); ++k) {
      const int v = fixed_views[k];
      weight[v] = r.weight[k];
      fix[v] = priors[problem->views[v].id].position - r.lag_s * velocity[problem->views[v].id];
    }
    georef[g] = std::move(r);
  }
  for (int i = 0; i < n; ++i) out->photos[i].group = group[i];
  for (size_t p = 0; p < problem->points.size(); ++p) {
    const auto it = georef.find(point_group[p]);
    if (it != georef.end()) problem->points[p] = it->second.target_from_source * problem->points[p];
  }

  // Full-weight passes: first with the camera held, then the camera refined where the data
  // support it. Each step (k1, k2; then the focal length) is kept only when it lowers the
  // adjustment's cost by more than its test (a likelihood-ratio test): over flat ground
  // photographed from one height the focal length trades off against the ground's depth,
  // and the distortion partly against the tilts, the data cannot tell, and a parameter
  // drifting along such a valley would bend the block.
  set_priors(1.0, weight, fix);
  if (!SolvePhotoBundle(ba, problem, &bs)) {
    s.message = "bundle adjustment failed: " + bs.message;
    return;
  }
  VLOG(1) << "PhotoAligner: pass 1 (camera held): " << bs.BriefReport();
  s.final_rms_px = DropOutliers(problem, options_.outlier_px, 1.0);
  if (options_.self_calibrate) {
    if (!SolvePhotoBundle(ba, problem, &bs)) {
      s.message = "bundle adjustment failed: " + bs.message;
      return;
    }
    double cost = bs.final_cost;
    auto try_step = [&](bool focal, bool distortion, double test, const char* what) {
      PhotoBundleProblem trial = *problem;
      PhotoBundleOptions o = ba;
      o.refine_focal = focal;
      o.refine_distortion = distortion;
      PhotoBundleSummary ts;
      const bool ok = SolvePhotoBundle(o, &trial, &ts);
      const double gain = cost - ts.final_cost;
      const bool keep = ok && gain > test;
      char why[160];
      std::snprintf(why, sizeof(why), "%s %s (cost -%.1f, test %.1f)", what, keep ? "refined" : "held", gain, test);
      VLOG(1) << "PhotoAligner: " << why << ": " << ts.BriefReport();
      s.focal_test += std::string(s.focal_test.empty() ? "" : ", ") + why;
      if (keep) {
        *problem = std::move(trial);
        cost = ts.final_cost;
      }
      return keep;
    };
    s.distortion_refined = try_step(false, true, options_.distortion_test_cost, "k1, k2");
    s.focal_refined = try_step(true, s.distortion_refined, options_.focal_test_cost, "focal length");
    s.final_rms_px = DropOutliers(problem, options_.outlier_px, 1.0);
  }
  Results(*problem, weight, fix, out);
}

int PhotoAligner::Resect(PhotoBundleProblem* problem, const std::vector<std::vector<PendingObservation>>& pending) const {
  std::vector<int> in_problem(num_photos(), 0);
  for (const PhotoBaObservation& o : problem->observations) ++in_problem[problem->views[o.view].id];
  int resected = 0;
  for (int i = 0; i < num_photos(); ++i) {
    const Photo& ph = photos_[i];
    if (in_problem[i] >= options_.min_photo_observations ||
        static_cast<int>(pending[i].size()) < options_.min_photo_observations) {
      continue;
    }
    std::vector<cv::Point3d> object;
    std::vector<cv::Point2d> image;
    for (const PendingObservation& p : pending[i]) {
      const Eigen::Vector3d& x = problem->points[p.point];
      object.emplace_back(x.x(), x.y(), x.z());
      image.emplace_back(ph.px[p.keypoint].x(), ph.px[p.keypoint].y());
    }
    cv::Mat rvec, tvec, inliers;
    if (!cv::solvePnPRansac(object, image, ph.working.CvK(), cv::Mat(), rvec, tvec, false, 200,
                            static_cast<float>(options_.outlier_px), 0.999, inliers, cv::SOLVEPNP_EPNP) ||
        inliers.rows < options_.min_photo_observations) {
      continue;
    }
    cv::Mat r;
    cv::Rodrigues(rvec, r);
    Eigen::Matrix3d rot;
    for (int u = 0; u < 3; ++u) {
      for (int v = 0; v < 3; ++v) rot(u, v) = r.at<double>(u, v);
    }
    const Rigid3d cam_from_world(Eigen::Quaterniond(rot).normalized(),
                                 Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
    // The view may be in the problem already with a few observations: replace its pose.
    int view = -1;
    for (size_t v = 0; v < problem->views.size(); ++v) {
      if (problem->views[v].id == i) view = static_cast<int>(v);
    }
    if (view < 0) {
      view = static_cast<int>(problem->views.size());
      problem->views.push_back(PhotoBaView{i, 0, ph.working.width(), ph.working.height(), cam_from_world});
    } else {
      problem->views[view].cam_from_world = cam_from_world;
    }
    for (int k = 0; k < inliers.rows; ++k) {
      const PendingObservation& p = pending[i][inliers.at<int>(k)];
      const double level_scale = ph.features.level_scale[ph.features.keypoints[p.keypoint].octave];
      problem->observations.push_back(PhotoBaObservation{view, p.point, ph.raw[p.keypoint], level_scale});
    }
    VLOG(1) << "PhotoAligner: photo " << i << " (" << ph.prior.name << ") resected from " << inliers.rows << " of "
            << pending[i].size() << " points";
    ++resected;
  }
  return resected;
}

void PhotoAligner::Results(const PhotoBundleProblem& problem, const std::vector<double>& weight,
                           const std::vector<Eigen::Vector3d>& fix, PhotoAlignment* out) const {
  PhotoAlignmentSummary& s = out->summary;
  const int nv = static_cast<int>(problem.views.size());
  std::vector<int> point_views(problem.points.size(), 0), per_view(nv, 0);
  for (const PhotoBaObservation& o : problem.observations) ++point_views[o.point];
  for (const PhotoBaObservation& o : problem.observations) {
    if (point_views[o.point] >= 2) ++per_view[o.view];
  }
  double sum_sq = 0, inlier_sq = 0;
  int inliers = 0;
  for (int v = 0; v < nv; ++v) {
    AlignedPhoto& a = out->photos[problem.views[v].id];
    a.observations = per_view[v];
    a.aligned = per_view[v] >= options_.min_photo_observations;
    if (!a.aligned) continue;
    a.world_from_cam = problem.views[v].cam_from_world.Inverse();
    ++s.photos_aligned;
    if (!photos_[problem.views[v].id].prior.has_fix) continue;
    a.gps_residual_m = a.world_from_cam.translation - fix[v];
    a.gps_weight = weight[v];
    sum_sq += a.gps_residual_m.squaredNorm();
    if (weight[v] > 0) {
      inlier_sq += a.gps_residual_m.squaredNorm();
      ++inliers;
    } else {
      ++s.gps_outliers;
    }
  }
  const int with_fix = inliers + s.gps_outliers;
  s.kept_fixes = inliers;
  s.prior_rms_m = with_fix > 0 ? std::sqrt(sum_sq / with_fix) : 0;
  s.prior_inlier_rms_m = inliers > 0 ? std::sqrt(inlier_sq / inliers) : 0;
  std::vector<bool> counted(problem.points.size(), false);
  for (const PhotoBaObservation& o : problem.observations) {
    const int i = static_cast<int>(problem.views[o.view].id);
    if (point_views[o.point] < 2 || !out->photos[i].aligned) continue;
    out->points[i].push_back(problem.points[o.point]);
    if (!counted[o.point]) ++s.points, counted[o.point] = true;
    ++s.observations;
  }
  // The calibrated camera at the constructor's size; RMS in the photos' own pixels.
  const PhotoCameraIntrinsics& c = problem.cameras[0];
  out->camera = c.ToCamera(camera_.width(), camera_.height());
  out->camera.set_name(camera_.name().empty() ? "self-calibrated camera" : camera_.name() + ", self-calibrated");
  char buf[200];
  std::snprintf(buf, sizeof(buf), "camera: f %.1f px (start %.1f), k1 %.4f, k2 %.4f", out->camera.fx(),
                c.f_rel_prior * camera_.width(), c.k1, c.k2);
  s.calibration = buf;
  if (!s.focal_test.empty()) s.calibration += " (" + s.focal_test + ")";
  out->camera.set_notes(std::string(options_.self_calibrate ? "self-calibrated" : "held") +
                        " by the photo aligner's bundle adjustment (" + buf + ")");
  s.final_rms_photo_px = s.final_rms_px / scale_;
  for (AlignedPhoto& a : out->photos) a.group = a.aligned ? a.group : -1;
}

}  // namespace orthofuse
