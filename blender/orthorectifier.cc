#include "blender/orthorectifier.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/geometry/lattice.h"

namespace orthofuse {
namespace {

constexpr double kDeg = M_PI / 180.0;

}  // namespace

bool OrthoOptions::Check(std::string* reason) const {
  if (!(max_view_angle_deg > 0 && max_view_angle_deg <= 85)) {
    *reason = "max_view_angle_deg: must be in (0, 85] degrees";
    return false;
  }
  if (!(max_footprint_m > 0)) {
    *reason = "max_footprint_m: must be > 0 m";
    return false;
  }
  if (lattice_px < 1 || lattice_px > 64) {
    *reason = "lattice_px: must be in [1, 64]";
    return false;
  }
  if (!(surface_incidence_power >= 0 && surface_incidence_power <= 8)) {
    *reason = "surface_incidence_power: must be in [0, 8]";
    return false;
  }
  return true;
}

Orthorectifier::Orthorectifier(const Camera& camera, const LocalEnu& enu,
                               const MapProjection& map, const MapPixelGrid& grid,
                               const GroundPlane& plane, const OrthoOptions& options)
    : Orthorectifier(camera, enu, map, grid, HeightGrid(plane), options) {}

Orthorectifier::Orthorectifier(const Camera& camera, const LocalEnu& enu,
                               const MapProjection& map, const MapPixelGrid& grid,
                               const HeightGrid& ground, const OrthoOptions& options)
    : camera_(camera), enu_(enu), map_(map), grid_(grid), plane_(ground.fallback()),
      ground_(ground.Snapshot()), options_(options) {}

Eigen::Vector3d Orthorectifier::GroundAt(const Eigen::Vector2d& en) const {
  LatLon ll;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (!map_.TryReverse(en, &ll)) return Eigen::Vector3d(nan, nan, nan);
  // The point of the local vertical through (lat, lon) that lies on the ground model; on
  // relief a few more steps, as the height under the moving point changes.
  double h = plane_.point_in_enu.z();
  Eigen::Vector3d p;
  const int steps = ground_.empty() ? 3 : 6;
  for (int i = 0; i < steps; ++i) {
    p = enu_.Forward(Geodetic{ll.lat_deg, ll.lon_deg, enu_.origin().alt_m + h});
    h += ground_.HeightAt(p.x(), p.y()) - p.z();
  }
  return p;
}

double Orthorectifier::HeightAboveGround(const Eigen::Vector3d& centre) const {
  if (ground_.empty()) return plane_.normal_in_enu.dot(centre - plane_.point_in_enu);
  return centre.z() - ground_.HeightAt(centre.x(), centre.y());
}

bool Orthorectifier::IntersectGround(const Eigen::Vector3d& centre, const Eigen::Vector3d& ray,
                                     Eigen::Vector3d* p_in_enu) const {
  // On the plane first (exact, and all there is without cells).
  Eigen::Vector3d on_plane;
  double t = 0;
  if (!plane_.Intersect(centre, ray, &on_plane, &t)) return false;
  if (ground_.empty()) {
    *p_in_enu = on_plane;
    return true;
  }
  // Relief: fixed-point steps t ← (z_c − h(x(t), y(t))) / −r_z, which converge where the
  // slope times the ray's tan(off-nadir) is below 1 (always within the 85° clip on a coarse,
  // smooth grid); damped so that steeper spots settle instead of oscillating.
  if (!(-ray.z() > 1e-9)) return false;
  for (int it = 0; it < 50; ++it) {
    const Eigen::Vector3d p = centre + t * ray;
    const double t_new = (centre.z() - ground_.HeightAt(p.x(), p.y())) / -ray.z();
    const double step = t_new - t;
    t += it < 10 ? step : 0.5 * step;
    if (std::fabs(step) * ray.norm() < 1e-4) {
      if (!(t > 0)) return false;
      *p_in_enu = centre + t * ray;
      return true;
    }
  }
  return false;
}

std::vector<Eigen::Vector2d> Orthorectifier::FootprintSamples(const Rigid3d& world_from_cam, int n) const {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double cos_max = std::cos(options_.max_view_angle_deg * kDeg);
  std::vector<Eigen::Vector2d> out;
  n = std::max(n, 2);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d px(-0.5 + camera_.width() * i / (n - 1.0), -0.5 + camera_.height() * j / (n - 1.0));
      const Eigen::Vector3d ray = world_from_cam.rotation * camera_.Unproject(px);
      Eigen::Vector3d ground;
      Eigen::Vector2d en;
      LatLon ll;
      if (-ray.normalized().dot(plane_.normal_in_enu) < cos_max ||
          !IntersectGround(world_from_cam.translation, ray, &ground)) {
        out.emplace_back(nan, nan);
        continue;
      }
      const Geodetic g = enu_.Reverse(ground);
      if (!map_.TryForward(LatLon{g.lat_deg, g.lon_deg}, &en)) {
        out.emplace_back(nan, nan);
        continue;
      }
      out.push_back(grid_.PixelFromMap(en));
    }
  }
  return out;
}

OrthoPatch Orthorectifier::Rectify(const cv::Mat& image, const Rigid3d& world_from_cam,
                                   const cv::Mat* source_weight) const {
  OrthoPatch patch;
  const Eigen::Vector3d centre = world_from_cam.translation;
  const Eigen::Vector3d& n = plane_.normal_in_enu;
  const double cos_max = std::cos(options_.max_view_angle_deg * kDeg);
  const double height = HeightAboveGround(centre);  // metres
  if (!(height > 0)) {
    patch.rejected = "camera is not above the ground plane";
    return patch;
  }
  // Footprint: the image border's rays, each clipped to the view-angle cone, on the plane.
  const Eigen::Vector3d axis = world_from_cam.rotation * camera_.Unproject(
                                   Eigen::Vector2d(camera_.cx(), camera_.cy()));
  if (-axis.dot(n) < cos_max) {
    patch.rejected = "too oblique: the optical axis is more than max_view_angle_deg from the normal";
    return patch;
  }
  Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
  const int w = camera_.width(), h = camera_.height();
  for (int k = 0; k < 64; ++k) {
    const double t = (k % 16) / 16.0;
    const Eigen::Vector2d px = k < 16 ? Eigen::Vector2d(t * w, 0) : k < 32 ? Eigen::Vector2d(w, t * h)
                               : k < 48 ? Eigen::Vector2d((1 - t) * w, h) : Eigen::Vector2d(0, (1 - t) * h);
    Eigen::Vector3d ray = world_from_cam.rotation * camera_.Unproject(px);
    if (-ray.dot(n) < cos_max) {  // bisect between the axis (inside) and the ray (outside)
      double inside = 0, outside = 1;
      for (int it = 0; it < 30; ++it) {
        const double m = 0.5 * (inside + outside);
        (-((1 - m) * axis + m * ray).normalized().dot(n) >= cos_max ? inside : outside) = m;
      }
      ray = ((1 - inside) * axis + inside * ray).normalized();
    }
    Eigen::Vector3d ground;
    if (ground_.empty()) {
      ground = centre + (height / -ray.dot(n)) * ray;
    } else if (!IntersectGround(centre, ray, &ground)) {
      continue;
    }
    const Geodetic g = enu_.Reverse(ground);
    Eigen::Vector2d en;
    if (!map_.TryForward(LatLon{g.lat_deg, g.lon_deg}, &en)) continue;
    lo = lo.cwiseMin(en), hi = hi.cwiseMax(en);
  }
  const double span = (hi - lo).maxCoeff();
  if (!(span > 0) || span > options_.max_footprint_m) {
    patch.rejected = "footprint " + std::to_string(span) + " m exceeds max_footprint_m";
    return patch;
  }
  const Eigen::Vector2d p0 = grid_.PixelFromMap(Eigen::Vector2d(lo.x(), hi.y()));
  const Eigen::Vector2d p1 = grid_.PixelFromMap(Eigen::Vector2d(hi.x(), lo.y()));
  patch.offset_px = cv::Point(static_cast<int>(std::floor(p0.x())), static_cast<int>(std::floor(p0.y())));
  const cv::Size size(static_cast<int>(std::ceil(p1.x())) - patch.offset_px.x + 1,
                      static_cast<int>(std::ceil(p1.y())) - patch.offset_px.y + 1);

  // Source pyramid level: prefilter when the keyframe is much finer than the mosaic.
  patch.nadir_gsd_m = height / (0.5 * (camera_.fx() + camera_.fy()));
  int level = 0;
  cv::Mat source = image;
  while (patch.nadir_gsd_m * (1 << (level + 1)) <= grid_.gsd_m * 1.1 && source.cols > 64) {
    cv::pyrDown(source, source);
    ++level;
  }
  const float scale = 1.0f / static_cast<float>(1 << level);

  // Exact mapping on a lattice, bilinear in between.
  const int step = options_.lattice_px;
  const cv::Size lattice_size(size.width / step + 2, size.height / step + 2);
  cv::Mat lu(lattice_size, CV_32F), lv(lattice_size, CV_32F), lcos(lattice_size, CV_32F);
  // On relief: the weight factor (cos local / cos plane)^p per node.
  const bool relief = !ground_.empty();
  cv::Mat lfactor(lattice_size, CV_32F, cv::Scalar(1.0f)), lplane(lattice_size, CV_32F, cv::Scalar(0.0f));
  const Rigid3d cam_from_world = world_from_cam.Inverse();
  for (int j = 0; j < lattice_size.height; ++j) {
    for (int i = 0; i < lattice_size.width; ++i) {
      const Eigen::Vector3d ground = GroundAt(grid_.MapFromPixel(patch.offset_px.x + i * step,
                                                                 patch.offset_px.y + j * step));
      const Eigen::Vector2d src = camera_.Project(cam_from_world * ground);
      const bool ok = std::isfinite(src.x()) && std::isfinite(ground.x());
      lu.at<float>(j, i) = ok ? static_cast<float>(src.x()) : -1e6f;
      lv.at<float>(j, i) = ok ? static_cast<float>(src.y()) : -1e6f;
      const Eigen::Vector3d view = ok ? (ground - centre).normalized() : Eigen::Vector3d::Zero();
      if (!relief) {
        lcos.at<float>(j, i) = ok ? static_cast<float>(-view.dot(n)) : 0.0f;
        continue;
      }
      const double cos_plane = -view.dot(n);
      const double cos_local = ok ? std::max(0.0, -view.dot(ground_.NormalAt(ground.x(), ground.y()))) : 0.0;
      lcos.at<float>(j, i) = static_cast<float>(cos_local);
      lplane.at<float>(j, i) = ok ? static_cast<float>(cos_plane) : 0.0f;
      lfactor.at<float>(j, i) = cos_plane > 1e-6 ? static_cast<float>(std::pow(
          cos_local / cos_plane, options_.surface_incidence_power)) : 0.0f;
    }
  }
  cv::Mat lattice;
  std::vector<cv::Mat> channels{lu, lv, lcos};
  if (relief) channels.insert(channels.end(), {lfactor, lplane});
  cv::merge(channels, lattice);
  std::vector<cv::Mat> dense;  // source u, source v, cos(incidence)[, factor, cos plane]: one pass
  cv::split(UpsampleLattice(lattice, size, step), dense);
  const cv::Mat& map_u = dense[0];
  const cv::Mat& map_v = dense[1];
  patch.cos_incidence = dense[2];
  // At level 0 (scale 1, the usual case) the maps are used as they are: no two scaled copies.
  if (scale == 1.0f) {
    cv::remap(source, patch.bgr, map_u, map_v, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  } else {
    cv::remap(source, patch.bgr, map_u * scale, map_v * scale, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
              cv::Scalar::all(0));
  }
  patch.valid = cv::Mat(size, CV_8U);
  patch.centre_radius = cv::Mat(size, CV_32F);
  const double r_max = std::hypot(std::max(camera_.cx(), w - camera_.cx()), std::max(camera_.cy(), h - camera_.cy()));
  // Per pixel a plain sqrt of the sum of squares: std::hypot's care for overflow (these are
  // pixel distances) cost ~1 % of `orthofuse run`'s CPU.
  const double cx = camera_.cx(), cy = camera_.cy(), inv_r_max = 1.0 / r_max;
  for (int r = 0; r < size.height; ++r) {
    const float* u = map_u.ptr<float>(r);
    const float* v = map_v.ptr<float>(r);
    // The view-angle clip is against the plane's normal, also on relief.
    const float* c = (relief ? dense[4] : patch.cos_incidence).ptr<float>(r);
    uchar* ok = patch.valid.ptr<uchar>(r);
    float* rad = patch.centre_radius.ptr<float>(r);
    for (int x = 0; x < size.width; ++x) {
      ok[x] = u[x] >= 0 && v[x] >= 0 && u[x] <= w - 1 && v[x] <= h - 1 && c[x] >= cos_max ? 255 : 0;
      const double du = u[x] - cx, dv = v[x] - cy;
      rad[x] = static_cast<float>(std::sqrt(du * du + dv * dv) * inv_r_max);
    }
  }
  patch.bgr.setTo(cv::Scalar::all(0), patch.valid == 0);
  if (source_weight != nullptr && !source_weight->empty()) {
    cv::remap(*source_weight, patch.weight, map_u, map_v, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  } else {
    patch.weight = cv::Mat(size, CV_32F, cv::Scalar(1.0f));
  }
  if (relief) patch.weight = patch.weight.mul(dense[3]);  // local incidence, 0 on back faces
  patch.weight.setTo(0.0f, patch.valid == 0);
  return patch;
}

}  // namespace orthofuse
