#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <vector>

#include "core/geometry/camera.h"
#include "core/geometry/rigid3.h"
#include "app/sim/height_field.h"

namespace orthofuse {

// A textured flat ground in a local ENU frame (x east, y north, z up, metres): the centre of
// the texture lies at ENU (0, 0, 0) and its "up" (−row) direction points at azimuth
// `heading_deg` (clockwise from north).
struct GroundTexture {
  cv::Mat image;             // CV_8UC3 BGR
  double gsd_m = 0.1;        // metres per texture pixel, > 0
  double heading_deg = 0.0;  // azimuth of the texture's up direction, degrees

  // 3x3 affine map of homogeneous texture pixel coordinates (col, row, 1), pixel centres at
  // integers (OpenCV convention), to ENU (x, y, 1) on the ground.
  Eigen::Matrix3d EnuFromPixel() const;
};

// Renders what a camera sees of a GroundTexture, as a real camera would image it: every
// output pixel's ray (through the lens model, so distortion is exact) is intersected with the
// ground, and the texture is sampled trilinearly from a Gaussian mip pyramid at the level that
// matches that pixel's footprint on the ground (anti-aliased, no shimmering).
//
//   GroundRenderer renderer(texture, camera);
//   cv::Mat view = renderer.Render(world_from_cam);  // camera.width() x camera.height()
//
// Pixels whose ray misses the ground or leaves the texture are black and 0 in `valid`.
// Render() is const and thread-safe; construction builds the pyramid (~1.3x the texture).
//
// Relief: with a HeightField the texture is draped over the heights (texture pixel at ENU
// (x, y) shows on the surface point (x, y, H(x, y)): the texture is the true orthophoto) and
// each ray is cast against the surface (HeightField::Intersect: the nearest surface wins, so
// hills occlude). Without one (or an empty one) the ground is the plane z = 0, intersected
// in closed form — the exact flat path.
class GroundRenderer {
 public:
  GroundRenderer(const GroundTexture& texture, const Camera& camera,
                 const HeightField& relief = HeightField());

  // world_from_cam: camera pose in the ground's ENU frame (OpenCV camera axes).
  // valid (optional): CV_8U, 255 where the ground texture was seen.
  cv::Mat Render(const Rigid3d& world_from_cam, cv::Mat* valid = nullptr) const;

  const Camera& camera() const { return camera_; }
  const HeightField& relief() const { return relief_; }

 private:
  // Trilinear mip sample at texture pixel `px` for a footprint of `footprint_m` on the ground.
  cv::Vec3b Sample(const Eigen::Vector3d& px, double footprint_m) const;

  GroundTexture texture_;
  Camera camera_;
  HeightField relief_;                // empty: flat ground at z = 0
  std::vector<cv::Mat> pyramid_;      // level 0 = texture, each next one pyrDown'ed
  std::vector<Eigen::Vector3f> rays_;  // per output pixel: ray in camera axes, z = 1 (NaN: none)
};

}  // namespace orthofuse
