#include "app/sim/ground_view.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace orthofuse {

Eigen::Matrix3d GroundTexture::EnuFromPixel() const {
  const double h = heading_deg * M_PI / 180.0;
  // Texture right (+col) and up (−row) directions in ENU.
  const Eigen::Vector2d right(std::cos(h), -std::sin(h));
  const Eigen::Vector2d up(std::sin(h), std::cos(h));
  const double c0 = (image.cols - 1) / 2.0, r0 = (image.rows - 1) / 2.0;
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  m.block<2, 1>(0, 0) = right * gsd_m;
  m.block<2, 1>(0, 1) = -up * gsd_m;
  m.block<2, 1>(0, 2) = -(right * c0 - up * r0) * gsd_m;
  return m;
}

GroundRenderer::GroundRenderer(const GroundTexture& texture, const Camera& camera,
                               const HeightField& relief)
    : texture_(texture), camera_(camera), relief_(relief) {
  pyramid_.push_back(texture.image);
  while (std::min(pyramid_.back().cols, pyramid_.back().rows) > 8) {
    cv::Mat next;
    cv::pyrDown(pyramid_.back(), next);
    pyramid_.push_back(next);
  }
  rays_.resize(static_cast<size_t>(camera.width()) * camera.height());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int r = 0; r < camera.height(); ++r) {
    for (int c = 0; c < camera.width(); ++c) {
      const Eigen::Vector3d ray = camera.Unproject(Eigen::Vector2d(c, r));
      rays_[static_cast<size_t>(r) * camera.width() + c] =
          ray.z() > 1e-6 ? Eigen::Vector3f((ray / ray.z()).cast<float>())
                         : Eigen::Vector3f(nan, nan, nan);
    }
  }
}

namespace {

// Bilinear sample of an 8-bit BGR image at (u, v) (pixel centres at integers), clamped to the
// border; adds weight × colour to acc.
inline void AddBilinear(const cv::Mat& img, float u, float v, float weight, float* acc) {
  u = std::clamp(u, 0.0f, static_cast<float>(img.cols - 1));
  v = std::clamp(v, 0.0f, static_cast<float>(img.rows - 1));
  const int u0 = std::min(static_cast<int>(u), img.cols - 2 < 0 ? 0 : img.cols - 2);
  const int v0 = std::min(static_cast<int>(v), img.rows - 2 < 0 ? 0 : img.rows - 2);
  const float fu = u - u0, fv = v - v0;
  const uchar* p0 = img.ptr<uchar>(v0) + 3 * u0;
  const uchar* p1 = img.ptr<uchar>(std::min(v0 + 1, img.rows - 1)) + 3 * u0;
  const int du = u0 + 1 < img.cols ? 3 : 0;
  const float w00 = (1 - fu) * (1 - fv), w01 = fu * (1 - fv), w10 = (1 - fu) * fv, w11 = fu * fv;
  for (int k = 0; k < 3; ++k) {
    acc[k] += weight * (w00 * p0[k] + w01 * p0[k + du] + w10 * p1[k] + w11 * p1[k + du]);
  }
}

}  // namespace

cv::Vec3b GroundRenderer::Sample(const Eigen::Vector3d& px, double footprint_m) const {
  const double top = static_cast<double>(pyramid_.size() - 1);
  const double lod = std::clamp(std::log2(footprint_m / texture_.gsd_m), 0.0, top);
  // Trilinear: bilinear in the two nearest levels, blended by the fractional level.
  const int level = std::min(static_cast<int>(lod), static_cast<int>(top));
  const float frac = static_cast<float>(lod - level);
  float acc[3] = {0, 0, 0};
  for (int l = level; l <= std::min(level + 1, static_cast<int>(top)); ++l) {
    // cv::pyrDown centres level-l pixel i on level-0 pixel 2^l·i: u_l = u / 2^l.
    const float s = 1.0f / static_cast<float>(1 << l);
    const float weight = l == level ? 1.0f - frac : frac;
    if (weight > 0) AddBilinear(pyramid_[l], static_cast<float>(px.x()) * s,
                                static_cast<float>(px.y()) * s, weight, acc);
  }
  return cv::Vec3b(cv::saturate_cast<uchar>(acc[0]), cv::saturate_cast<uchar>(acc[1]),
                   cv::saturate_cast<uchar>(acc[2]));
}

cv::Mat GroundRenderer::Render(const Rigid3d& world_from_cam, cv::Mat* valid) const {
  const int w = camera_.width(), h = camera_.height();
  const Eigen::Matrix3d pixel_from_enu = texture_.EnuFromPixel().inverse();
  const Eigen::Matrix3f rotation = world_from_cam.rotation.toRotationMatrix().cast<float>();
  const Eigen::Vector3d centre = world_from_cam.translation;
  const double f = 0.5 * (camera_.fx() + camera_.fy());
  const double u_max = texture_.image.cols - 0.5, v_max = texture_.image.rows - 0.5;
  const bool flat = relief_.empty();

  cv::Mat result(h, w, CV_8UC3, cv::Scalar::all(0));
  cv::Mat seen(h, w, CV_8U, cv::Scalar(0));
  for (int r = 0; r < h; ++r) {
    cv::Vec3b* out = result.ptr<cv::Vec3b>(r);
    uchar* seen_row = seen.ptr<uchar>(r);
    for (int c = 0; c < w; ++c) {
      const Eigen::Vector3f& ray = rays_[static_cast<size_t>(r) * w + c];
      if (!std::isfinite(ray.x())) continue;
      const Eigen::Vector3d d = (rotation * ray).cast<double>();
      double lambda = 0;
      Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
      if (flat) {
        if (d.z() >= -1e-6 || centre.z() <= 0) continue;  // ray does not descend to the ground
        lambda = -centre.z() / d.z();
      } else {
        if (!relief_.Intersect(centre, d, &lambda)) continue;
        const Eigen::Vector2d g = relief_.GradientAt(centre.x() + lambda * d.x(), centre.y() + lambda * d.y());
        normal = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
      }
      const Eigen::Vector3d ground = centre + lambda * d;
      const Eigen::Vector3d px = pixel_from_enu * Eigen::Vector3d(ground.x(), ground.y(), 1.0);
      if (px.x() < -0.5 || px.y() < -0.5 || px.x() > u_max || px.y() > v_max) continue;
      // Footprint of one pixel on the ground: range / f, stretched by 1/cos(incidence) along
      // one axis; the geometric mean of the two axes picks the mip level. With relief the
      // texture is draped: its metres are horizontal ones, so a slope stretches it by
      // 1/normal_z, which cancels the slope's part of the incidence: cos_inc / normal_z.
      const double range = lambda * d.norm();
      const double cos_inc = std::max(0.05, -d.dot(normal) / d.norm() / normal.z());
      out[c] = Sample(px, range / (f * std::sqrt(cos_inc)));
      seen_row[c] = 255;
    }
  }
  if (valid) *valid = seen;
  return result;
}

}  // namespace orthofuse
