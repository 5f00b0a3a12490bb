#pragma once

#include <Eigen/Core>

#include <vector>

#include "app/sim/sim_scenario.h"
#include "core/geometry/flight_path.h"
#include "core/geometry/rigid3.h"
#include "core/base/time.h"

namespace orthofuse {

// One frame of the simulated flight: its time on the video clock and the true camera pose in
// the world ENU frame (z = height above the ENU origin: the ground there).
struct TruthPose {
  int64_t index = 0;
  TimestampNs t_v_ns = 0;
  Rigid3d world_from_cam;
};

// The whole flight as the scenario describes it: the ground track (lawnmower or waypoints,
// centred on the world origin for lawnmower), altitude changes, a nadir camera (tilted by
// camera_pitch_deg) whose image top points along track, plus smooth attitude jitter.
// Deterministic from scenario.seed. With flight.reverse the clock still runs forward but the
// motion runs backwards: PoseAt(start + t) = forward PoseAt(end − t), so frame k is forward
// frame N−1−k (and the GPS, which samples PoseAt, follows the reversed flight). Altitudes
// (z) are above the ENU origin, i.e. above the terrain at the world origin (the take-off
// point), as a drone flies a mission: over relief the height above the ground varies.
class SimulatedFlight {
 public:
  explicit SimulatedFlight(const SimScenario& scenario);

  // The true pose at any time on the video clock (clamped to the flight: before take-off and
  // after landing the drone hovers at the ends of the track).
  Rigid3d PoseAt(TimestampNs t_v_ns) const;
  // Every frame: t_v = video_start + k / fps, k = 0 .. frame_count − 1.
  std::vector<TruthPose> Frames() const;
  int64_t frame_count() const { return frame_count_; }
  TimestampNs start_ns() const { return start_ns_; }
  TimestampNs end_ns() const;
  // ENU bounding box of the camera positions: min (x, y) and max (x, y).
  void Bounds(Eigen::Vector2d* min_m, Eigen::Vector2d* max_m) const;
  // Largest altitude above ground reached, metres.
  double MaxAltitude() const;

 private:
  SimFlightOptions options_;
  GroundTrack track_;
  TimestampNs start_ns_;
  int64_t frame_count_;
  // Jitter: per axis, three sinusoids (frequency Hz, phase rad, amplitude rad).
  struct Wave { double freq, phase, amp; };
  std::vector<Wave> jitter_[3];
};

}  // namespace orthofuse
