#pragma once

#include <Eigen/Core>

#include <vector>

namespace orthofuse {

// A lawnmower (boustrophedon) survey: `lanes` straight lanes of `lane_length_m`,
// `lane_spacing_m` apart, flown alternately out and back. The first lane starts at `start`
// (ENU metres, x east, y north) heading `heading_deg` (azimuth, degrees clockwise from north);
// later lanes lie to the right of the first lane's direction (side = +1) or to its left
// (side = -1). The one lawnmower of the project: the simulator's flights, the time-sync
// tests' trajectories and the survey benchmark's photo stations all come from it.
struct LawnmowerPattern {
  Eigen::Vector2d start = Eigen::Vector2d::Zero();
  double heading_deg = 0.0;
  double lane_length_m = 200.0;
  double lane_spacing_m = 60.0;
  int lanes = 2;
  int side = +1;
};

// The lane end points in flying order: 2 * lanes corners (lane k from corner 2k to 2k + 1).
std::vector<Eigen::Vector2d> LawnmowerCorners(const LawnmowerPattern& pattern);

// A planned ground track: straight legs joined by circular arcs, walked at constant speed.
// Positions are ENU metres (x east, y north) on the ground plane; heading is the azimuth
// of travel, degrees clockwise from north.
class GroundTrack {
 public:
  // Legs through `corners` (at least two), each inner corner rounded with `radius_m`
  // (shrunk where the legs are too short for it). A lawnmower with radius lane_spacing / 2
  // turns on a semicircle between lanes.
  GroundTrack(const std::vector<Eigen::Vector2d>& corners, double radius_m);

  double length_m() const { return length_m_; }
  // Position and heading at arc length s (clamped to [0, length]).
  Eigen::Vector2d PositionAt(double s_m, double* heading_deg = nullptr) const;
  // As PositionAt, but beyond the ends the track goes on straight along its first and last
  // legs (for trajectories sampled before take-off or after landing).
  Eigen::Vector2d ExtrapolatedAt(double s_m) const;
  // Moves the whole track by `offset_m`.
  void Shift(const Eigen::Vector2d& offset_m);

 private:
  struct Piece {
    bool arc;
    Eigen::Vector2d a, b;    // line: from a to b; arc: a = centre
    double radius, start_angle, sweep;  // arc only (radians, counter-clockwise positive)
    double length;
  };
  std::vector<Piece> pieces_;
  double length_m_ = 0;
};

}  // namespace orthofuse
