#pragma once
// Self-calibrating bundle adjustment for photo sets (core/photo_aligner.h): poses, points and,
// per physical camera, the focal length and radial distortion (k1, k2), with priors on them
// and robust GPS position priors (one weight per photo). Ceres, automatic derivatives.
//
// Intrinsics are stored in units of the image width (f_rel = fx / width), so photos of one
// camera at different pixel sizes (a resized first photo, mixed resolutions) share one block;
// the principal point is the image centre and fy = fx. Pixels are the photos' *distorted*
// working pixels (the image as shot, resized to the working size), OpenCV's pixel-centre
// convention and Brown–Conrady formulas (p1, p2, k3 held at their given values).
//
//   PhotoBundleProblem p;
//   p.cameras.push_back({f_rel, k1, k2});          // one per physical camera
//   p.views.push_back({id, camera, w, h, cam_from_world});
//   p.points.push_back(x);  p.observations.push_back({view, point, px, sigma_px});
//   p.priors.push_back({view, gps_enu, PositionPrior::Diagonal(...).sqrt_information});
//   PhotoBundleSummary s;
//   SolvePhotoBundle(PhotoBundleOptions(), &p, &s);
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry/camera.h"
#include "core/geometry/rigid3.h"

namespace orthofuse {

struct PhotoCameraIntrinsics {
  double f_rel = 1.0;  // fx / image width (fy = fx), > 0
  double k1 = 0, k2 = 0;  // radial distortion, normalised coordinates (refined)
  double p1 = 0, p2 = 0, k3 = 0;  // held
  // Priors: f_rel ~ N(f_rel_prior, (f_rel_sigma_fraction * f_rel_prior)^2), k1, k2 ~ N(k*_prior, k_sigma^2).
  double f_rel_prior = 1.0;
  double f_rel_sigma_fraction = 0.1;
  double k1_prior = 0, k2_prior = 0;
  double k_sigma = 0.3;

  // The camera for an image width x height (Brown–Conrady; pinhole centre, fx = fy).
  Camera ToCamera(int width, int height) const;
  // Starts from `camera` (its fx / width, k1, k2 and p1, p2, k3 when Brown–Conrady); the
  // priors are put at those values.
  static PhotoCameraIntrinsics FromCamera(const Camera& camera, double f_sigma_fraction, double k_sigma);
};

struct PhotoBaView {
  int64_t id = 0;
  int camera = 0;                 // index into PhotoBundleProblem::cameras
  int width = 1, height = 1;      // working image size, pixels
  Rigid3d cam_from_world;
  bool fixed = false;
};

struct PhotoBaObservation {
  int view = 0;                                     // index into views
  int point = 0;                                    // index into points
  Eigen::Vector2d px = Eigen::Vector2d::Zero();     // distorted working pixels
  double sigma_px = 1.0;                            // 1-sigma, > 0
};

// A camera-centre measurement (GPS) in the world frame, in units of its sigma through
// sqrt_information; `weight` scales it (0 = not used).
struct PhotoBaPrior {
  int view = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sqrt_information = Eigen::Matrix3d::Identity();
  double weight = 1.0;
};

struct PhotoBundleProblem {
  std::vector<PhotoCameraIntrinsics> cameras;
  std::vector<PhotoBaView> views;
  std::vector<Eigen::Vector3d> points;  // world
  std::vector<PhotoBaObservation> observations;
  std::vector<PhotoBaPrior> priors;
};

struct PhotoBundleOptions {
  double huber_sigmas = 2.4477;      // robust loss on the reprojection residual, in sigmas, > 0
  double prior_huber_sigmas = 3.0;   // robust loss on the GPS prior residual, in sigmas, > 0
  bool refine_focal = true;          // false: f_rel held
  bool refine_distortion = true;     // false: k1, k2 held (both false: the camera blocks are held)
  int max_iterations = 50;           // Levenberg-Marquardt, >= 1
  double max_solver_time_s = 60.0;   // wall-clock cap, > 0
  int num_threads = 2;               // Ceres threads, >= 1
  // Returns false naming the field when a value is out of range.
  bool Check(std::string* reason) const;
};

struct PhotoBundleSummary {
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
  double rms_px = 0;        // reprojection RMS after, over the observations solved (px)
  int observations_used = 0;  // in front of their camera at the start
  double solve_s = 0;
  bool usable = false;
  std::string message;      // why it failed, or empty
  std::string BriefReport() const;
};

// Distorted working pixel of world point x in view v; false when x is behind the camera.
bool ProjectPhotoPoint(const PhotoCameraIntrinsics& camera, const PhotoBaView& view, const Eigen::Vector3d& x,
                       Eigen::Vector2d* px);

// Solves in place (poses, points, intrinsics). Observations behind their camera at the start
// are left out. False (problem untouched) on invalid input or an unusable solution.
bool SolvePhotoBundle(const PhotoBundleOptions& options, PhotoBundleProblem* problem, PhotoBundleSummary* summary);

}  // namespace orthofuse
