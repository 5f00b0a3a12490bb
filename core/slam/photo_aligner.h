#pragma once
// Aligns a folder of overlapping photos (a survey grid, each photo with its own GPS fix) for
// the mosaic: the photo counterpart of the video SLAM. A sequential tracker is the wrong tool
// for a sparse grid (lanes meet only sideways, consecutive photos across a turn share little),
// so every photo is matched against its nearest neighbours by camera position:
//
//   1. ORB features at a working resolution, keypoints undistorted through the camera model;
//   2. candidate pairs: each photo with its `neighbours` nearest photos (prior centres);
//      brute-force matching with the ratio test, verified by an essential-matrix RANSAC;
//   3. tracks: the verified matches joined across photos (union-find); a track that holds two
//      keypoints of one photo is dropped;
//   4. points triangulated from the prior poses (GPS position + gimbal attitude, or nadir along
//      the flight direction), kept when in front of every view and near their observations;
//   5. bundle adjustment (core/bundle_adjuster) with one CameraCentreCost per photo on its GPS
//      position: a loose pass (robust to the priors' metre-level errors), observations beyond
//      outlier_px dropped, then a pass at full weight. The GPS priors fix scale and gauge, so
//      the result is in the priors' (ENU) frame.
//
//   PhotoAligner aligner(camera, PhotoAlignerOptions{});
//   for (...) aligner.AddPhoto(image, prior);   // features only are kept
//   PhotoAlignment a = aligner.Solve();
//   a.photos[i].world_from_cam, a.points[i] (world points photo i sees)
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/geometry/camera.h"
#include "core/slam/orb_extractor.h"
#include "core/geometry/rigid3.h"

namespace orthofuse {

struct PhotoPrior {
  int64_t id = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // camera centre, world (ENU) metres
  double sigma_h_m = 2.0;                               // its 1-sigma, horizontal / vertical
  double sigma_v_m = 4.0;
  // world_from_cam rotation (e.g. from the gimbal attitude) when known; otherwise the photo is
  // assumed nadir, image top along the flight direction (from its neighbours in id order).
  std::optional<Eigen::Quaterniond> world_from_cam_rotation;
};

struct PhotoAlignerOptions {
  int working_max_side = 1200;          // features on images downscaled to this, [320, 4096]
  int num_features = 4000;              // ORB features per photo, [500, 20000]
  int neighbours = 8;                   // candidate pairs per photo (nearest centres), >= 1
  double match_ratio = 0.8;             // ratio test, (0, 1]
  double ransac_px = 2.0;               // essential-matrix RANSAC threshold, working px, > 0
  int min_pair_inliers = 40;            // a verified pair has at least these, >= 8
  double max_prior_reprojection_px = 120.0;  // a track triangulated from the priors must project this close, > 0
  double loose_sigma_px = 8.0;          // observation sigma of the first BA pass, >= 1
  double outlier_px = 4.0;              // observations further off after it are dropped, > 0
  int min_photo_observations = 30;      // fewer: the photo keeps its prior pose, not aligned, >= 1
  int max_iterations = 100;             // per BA pass, >= 1
  // Returns false with the field's name and why when a value is out of range.
  bool Check(std::string* reason) const;
};

struct AlignedPhoto {
  int64_t id = 0;
  Rigid3d world_from_cam;  // refined; the prior pose when !aligned
  bool aligned = false;    // tied to the others by at least min_photo_observations inliers
  int observations = 0;    // inlier observations after the final pass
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
  double prior_rms_m = 0;     // RMS distance of the aligned centres from their GPS priors
  double solve_s = 0;         // wall clock of Solve()
  double match_s = 0;         // of which matching and verifying the pairs
  std::string message;        // why nothing could be aligned, or empty
  // One line: "18/18 photos aligned, 61 of 95 pairs, 5210 points, 0.62 px, 1.9 m from GPS".
  std::string BriefReport() const;
};

struct PhotoAlignment {
  std::vector<AlignedPhoto> photos;                  // in AddPhoto order
  std::vector<std::vector<Eigen::Vector3d>> points;  // per photo: the world points it observes
  PhotoAlignmentSummary summary;
};

class PhotoAligner {
 public:
  // Throws std::invalid_argument when the options fail Check().
  PhotoAligner(const Camera& camera, const PhotoAlignerOptions& options);

  // Extracts the photo's features (image: CV_8UC3 or CV_8UC1 of the camera's size; others are
  // refused with false and a warning). Ids must be unique.
  bool AddPhoto(const cv::Mat& image, const PhotoPrior& prior);
  int num_photos() const { return static_cast<int>(photos_.size()); }

  // Matches, triangulates and adjusts everything added so far.
  PhotoAlignment Solve() const;

 private:
  struct PairGeometry;
  // Replaces the prior rotations of every photo tied to others by verified pairs.
  void OrientFromPairs(const std::vector<PairGeometry>& pairs, std::vector<Rigid3d>* world_from_cam) const;

  struct Photo {
    PhotoPrior prior;
    FrameFeatures features;
    std::vector<Eigen::Vector2d> px;  // undistorted working pixels of the keypoints
  };
  Camera camera_;
  Camera working_camera_;  // pinhole, working size
  double scale_ = 1.0;     // working / original pixels
  PhotoAlignerOptions options_;
  OrbExtractor extractor_;
  std::vector<Photo> photos_;
};

}  // namespace orthofuse
