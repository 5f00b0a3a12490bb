#pragma once
// Aligns a folder of overlapping photos (a survey grid, each photo with its own GPS fix) for
// the mosaic: the photo counterpart of the video SLAM. A sequential tracker is the wrong tool
// for a sparse grid (lanes meet only sideways, consecutive photos across a turn share little),
// so every photo is matched against its nearest neighbours by camera position:
//
//   1. ORB features at a working resolution, keypoints undistorted through the camera model;
//   2. candidate pairs: each photo with its `neighbours` nearest photos (prior centres) and
//      the next `sequence_neighbours` in AddPhoto order (capture order: a bad fix must not
//      cut a photo off);
//      brute-force matching with the ratio test, verified by an essential-matrix RANSAC
//      (the relative pose from a homography instead when the ground is flat: there the
//      essential matrix is ill-posed);
//   3. tracks: the verified matches joined across photos (union-find); a track that holds two
//      keypoints of one photo is dropped;
//   4. points triangulated from the prior poses (GPS position + gimbal attitude, or nadir along
//      the flight direction), kept when in front of every view and near their observations;
//      a photo whose prior pose is far off (a bad fix) loses its observations there;
//   5. self-calibrating bundle adjustment (core/photo_bundle.h) with one CameraCentreCost per
//      photo on its GPS position: a loose pass (pixels at loose_sigma_px, GPS at
//      loose_gps_factor x its sigma, intrinsics held), observations beyond outlier_px dropped;
//      photos left with too few observations are resected (PnP RANSAC) from the points their
//      dropped observations see;
//   6. robust georeference (core/photo_georef.h), per group of photos tied together: a
//      RANSAC similarity from the reconstruction to the fixes, applied to the group; each
//      fix's weight from its residual (far-off fixes get none);
//   7. passes at full weight, the camera held, then refining k1, k2 and then the focal
//      length (priors: f_sigma_fraction, k_sigma), each kept only when freeing it lowers the
//      cost by more than its test (flat ground seen from one height cannot tell the focal
//      length from the ground's depth), outliers dropped between them. The result is in the priors'
//      (ENU) frame; PhotoAlignment::camera is the calibrated camera.
//
// Photos of another pixel size with the camera's aspect ratio (within 1 %) share its
// calibration, scaled (Camera::Scaled).
//
//   PhotoAligner aligner(camera, PhotoAlignerOptions{});
//   for (...) aligner.AddPhoto(image, prior);   // features (and sharpness, exposure) only are kept
//   PhotoAlignment a = aligner.Solve();
//   a.photos[i].world_from_cam, a.points[i] (world points photo i sees)
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/geometry/camera.h"
#include "core/slam/orb_extractor.h"
#include "core/geometry/rigid3.h"

namespace orthofuse {

struct PhotoBundleProblem;

struct PhotoPrior {
  int64_t id = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // camera centre, world (ENU) metres
  double sigma_h_m = 2.0;                               // its 1-sigma, horizontal / vertical
  double sigma_v_m = 4.0;
  // world_from_cam rotation (e.g. from the gimbal attitude) when known; otherwise the photo is
  // assumed nadir, image top along the flight direction (from its neighbours in id order).
  std::optional<Eigen::Quaterniond> world_from_cam_rotation;
  std::string name;  // for reports (the file name); may be empty
  double t_s = std::nan("");  // capture time, s (any epoch): GPS velocity for the lag fit; NaN = unknown
  // False: the photo has no GPS fix (a missing tag). It is aligned by the images alone,
  // starting from `position` interpolated between its neighbours with a fix (by time, else
  // by id order); the value given is ignored.
  bool has_fix = true;
};

struct PhotoAlignerOptions {
  int working_max_side = 1200;          // features on images downscaled to this, [320, 4096]
  int num_features = 4000;              // ORB features per photo, [500, 20000]
  int neighbours = 8;                   // candidate pairs per photo (nearest centres), >= 1
  int sequence_neighbours = 2;          // ... and with the next ones in AddPhoto order, >= 0
  double match_ratio = 0.8;             // ratio test, (0, 1]
  double ransac_px = 2.0;               // essential-matrix RANSAC threshold, working px, > 0
  int min_pair_inliers = 40;            // a verified pair has at least these, >= 8
  // A pair whose homography keeps this fraction of the essential matrix's inliers is taken as
  // flat ground: its relative pose from the homography, > 0 (above 1: never).
  double planar_ratio = 0.8;
  double max_prior_reprojection_px = 120.0;  // a track triangulated from the priors must project this close, > 0
  double loose_sigma_px = 8.0;          // observation sigma of the first BA pass, >= 1
  double outlier_px = 4.0;              // observations further off after it are dropped, > 0
  int min_photo_observations = 30;      // fewer: the photo keeps its prior pose, not aligned, >= 1
  int max_iterations = 100;             // per BA pass, >= 1
  double loose_gps_factor = 3.0;        // GPS sigmas are this much wider in the loose pass, >= 1
  // Refine focal length, k1, k2 of the camera (one for all photos: the constructor's; the
  // bundle adjustment takes several, the aligner does not split a set by camera yet).
  bool self_calibrate = true;
  double f_sigma_fraction = 0.1;        // prior on the focal length, fraction of it, > 0
  double k_sigma = 0.3;                 // prior on k1 and k2 about the camera's values, > 0
  // The focal length is refined only when freeing it lowers the adjustment's cost (0.5 chi2)
  // by more than this: 8 is chi2 16 for one parameter, p ~ 6e-5, >= 0.
  double focal_test_cost = 8.0;
  // The same for k1, k2 (two parameters): 10 is chi2 20, p ~ 5e-5, >= 0.
  double distortion_test_cost = 10.0;
  // Without an attitude prior the optical axis is assumed nadir when orienting a group of
  // photos; after a first orientation only photos within this of nadir keep that prior, deg.
  double nadir_prior_max_deg = 12.0;
  int num_threads = 2;                  // matching and Ceres threads, >= 1
  // Returns false with the field's name and why when a value is out of range.
  bool Check(std::string* reason) const;
};

struct AlignedPhoto {
  int64_t id = 0;
  Rigid3d world_from_cam;  // refined; the prior pose when !aligned
  bool aligned = false;    // tied to the others by at least min_photo_observations inliers
  int observations = 0;    // inlier observations after the final pass
  int group = -1;          // connected group of photos (own georeference); -1 when not aligned
  // Aligned centre minus its GPS fix, ENU metres (NaN when not aligned), and the weight its
  // fix had in the final pass (0: rejected as an outlier by the robust georeference).
  Eigen::Vector3d gps_residual_m = Eigen::Vector3d::Constant(std::nan(""));
  double gps_weight = 0;
  double sharpness = 0;       // variance of the Laplacian of the working grey image
  double mean_intensity = 0;  // 0..255, working grey image
  double clipped_fraction = 0;  // pixels at <= 3 or >= 252
  int width = 0, height = 0;  // the photo's pixel size
};

struct PhotoAlignmentSummary {
  int photos = 0;
  int photos_aligned = 0;
  int pairs_tried = 0;
  int pairs_verified = 0;
  int tracks = 0;             // tracks of >= 2 photos after dropping the inconsistent ones
  int points = 0;             // points in the final adjustment
  int observations = 0;       // inlier observations after it
  double initial_rms_px = 0;  // reprojection RMS from the priors (working px)
  double final_rms_px = 0;    // after the final pass (inliers)
  double prior_rms_m = 0;     // RMS distance of the aligned centres from their GPS priors (all fixes)
  double prior_inlier_rms_m = 0;  // the same over the fixes kept by the robust georeference
  int gps_outliers = 0;       // aligned photos whose fix got no weight
  int kept_fixes = 0;         // aligned photos whose fix was kept (weight > 0)
  int resected = 0;           // photos whose prior pose was too far off, posed from the points instead
  int without_fix = 0;        // photos without a GPS fix (placed by the images alone when aligned)
  int groups = 0;             // groups of photos tied together (each its own georeference)
  double final_rms_photo_px = 0;  // final_rms_px in the photos' own pixels
  std::string calibration;    // "camera: f 1234.5 px (start 1220.0, refined), k1 -0.05, k2 0.01 (...)"
  bool focal_refined = false;       // the focal length passed its test (else held at the start)
  bool distortion_refined = false;  // k1, k2 passed theirs
  std::string focal_test;           // the tests' figures
  double solve_s = 0;         // wall clock of Solve()
  double match_s = 0;         // of which matching and verifying the pairs
  std::string message;        // why nothing could be aligned, or empty
  // One line: "18/18 photos aligned, 61 of 95 pairs, 5210 points, 0.62 px, 1.9 m from GPS".
  std::string BriefReport() const;
};

struct PhotoAlignment {
  std::vector<AlignedPhoto> photos;                  // in AddPhoto order
  Camera camera;                                     // calibrated (the constructor's size)
  std::vector<std::vector<Eigen::Vector3d>> points;  // per photo: the world points it observes
  PhotoAlignmentSummary summary;
};

class PhotoAligner {
 public:
  // Throws std::invalid_argument when the options fail Check().
  PhotoAligner(const Camera& camera, const PhotoAlignerOptions& options);

  // Extracts the photo's features (image: CV_8UC3 or CV_8UC1 with the camera's aspect ratio;
  // others are refused with false and a warning). Ids must be unique.
  bool AddPhoto(const cv::Mat& image, const PhotoPrior& prior);
  int num_photos() const { return static_cast<int>(photos_.size()); }

  // Matches, triangulates and adjusts everything added so far (first placing the photos
  // without a fix between their neighbours).
  PhotoAlignment Solve();

 private:
  // A verified pair: relative pose and the inlier matches (keypoint indices in a, b).
  struct PairGeometry {
    int a = 0, b = 0;
    int inliers = 0;
    Eigen::Matrix3d r_ba = Eigen::Matrix3d::Identity();  // cam_b_from_cam_a
    Eigen::Vector3d t_ba = Eigen::Vector3d::Zero();      // camera a's centre in camera b, unit
    bool planar = false;                                  // pose from the homography
    std::vector<std::pair<int, int>> matches;
  };
  // Replaces the prior rotations of every photo tied to others by verified pairs; *group:
  // each photo's group of tied photos.
  void OrientFromPairs(const std::vector<PairGeometry>& pairs, std::vector<Rigid3d>* world_from_cam,
                       std::vector<int>* group) const;
  // An observation left out of a track's point (its photo's prior pose did not fit).
  struct PendingObservation {
    int point = 0;
    int keypoint = 0;
  };
  // The loose pass, resection, the robust georeference per group and the self-calibrating
  // passes; fills out->photos, points, camera and the summary.
  void AdjustAndGeoreference(PhotoBundleProblem* problem, const std::vector<int>& group,
                             const std::vector<std::vector<PendingObservation>>& pending, PhotoAlignment* out) const;
  // Photos with too few observations in the problem but enough left-out ones to points of
  // it: posed from those by PnP RANSAC and added with their inliers. Returns how many.
  int Resect(PhotoBundleProblem* problem, const std::vector<std::vector<PendingObservation>>& pending) const;
  void Results(const PhotoBundleProblem& problem, const std::vector<double>& weight,
               const std::vector<Eigen::Vector3d>& fix, PhotoAlignment* out) const;
  // Puts each photo without a fix between the nearest photos with one (time, else id order).
  void PlacePhotosWithoutFix();
  // Matches the candidate pairs (on num_threads threads), verified by essential matrices.
  std::vector<PairGeometry> MatchPairs(const std::vector<std::pair<int, int>>& pairs) const;

  struct Photo {
    PhotoPrior prior;
    FrameFeatures features;
    std::vector<Eigen::Vector2d> px;   // undistorted working pixels of the keypoints (initial camera)
    std::vector<Eigen::Vector2d> raw;  // distorted working pixels (as shot)
    Camera working;                    // the initial camera at this photo's working size (pinhole equivalent)
    int width = 0, height = 0;         // the photo's size
    double sharpness = 0, mean_intensity = 0, clipped_fraction = 0;
  };
  Camera camera_;
  Camera working_camera_;  // pinhole, working size
  double scale_ = 1.0;     // working / original pixels
  PhotoAlignerOptions options_;
  OrbExtractor extractor_;
  std::vector<Photo> photos_;
};

}  // namespace orthofuse
