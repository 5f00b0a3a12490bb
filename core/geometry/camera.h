#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace orthofuse {

// The lens models a Camera can have. Their formulas are OpenCV's exactly, so that K and
// distortion from cv::calibrateCamera / cv::fisheye::calibrate can be used as they are.
enum class CameraModel {
  kPinhole,       // no distortion
  kBrownConrady,  // cv::projectPoints with (k1, k2, p1, p2, k3)
  kFisheye,       // cv::fisheye::projectPoints (equidistant, k1..k4), skew (alpha) = 0
};

// "pinhole", "brown_conrady", "fisheye" — the YAML spelling.
const char* ToString(CameraModel model);
// Parses the YAML spelling; false when `name` is none of them.
bool CameraModelFromString(const std::string& name, CameraModel* model);
// Number of distortion coefficients the model takes: 0, 5 or 4.
int NumDistortionParams(CameraModel model);

// An intrinsic camera: image size, K (fx, fy, cx, cy in pixels) and lens distortion.
//
// Pixel convention: OpenCV's — pixel (0, 0) is the *centre* of the top-left pixel, so the
// image spans [-0.5, width - 0.5] x [-0.5, height - 0.5] and its geometric centre is
// ((width - 1) / 2, (height - 1) / 2). Camera axes: OpenCV's, x right, y down, z forward.
//
//   Camera cam = Camera::BrownConrady(4000, 3000, 2340, 2340, 1999.5, 1499.5,
//                                     {-0.1, 0.05, 0, 0, 0});
//   std::string why;
//   if (!cam.Check(&why)) LOG(FATAL) << why;
//   Eigen::Vector2d px = cam.Project(p_in_cam);          // distorted pixel
//   Eigen::Vector3d ray_in_cam = cam.Unproject(px);       // unit ray back
//   Camera small = cam.Scaled(1000, 750);                 // for a 1/4-size image
//
// Immutable after construction; every method is const and thread-safe.
class Camera {
 public:
  // A 1x1 pinhole with fx = fy = 1; Check() passes. Prefer the factories.
  Camera() = default;
  // General constructor. `distortion` must have NumDistortionParams(model) entries (checked
  // by Check(), not here: an invalid camera can be built so that a loader can report it).
  Camera(CameraModel model, int width, int height, double fx, double fy, double cx, double cy,
         std::vector<double> distortion = {});

  static Camera Pinhole(int width, int height, double fx, double fy, double cx, double cy);
  // k = {k1, k2, p1, p2, k3}, OpenCV's order.
  static Camera BrownConrady(int width, int height, double fx, double fy, double cx, double cy,
                             const std::vector<double>& k);
  // k = {k1, k2, k3, k4}, cv::fisheye's order.
  static Camera Fisheye(int width, int height, double fx, double fy, double cx, double cy,
                        const std::vector<double>& k);

  CameraModel model() const { return model_; }
  int width() const { return width_; }    // pixels
  int height() const { return height_; }  // pixels
  double fx() const { return fx_; }       // pixels
  double fy() const { return fy_; }       // pixels
  double cx() const { return cx_; }       // pixels, OpenCV pixel-centre convention
  double cy() const { return cy_; }       // pixels
  const std::vector<double>& distortion() const { return distortion_; }
  // Free-form label and provenance ("DJI FC300S, nominal, uncalibrated"); not used in maths.
  const std::string& name() const { return name_; }
  const std::string& notes() const { return notes_; }
  void set_name(const std::string& name) { name_ = name; }
  void set_notes(const std::string& notes) { notes_ = notes; }

  // [fx 0 cx; 0 fy cy; 0 0 1].
  Eigen::Matrix3d K() const;
  // The same as cv::Mat (CV_64F 3x3) and the distortion as a CV_64F 1xN row (N = 0 for a
  // pinhole), ready for cv::solvePnP / cv::projectPoints / cv::fisheye::*.
  cv::Mat CvK() const;
  cv::Mat CvDistortion() const;

  // Distorted pixel of a point in camera axes. Pinhole and Brown–Conrady need z > 0 and
  // return NaN otherwise. Fisheye uses theta = atan2(|xy|, z), so it also maps points at or
  // behind the image plane (theta up to pi); for z > 0 it equals cv::fisheye::projectPoints.
  Eigen::Vector2d Project(const Eigen::Vector3d& p_in_cam) const;

  // Unit-norm ray in camera axes through pixel `px` (any pixel, also outside the image):
  // the inverse of Project up to scale. For distorted models the lens is inverted by
  // Newton's method to ~1e-15 in normalised coordinates (far below 1e-6 px); this is exact
  // only where the distortion is invertible, which Check() verifies over the whole image.
  // Returned unit-norm (not z = 1) because a fisheye can see at and beyond 90 degrees;
  // divide by z for normalised image coordinates when z > 0.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& px) const;

  // Where pixel `px` lands in an ideal pinhole image with the same size and K: the
  // undistorted pixel. NaN when the ray is at or beyond 90 degrees (fisheye only).
  Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& px) const;

  // The camera for the same lens in an image resized to new_width x new_height (e.g. with
  // cv::resize). Uses OpenCV's pixel-centre convention, in which cv::resize maps
  // x_new = (x_old + 0.5) * s - 0.5: fx' = fx * sx, cx' = (cx + 0.5) * sx - 0.5 (likewise y,
  // with sx = new_width / width, sy = new_height / height). Distortion is in normalised
  // coordinates and stays as it is.
  Camera Scaled(int new_width, int new_height) const;

  // The camera of the sub-image [x0, x0 + new_width) x [y0, y0 + new_height) (pixels) of
  // this one's image, e.g. a 16:9 crop of a 4:3 sensor: cx' = cx - x0, cy' = cy - y0.
  Camera Cropped(int x0, int y0, int new_width, int new_height) const;

  // This camera with the distortion removed: the ideal pinhole of UndistortPixel/UndistortMaps.
  Camera PinholeEquivalent() const;

  // Maps for cv::remap(distorted, undistorted, *map1, *map2, cv::INTER_LINEAR) that produce
  // the ideal pinhole image (same size and K) of this camera's image: map1 (x) and map2 (y)
  // are CV_32FC1, width x height, holding the distorted source pixel of each output pixel.
  // For a pinhole these are the identity. Same as cv::initUndistortRectifyMap with R = I
  // and newK = K, for both distorted models.
  void UndistortMaps(cv::Mat* map1, cv::Mat* map2) const;

  // True when the camera is usable; otherwise false with *reason starting with the field
  // at fault ("fx: must be > 0 ..."), as ConfigNode::Validate expects. Checks sizes > 0,
  // finite fx, fy > 0, the principal point inside the image, the distortion's length and
  // finiteness, and that the distortion is invertible (monotonic in radius) out to the
  // image corners, so that Unproject is exact everywhere in the image.
  bool Check(std::string* reason) const;

 private:
  // Lens distortion in normalised coordinates: ideal (x/z, y/z) -> distorted. Pinhole and
  // Brown–Conrady only.
  Eigen::Vector2d DistortNormalized(const Eigen::Vector2d& xu, Eigen::Matrix2d* jacobian) const;
  Eigen::Vector2d UndistortNormalized(const Eigen::Vector2d& xd) const;
  // Fisheye: theta -> theta_d and its derivative.
  double FisheyeThetaD(double theta, double* derivative) const;
  double FisheyeTheta(double theta_d) const;
  bool CheckInvertible(std::string* reason) const;

  CameraModel model_ = CameraModel::kPinhole;
  int width_ = 1;
  int height_ = 1;
  double fx_ = 1.0;
  double fy_ = 1.0;
  double cx_ = 0.0;
  double cy_ = 0.0;
  std::vector<double> distortion_;
  std::string name_;
  std::string notes_;
};

}  // namespace orthofuse
