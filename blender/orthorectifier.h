#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "core/geometry/camera.h"
#include "core/geometry/ground_plane.h"
#include "core/geometry/height_grid.h"
#include "core/geometry/rigid3.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {


// The global pixel grid of one mosaic level in the map CRS: pixel (px, py) covers easting
// [px·gsd, (px+1)·gsd) and northing (−(py+1)·gsd, −py·gsd] — columns east, rows south, as in
// an image, with the origin at map (0, 0) so that every flight's pixels line up.
struct MapPixelGrid {
  double gsd_m = 0.1;
  Eigen::Vector2d MapFromPixel(double px, double py) const {  // pixel centres at +0.5
    return Eigen::Vector2d((px + 0.5) * gsd_m, -(py + 0.5) * gsd_m);
  }
  Eigen::Vector2d PixelFromMap(const Eigen::Vector2d& en) const {
    return Eigen::Vector2d(en.x() / gsd_m - 0.5, -en.y() / gsd_m - 0.5);
  }
};

struct OrthoOptions {
  double max_view_angle_deg = 50.0;  // rays farther than this from the plane normal are clipped, (0, 85]
  double max_footprint_m = 3000.0;   // keyframes whose clipped footprint spans more are rejected, > 0
  int lattice_px = 16;               // exact mapping every this many output pixels, bilinear between, [1, 64]
  // On a height grid, patch.weight is multiplied by (cos local incidence / cos incidence on
  // the fallback plane)^p, so that the source weight's flat-ground incidence term (see
  // KeyframeWeight, incidence_power) becomes the local surface's; 0 = off, [0, 8]. No effect
  // on a plane.
  double surface_incidence_power = 2.0;
  bool Check(std::string* reason) const;
};

// One keyframe ortho-rectified onto a MapPixelGrid, with what the blender needs to weight it.
struct OrthoPatch {
  cv::Mat bgr;             // CV_8UC3 in mosaic pixels (black where not seen)
  cv::Mat valid;           // CV_8U 255 where the keyframe sees the ground within the clip angle
  cv::Mat weight;          // CV_32F blending weight: the source weight map carried along, 0 where not valid
  cv::Mat centre_radius;   // CV_32F distance of the source pixel from the image centre, 0..1 at the corners
  cv::Mat cos_incidence;   // CV_32F cosine of the angle between the view ray and the local ground normal
  cv::Point offset_px;     // global pixel of bgr(0, 0)
  double nadir_gsd_m = 0;  // ground size of one source pixel straight below the camera, metres
  std::string rejected;    // why the keyframe gives no patch ("" = it does)
};

// Ortho-rectifies keyframes: each output pixel's map position goes through WGS84 to the
// ground model in ENU and is projected into the keyframe through the lens model (so
// distortion is removed exactly); the image is sampled bilinearly (INTER_AREA-like
// prefiltering when the keyframe is much finer than the mosaic). Const and thread-safe.
//
// The ground model is one mechanism: a HeightGrid, whose fallback plane is the ground where
// it has no cells (a plane alone is a HeightGrid without points, and gives bit-identical
// patches to the plane constructor). The exact mapping is computed on a lattice of map pixels
// (every lattice_px) whose nodes take their heights from the model: the lattice is the
// per-cell mesh, its nodes the vertices, bilinear between; so relief is rectified where it
// is, and the incidence uses the local surface normal. The view-angle clip stays against the
// fallback plane's normal (it limits the viewing geometry, not the terrain).
//
//   Orthorectifier ortho(camera, enu, utm, MapPixelGrid{0.1}, HeightGrid(plane), OrthoOptions());
//   OrthoPatch patch = ortho.Rectify(image, world_from_cam);
class Orthorectifier {
 public:
  Orthorectifier(const Camera& camera, const LocalEnu& enu, const MapProjection& map,
                 const MapPixelGrid& grid, const GroundPlane& plane, const OrthoOptions& options);
  // On a height grid (copied: pass a snapshot nobody writes to).
  Orthorectifier(const Camera& camera, const LocalEnu& enu, const MapProjection& map,
                 const MapPixelGrid& grid, const HeightGrid& ground, const OrthoOptions& options);

  // `source_weight` (optional, CV_32F of the image's size): a per-source-pixel blending
  // weight, warped with the image into patch.weight; without it the weight is 1 where valid.
  OrthoPatch Rectify(const cv::Mat& image, const Rigid3d& world_from_cam,
                     const cv::Mat* source_weight = nullptr) const;

  // Where the ray `ray` (ENU, any length) from `centre` (ENU) meets the ground model; false
  // when it does not go down or does not converge onto the surface.
  bool IntersectGround(const Eigen::Vector3d& centre, const Eigen::Vector3d& ray,
                       Eigen::Vector3d* p_in_enu) const;
  // Mosaic px (continuous, MapPixelGrid) of the ground seen through an n × n lattice of image
  // pixels (corners included) at `world_from_cam`; NaN for pixels whose ray is beyond the
  // clip angle or misses the ground. For measuring how far a pose or ground change moves the
  // footprint.
  std::vector<Eigen::Vector2d> FootprintSamples(const Rigid3d& world_from_cam, int n) const;
  // Height of the camera above the ground model below it, metres (the plane distance on a plane).
  double HeightAboveGround(const Eigen::Vector3d& centre) const;

  const HeightGrid& ground() const { return ground_; }
  const MapPixelGrid& grid() const { return grid_; }

 private:
  // The ground point of a map position (on the ground model), ENU metres.
  Eigen::Vector3d GroundAt(const Eigen::Vector2d& en) const;

  Camera camera_;
  const LocalEnu& enu_;
  const MapProjection& map_;
  MapPixelGrid grid_;
  GroundPlane plane_;  // ground_.fallback()
  HeightGrid ground_;
  OrthoOptions options_;
};

}  // namespace orthofuse
