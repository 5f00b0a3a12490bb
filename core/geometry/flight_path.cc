#include "core/geometry/flight_path.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

namespace orthofuse {
namespace {

constexpr double kDeg = M_PI / 180.0;

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

}  // namespace

std::vector<Eigen::Vector2d> LawnmowerCorners(const LawnmowerPattern& p) {
  CHECK_GE(p.lanes, 1);
  CHECK(p.side == 1 || p.side == -1);
  const double h = p.heading_deg * kDeg;
  const Eigen::Vector2d along(std::sin(h), std::cos(h));
  const Eigen::Vector2d across = p.side * Eigen::Vector2d(std::cos(h), -std::sin(h));
  std::vector<Eigen::Vector2d> corners;
  for (int k = 0; k < p.lanes; ++k) {
    const Eigen::Vector2d a = p.start + k * p.lane_spacing_m * across, b = a + p.lane_length_m * along;
    corners.push_back(k % 2 == 0 ? a : b);
    corners.push_back(k % 2 == 0 ? b : a);
  }
  return corners;
}

GroundTrack::GroundTrack(const std::vector<Eigen::Vector2d>& corners, double radius_m) {
  CHECK_GE(corners.size(), 2u);
  Eigen::Vector2d from = corners.front();
  auto add_line = [&](const Eigen::Vector2d& to) {
    const double len = (to - from).norm();
    if (len > 1e-9) pieces_.push_back({false, from, to, 0, 0, 0, len});
    from = to;
  };
  for (size_t i = 1; i + 1 < corners.size(); ++i) {
    const Eigen::Vector2d in = corners[i] - corners[i - 1], out = corners[i + 1] - corners[i];
    if (in.norm() < 1e-9 || out.norm() < 1e-9) continue;
    const Eigen::Vector2d u = in.normalized(), w = out.normalized();
    const double turn = std::acos(std::clamp(u.dot(w), -1.0, 1.0));
    if (turn < 1e-6) continue;
    // Tangent length r·tan(turn/2), at most half of either leg.
    const double d = std::min({radius_m * std::tan(turn / 2), in.norm() / 2, out.norm() / 2});
    const double r = d / std::tan(turn / 2);
    const bool left = Cross(u, w) > 0;
    const Eigen::Vector2d normal = left ? Eigen::Vector2d(-u.y(), u.x()) : Eigen::Vector2d(u.y(), -u.x());
    const Eigen::Vector2d t1 = corners[i] - u * d, centre = t1 + normal * r;
    add_line(t1);
    const Eigen::Vector2d rel = t1 - centre;
    pieces_.push_back({true, centre, Eigen::Vector2d::Zero(), r, std::atan2(rel.y(), rel.x()), left ? turn : -turn, r * turn});
    from = corners[i] + w * d;
  }
  add_line(corners.back());
  for (const Piece& p : pieces_) length_m_ += p.length;
}

Eigen::Vector2d GroundTrack::PositionAt(double s_m, double* heading_deg) const {
  s_m = std::clamp(s_m, 0.0, length_m_);
  for (size_t i = 0; i < pieces_.size(); ++i) {
    const Piece& p = pieces_[i];
    if (s_m > p.length && i + 1 < pieces_.size()) {
      s_m -= p.length;
      continue;
    }
    const double f = p.length > 0 ? std::min(1.0, s_m / p.length) : 0.0;
    Eigen::Vector2d pos, dir;
    if (!p.arc) {
      pos = p.a + f * (p.b - p.a);
      dir = p.b - p.a;
    } else {
      const double angle = p.start_angle + f * p.sweep;
      pos = p.a + p.radius * Eigen::Vector2d(std::cos(angle), std::sin(angle));
      dir = (p.sweep > 0 ? 1.0 : -1.0) * Eigen::Vector2d(-std::sin(angle), std::cos(angle));
    }
    if (heading_deg) *heading_deg = std::atan2(dir.x(), dir.y()) / kDeg;
    return pos;
  }
  if (heading_deg) *heading_deg = 0;
  return Eigen::Vector2d::Zero();
}

void GroundTrack::Shift(const Eigen::Vector2d& offset_m) {
  for (Piece& p : pieces_) {
    p.a += offset_m;
    if (!p.arc) p.b += offset_m;
  }
}

Eigen::Vector2d GroundTrack::ExtrapolatedAt(double s_m) const {
  if (pieces_.empty()) return Eigen::Vector2d::Zero();
  if (s_m >= 0 && s_m <= length_m_) return PositionAt(s_m);
  const bool before = s_m < 0;
  double heading = 0;
  const Eigen::Vector2d end = PositionAt(before ? 0.0 : length_m_, &heading);
  const Eigen::Vector2d dir(std::sin(heading * kDeg), std::cos(heading * kDeg));
  return end + (before ? s_m : s_m - length_m_) * dir;
}

}  // namespace orthofuse
