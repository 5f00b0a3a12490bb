#include "core/geometry/camera.h"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

namespace orthofuse {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

std::string Num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

}  // namespace

const char* ToString(CameraModel model) {
  switch (model) {
    case CameraModel::kPinhole:
      return "pinhole";
    case CameraModel::kBrownConrady:
      return "brown_conrady";
    case CameraModel::kFisheye:
      return "fisheye";
  }
  return "?";
}

bool CameraModelFromString(const std::string& name, CameraModel* model) {
  for (CameraModel m : {CameraModel::kPinhole, CameraModel::kBrownConrady, CameraModel::kFisheye}) {
    if (name == ToString(m)) {
      *model = m;
      return true;
    }
  }
  return false;
}

int NumDistortionParams(CameraModel model) {
  switch (model) {
    case CameraModel::kPinhole:
      return 0;
    case CameraModel::kBrownConrady:
      return 5;
    case CameraModel::kFisheye:
      return 4;
  }
  return 0;
}

Camera::Camera(CameraModel model, int width, int height, double fx, double fy, double cx, double cy,
               std::vector<double> distortion)
    : model_(model),
      width_(width),
      height_(height),
      fx_(fx),
      fy_(fy),
      cx_(cx),
      cy_(cy),
      distortion_(std::move(distortion)) {}

Camera Camera::Pinhole(int width, int height, double fx, double fy, double cx, double cy) {
  return Camera(CameraModel::kPinhole, width, height, fx, fy, cx, cy);
}

Camera Camera::BrownConrady(int width, int height, double fx, double fy, double cx, double cy,
                            const std::vector<double>& k) {
  return Camera(CameraModel::kBrownConrady, width, height, fx, fy, cx, cy, k);
}

Camera Camera::Fisheye(int width, int height, double fx, double fy, double cx, double cy,
                       const std::vector<double>& k) {
  return Camera(CameraModel::kFisheye, width, height, fx, fy, cx, cy, k);
}

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d k;
  k << fx_, 0.0, cx_, 0.0, fy_, cy_, 0.0, 0.0, 1.0;
  return k;
}

cv::Mat Camera::CvK() const {
  return (cv::Mat_<double>(3, 3) << fx_, 0.0, cx_, 0.0, fy_, cy_, 0.0, 0.0, 1.0);
}

cv::Mat Camera::CvDistortion() const {
  if (distortion_.empty()) return cv::Mat();
  cv::Mat d(1, static_cast<int>(distortion_.size()), CV_64F);
  for (size_t i = 0; i < distortion_.size(); ++i)
    d.at<double>(0, static_cast<int>(i)) = distortion_[i];
  return d;
}

Eigen::Vector2d Camera::DistortNormalized(const Eigen::Vector2d& xu,
                                          Eigen::Matrix2d* jacobian) const {
  if (model_ != CameraModel::kBrownConrady || distortion_.size() != 5) {
    if (jacobian != nullptr) jacobian->setIdentity();
    return xu;
  }
  const double k1 = distortion_[0], k2 = distortion_[1], p1 = distortion_[2], p2 = distortion_[3],
               k3 = distortion_[4];
  const double x = xu.x(), y = xu.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
  const Eigen::Vector2d xd(x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                           y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y);
  if (jacobian != nullptr) {
    const double dradial = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r2 * r2;  // d radial / d r2
    const double off = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    *jacobian << radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x, off, off,
        radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x;
  }
  return xd;
}

Eigen::Vector2d Camera::UndistortNormalized(const Eigen::Vector2d& xd) const {
  if (model_ != CameraModel::kBrownConrady) return xd;
  // Damped Newton on D(xu) = xd, starting at xd; converges quadratically wherever the lens
  // is invertible (Check() verifies that over the image).
  Eigen::Vector2d xu = xd;
  Eigen::Matrix2d jac;
  Eigen::Vector2d f = DistortNormalized(xu, &jac) - xd;
  for (int iter = 0; iter < 50 && f.norm() > 1e-16 * (1.0 + xd.norm()); ++iter) {
    const Eigen::Vector2d step = jac.partialPivLu().solve(f);
    if (!step.allFinite()) break;
    double alpha = 1.0;
    Eigen::Vector2d candidate = xu - step;
    Eigen::Matrix2d cand_jac;
    Eigen::Vector2d cand_f = DistortNormalized(candidate, &cand_jac) - xd;
    while (cand_f.norm() > f.norm() && alpha > 1e-4) {  // backtrack when Newton overshoots
      alpha *= 0.5;
      candidate = xu - alpha * step;
      cand_f = DistortNormalized(candidate, &cand_jac) - xd;
    }
    if (cand_f.norm() >= f.norm()) break;  // no further progress at double precision
    xu = candidate;
    f = cand_f;
    jac = cand_jac;
  }
  return xu;
}

double Camera::FisheyeThetaD(double theta, double* derivative) const {
  const double t2 = theta * theta;
  const double k1 = distortion_[0], k2 = distortion_[1], k3 = distortion_[2], k4 = distortion_[3];
  if (derivative != nullptr) {
    *derivative = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
  }
  return theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
}

double Camera::FisheyeTheta(double theta_d) const {
  double theta = std::min(theta_d, kPi);
  for (int iter = 0; iter < 50; ++iter) {
    double deriv = 0.0;
    const double f = FisheyeThetaD(theta, &deriv) - theta_d;
    if (!(std::abs(deriv) > 1e-12)) break;
    const double next = std::clamp(theta - f / deriv, 0.0, kPi);
    const double step = std::abs(next - theta);
    theta = next;
    if (step < 1e-16 * (1.0 + theta)) break;
  }
  return theta;
}

Eigen::Vector2d Camera::Project(const Eigen::Vector3d& p_in_cam) const {
  const double x = p_in_cam.x(), y = p_in_cam.y(), z = p_in_cam.z();
  Eigen::Vector2d xd;
  if (model_ == CameraModel::kFisheye && distortion_.size() == 4) {
    const double r = std::hypot(x, y);
    if (!(r > 0.0)) {
      if (!(z > 0.0)) return Eigen::Vector2d(kNaN, kNaN);  // on the axis behind: no direction
      return Eigen::Vector2d(cx_, cy_);
    }
    const double theta_d = FisheyeThetaD(std::atan2(r, z), nullptr);
    xd = Eigen::Vector2d(x, y) * (theta_d / r);
  } else {
    if (!(z > 0.0)) return Eigen::Vector2d(kNaN, kNaN);
    xd = DistortNormalized(Eigen::Vector2d(x / z, y / z), nullptr);
  }
  return Eigen::Vector2d(fx_ * xd.x() + cx_, fy_ * xd.y() + cy_);
}

Eigen::Vector3d Camera::Unproject(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d xd((px.x() - cx_) / fx_, (px.y() - cy_) / fy_);
  if (model_ == CameraModel::kFisheye && distortion_.size() == 4) {
    const double theta_d = xd.norm();
    if (theta_d < 1e-12) return Eigen::Vector3d(xd.x(), xd.y(), 1.0).normalized();
    const double theta = FisheyeTheta(theta_d);
    const Eigen::Vector2d dir = std::sin(theta) * xd / theta_d;
    return Eigen::Vector3d(dir.x(), dir.y(), std::cos(theta));
  }
  const Eigen::Vector2d xu = UndistortNormalized(xd);
  return Eigen::Vector3d(xu.x(), xu.y(), 1.0).normalized();
}

Eigen::Vector2d Camera::UndistortPixel(const Eigen::Vector2d& px) const {
  Eigen::Vector2d xu;
  if (model_ == CameraModel::kFisheye) {
    const Eigen::Vector3d ray = Unproject(px);
    if (!(ray.z() > 1e-12)) return Eigen::Vector2d(kNaN, kNaN);
    xu = ray.head<2>() / ray.z();
  } else {
    xu = UndistortNormalized(Eigen::Vector2d((px.x() - cx_) / fx_, (px.y() - cy_) / fy_));
  }
  return Eigen::Vector2d(fx_ * xu.x() + cx_, fy_ * xu.y() + cy_);
}

Camera Camera::Scaled(int new_width, int new_height) const {
  const double sx = static_cast<double>(new_width) / width_;
  const double sy = static_cast<double>(new_height) / height_;
  Camera out = *this;
  out.width_ = new_width;
  out.height_ = new_height;
  out.fx_ = fx_ * sx;
  out.fy_ = fy_ * sy;
  out.cx_ = (cx_ + 0.5) * sx - 0.5;
  out.cy_ = (cy_ + 0.5) * sy - 0.5;
  return out;
}

Camera Camera::Cropped(int x0, int y0, int new_width, int new_height) const {
  Camera out = *this;
  out.width_ = new_width;
  out.height_ = new_height;
  out.cx_ = cx_ - x0;
  out.cy_ = cy_ - y0;
  return out;
}

Camera Camera::PinholeEquivalent() const {
  Camera out = Pinhole(width_, height_, fx_, fy_, cx_, cy_);
  out.name_ = name_;
  out.notes_ = notes_;
  return out;
}

void Camera::UndistortMaps(cv::Mat* map1, cv::Mat* map2) const {
  map1->create(height_, width_, CV_32FC1);
  map2->create(height_, width_, CV_32FC1);
  for (int v = 0; v < height_; ++v) {
    float* mx = map1->ptr<float>(v);
    float* my = map2->ptr<float>(v);
    const double yn = (v - cy_) / fy_;
    for (int u = 0; u < width_; ++u) {
      const Eigen::Vector2d src = Project(Eigen::Vector3d((u - cx_) / fx_, yn, 1.0));
      mx[u] = static_cast<float>(src.x());
      my[u] = static_cast<float>(src.y());
    }
  }
}

bool Camera::Check(std::string* reason) const {
  const auto fail = [reason](const std::string& message) {
    if (reason != nullptr) *reason = message;
    return false;
  };
  if (width_ <= 0) return fail("width: must be > 0 pixels, is " + std::to_string(width_));
  if (height_ <= 0) return fail("height: must be > 0 pixels, is " + std::to_string(height_));
  if (!(fx_ > 0.0) || !std::isfinite(fx_)) return fail("fx: must be > 0 pixels, is " + Num(fx_));
  if (!(fy_ > 0.0) || !std::isfinite(fy_)) return fail("fy: must be > 0 pixels, is " + Num(fy_));
  if (!(cx_ >= -0.5 && cx_ <= width_ - 0.5)) {
    return fail("cx: must be inside the image [-0.5, " + Num(width_ - 0.5) + "], is " + Num(cx_));
  }
  if (!(cy_ >= -0.5 && cy_ <= height_ - 0.5)) {
    return fail("cy: must be inside the image [-0.5, " + Num(height_ - 0.5) + "], is " + Num(cy_));
  }
  const int n = NumDistortionParams(model_);
  if (static_cast<int>(distortion_.size()) != n) {
    return fail(std::string("distortion: model ") + ToString(model_) + " takes " +
                std::to_string(n) + " coefficients, got " + std::to_string(distortion_.size()));
  }
  for (double d : distortion_) {
    if (!std::isfinite(d)) return fail("distortion: coefficients must be finite");
  }
  return CheckInvertible(reason);
}

bool Camera::CheckInvertible(std::string* reason) const {
  if (model_ == CameraModel::kPinhole) return true;
  // Largest distorted radius in the image (normalised units): at one of the corners.
  double rd_max = 0.0;
  for (double u : {-0.5, width_ - 0.5}) {
    for (double v : {-0.5, height_ - 0.5}) {
      rd_max = std::max(rd_max, std::hypot((u - cx_) / fx_, (v - cy_) / fy_));
    }
  }
  // Walk the radial profile outwards until it covers the corners; it must rise all the way.
  const bool fisheye = model_ == CameraModel::kFisheye;
  const double limit = fisheye ? kPi : 100.0;  // fisheye: theta (rad); else r = tan(89.4 deg)
  const double step = std::min(rd_max, limit) / 4000.0;
  bool covered = false;
  for (double r = 0.0; r <= limit && !covered; r += step) {
    double value, deriv;
    if (fisheye) {
      value = FisheyeThetaD(r, &deriv);
    } else {
      const double k1 = distortion_[0], k2 = distortion_[1], k3 = distortion_[4];
      const double r2 = r * r;
      value = r * (1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2);
      deriv = 1.0 + 3.0 * k1 * r2 + 5.0 * k2 * r2 * r2 + 7.0 * k3 * r2 * r2 * r2;
    }
    if (!(deriv > 0.0)) {
      if (reason != nullptr) {
        *reason = "distortion: not invertible inside the image: the radial profile folds back at " +
                  std::string(fisheye ? "theta = " : "r = ") + Num(r) +
                  " before reaching the image corners (distorted radius " + Num(rd_max) + ")";
      }
      return false;
    }
    covered = value >= rd_max;
  }
  if (!covered) {
    if (reason != nullptr) {
      *reason = "distortion: the image corners (distorted radius " + Num(rd_max) +
                ") lie beyond the lens model's field of view";
    }
    return false;
  }
  // The tangential terms are not in the profile above: confirm round trips at the corners
  // and edge midpoints directly.
  for (double u : {-0.5, 0.5 * (width_ - 1), width_ - 0.5}) {
    for (double v : {-0.5, 0.5 * (height_ - 1), height_ - 0.5}) {
      const Eigen::Vector2d px(u, v);
      const double err = (Project(Unproject(px)) - px).norm();
      if (!(err < 1e-6)) {
        if (reason != nullptr) {
          *reason = "distortion: cannot be inverted at pixel (" + Num(u) + ", " + Num(v) +
                    "): round trip error " + Num(err) + " px";
        }
        return false;
      }
    }
  }
  return true;
}

}  // namespace orthofuse
