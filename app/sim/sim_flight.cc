#include "app/sim/sim_flight.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

#include "core/base/random.h"
#include "core/geometry/flight_path.h"

namespace orthofuse {
namespace {

constexpr double kDeg = M_PI / 180.0;


// The lawnmower of the scenario: lanes enough for the flight (centred on the origin later).
std::vector<Eigen::Vector2d> ScenarioLawnmower(const SimFlightOptions& o) {
  const double per_lane = o.lane_length_m + M_PI * o.lane_spacing_m / 2.0;
  LawnmowerPattern pattern;
  pattern.heading_deg = o.track_heading_deg;
  pattern.lane_length_m = o.lane_length_m;
  pattern.lane_spacing_m = o.lane_spacing_m;
  pattern.lanes = static_cast<int>(std::ceil(o.speed_mps * o.duration_s / per_lane)) + 1;
  return LawnmowerCorners(pattern);
}

}  // namespace

SimulatedFlight::SimulatedFlight(const SimScenario& scenario)
    : options_(scenario.flight),
      track_([&] {
        if (options_.pattern == "lawnmower") return GroundTrack(ScenarioLawnmower(options_), options_.lane_spacing_m / 2);
        std::vector<Eigen::Vector2d> corners;
        for (size_t i = 0; i + 1 < options_.waypoints.size(); i += 2)
          corners.emplace_back(options_.waypoints[i], options_.waypoints[i + 1]);
        return GroundTrack(corners, options_.turn_radius_m);
      }()),
      start_ns_(SecondsToNs(options_.video_start_s)) {
  double duration = options_.duration_s;
  if (options_.speed_mps * duration > track_.length_m()) {
    duration = track_.length_m() / options_.speed_mps;
    LOG(WARNING) << "the waypoints are " << track_.length_m() << " m long: the flight ends after "
                 << duration << " s instead of " << options_.duration_s << " s";
  }
  frame_count_ = std::max<int64_t>(1, static_cast<int64_t>(std::floor(duration * options_.fps)));
  if (options_.pattern == "lawnmower") {  // centre the flown part on the world origin
    Eigen::Vector2d lo, hi;
    Bounds(&lo, &hi);
    track_.Shift(-(lo + hi) / 2);
  }
  Rng rng(static_cast<uint64_t>(scenario.seed), 11);
  const double amp = options_.jitter_deg * kDeg * std::sqrt(2.0 / 3.0);  // 3 waves → 1-sigma
  for (auto& axis : jitter_) {
    for (int k = 0; k < 3; ++k) axis.push_back({rng.Uniform(0.05, 0.6), rng.Uniform(0, 2 * M_PI), amp});
  }
}

TimestampNs SimulatedFlight::end_ns() const {
  return start_ns_ + SecondsToNs((frame_count_ - 1) / options_.fps);
}

Rigid3d SimulatedFlight::PoseAt(TimestampNs t_v_ns) const {
  const double span = NsToSeconds(end_ns() - start_ns_);
  double tau = std::clamp(NsToSeconds(t_v_ns - start_ns_), 0.0, span);
  // Reversed playback: the clock runs forward, the flight backwards (jitter included), so
  // time t shows the forward flight at span − t.
  if (options_.reverse) tau = span - tau;
  double heading_deg = 0;
  const Eigen::Vector2d xy = track_.PositionAt(options_.speed_mps * tau, &heading_deg);
  const double alt = options_.altitude_m +
                     options_.altitude_amplitude_m * std::sin(2 * M_PI * tau / options_.altitude_period_s);
  const double h = heading_deg * kDeg, pitch = options_.camera_pitch_deg * kDeg;
  const Eigen::Vector3d forward(std::sin(h), std::cos(h), 0), right(std::cos(h), -std::sin(h), 0);
  const Eigen::Vector3d z = std::cos(pitch) * Eigen::Vector3d(0, 0, -1) + std::sin(pitch) * forward;
  Eigen::Matrix3d world_from_nominal;
  world_from_nominal.col(0) = right;
  world_from_nominal.col(1) = z.cross(right);
  world_from_nominal.col(2) = z;
  double angles[3] = {0, 0, 0};
  for (int a = 0; a < 3; ++a)
    for (const Wave& w : jitter_[a]) angles[a] += w.amp * std::sin(2 * M_PI * w.freq * tau + w.phase);
  const Eigen::Quaterniond jitter = Eigen::AngleAxisd(angles[0], Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(angles[1], Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(angles[2], Eigen::Vector3d::UnitZ());
  return Rigid3d((Eigen::Quaterniond(world_from_nominal) * jitter).normalized(),
                 Eigen::Vector3d(xy.x(), xy.y(), alt));
}

std::vector<TruthPose> SimulatedFlight::Frames() const {
  std::vector<TruthPose> frames;
  frames.reserve(static_cast<size_t>(frame_count_));
  for (int64_t k = 0; k < frame_count_; ++k) {
    const TimestampNs t = start_ns_ + SecondsToNs(k / options_.fps);
    frames.push_back({k, t, PoseAt(t)});
  }
  return frames;
}

void SimulatedFlight::Bounds(Eigen::Vector2d* min_m, Eigen::Vector2d* max_m) const {
  *min_m = Eigen::Vector2d(1e18, 1e18);
  *max_m = -*min_m;
  const int steps = 400;
  for (int i = 0; i <= steps; ++i) {
    const TimestampNs t = start_ns_ + (end_ns() - start_ns_) * i / steps;
    const Eigen::Vector3d p = PoseAt(t).translation;
    *min_m = min_m->cwiseMin(p.head<2>());
    *max_m = max_m->cwiseMax(p.head<2>());
  }
}

double SimulatedFlight::MaxAltitude() const {
  return options_.altitude_m + options_.altitude_amplitude_m;
}

}  // namespace orthofuse
