#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "app/sim/ground_view.h"
#include "app/sim/height_field.h"
#include "app/sim/sim_flight.h"
#include "app/sim/sim_gps.h"
#include "app/sim/sim_imaging.h"
#include "app/sim/sim_scenario.h"
#include "core/base/config.h"
#include "core/geometry/camera.h"
#include "core/geometry/geodesy.h"
#include "core/sources/frame_source.h"

namespace orthofuse {

// A simulated flight in memory: the world (texture, relief), the camera, the frames (rendered
// on demand) and the GPS log. `orthofuse simulate` writes it as a flight folder; tests and
// the live stream take frames and fixes from it directly.
//
//   SimulatedWorld world(LoadScenario("", {"flight.duration_s=30"}));
//   for (size_t i = 0; i < world.frames().size(); ++i) pipeline.PushFrame(world.FrameAt(i));
//
// Image() is const and thread-safe (frames may be rendered in parallel). Not movable: the
// imager and renderer refer to the members beside them.
class SimulatedWorld {
 public:
  // Throws InputError when the scenario is inconsistent (e.g. the drone would hit a hill).
  explicit SimulatedWorld(SimScenario scenario);
  SimulatedWorld(const SimulatedWorld&) = delete;
  SimulatedWorld& operator=(const SimulatedWorld&) = delete;

  const SimScenario& scenario() const { return scenario_; }
  const Camera& camera() const { return camera_; }
  const SimulatedFlight& flight() const { return flight_; }
  const std::vector<TruthPose>& frames() const { return frames_; }
  // The 8-bit BGR image of frames()[i].
  cv::Mat Image(size_t i) const { return imager_.Image(frames_[i]); }
  // frames()[i] as a frame source would give it (index, video time, image, name).
  Frame FrameAt(size_t i) const;
  const SimulatedGps& gps() const { return gps_; }
  const LocalEnu& enu() const { return enu_; }
  const GroundTexture& texture() const { return texture_; }
  const HeightField& relief() const { return relief_; }
  // ENU bounds of the flight (camera positions) and the farthest ground a frame can see.
  const Eigen::Vector2d& lo() const { return lo_; }
  const Eigen::Vector2d& hi() const { return hi_; }
  double footprint_radius_m() const { return footprint_m_; }

 private:
  SimScenario scenario_;
  Camera camera_;
  SimulatedFlight flight_;
  std::vector<TruthPose> frames_;
  Eigen::Vector2d lo_, hi_;
  double footprint_m_ = 0;
  HeightField relief_;
  GroundTexture texture_;
  GroundRenderer renderer_;
  FrameImager imager_;
  LocalEnu enu_;
  SimulatedGps gps_;
};

// The scenario: `scenario_file` ("" = the defaults) with every "key=value" of `sets` applied
// on top (e.g. "flight.altitude_m=120"). Throws InputError naming the file or the --set.
SimScenario LoadScenario(const std::string& scenario_file, const std::vector<std::string>& sets);

}  // namespace orthofuse
