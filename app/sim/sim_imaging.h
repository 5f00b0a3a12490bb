#pragma once

#include <opencv2/core.hpp>

#include "app/sim/sim_flight.h"
#include "app/sim/sim_scenario.h"
#include "app/sim/ground_view.h"

namespace orthofuse {

// Turns a true pose into the frame a real camera would have recorded: the anti-aliased view
// of the ground (GroundRenderer), motion blur (sub-frames over the exposure time), slow
// exposure changes, vignetting and sensor noise. Image(k) depends only on k and the
// scenario seed, so frames can be made in any order and on any thread (Image is const and
// thread-safe).
class FrameImager {
 public:
  FrameImager(const SimulatedFlight& flight, const GroundRenderer& renderer,
              const SimScenario& scenario);

  // The 8-bit BGR image of frame `frame.index` at `frame.t_v_ns`.
  cv::Mat Image(const TruthPose& frame) const;

 private:
  double ExposureGain(double t_s) const;

  const SimulatedFlight& flight_;
  const GroundRenderer& renderer_;
  SimCameraOptions options_;
  int64_t seed_;
  cv::Mat vignette_;  // CV_32F per-pixel gain, 1 at the centre
  double gain_phase_[3], gain_freq_[3];
};

}  // namespace orthofuse
