#include "app/sim/sim_imaging.h"

#include <opencv2/imgproc.hpp>

#include <cmath>

#include "core/base/random.h"

namespace orthofuse {

FrameImager::FrameImager(const SimulatedFlight& flight, const GroundRenderer& renderer,
                         const SimScenario& scenario)
    : flight_(flight), renderer_(renderer), options_(scenario.camera), seed_(scenario.seed) {
  const Camera& cam = renderer.camera();
  cv::Mat v(cam.height(), cam.width(), CV_32F);
  const double cx = (cam.width() - 1) / 2.0, cy = (cam.height() - 1) / 2.0;
  const double r2_max = cx * cx + cy * cy;
  for (int r = 0; r < v.rows; ++r)
    for (int c = 0; c < v.cols; ++c) {
      const double r2 = ((c - cx) * (c - cx) + (r - cy) * (r - cy)) / r2_max;
      v.at<float>(r, c) = static_cast<float>(1.0 - options_.vignetting * r2 * r2);  // quartic fall-off
    }
  vignette_ = v;
  Rng rng(static_cast<uint64_t>(seed_), 31);
  for (int k = 0; k < 3; ++k) {
    gain_freq_[k] = rng.Uniform(0.01, 0.1);
    gain_phase_[k] = rng.Uniform(0, 2 * M_PI);
  }
}

double FrameImager::ExposureGain(double t_s) const {
  double g = 0;
  for (int k = 0; k < 3; ++k) g += std::sin(2 * M_PI * gain_freq_[k] * t_s + gain_phase_[k]);
  return 1.0 + options_.exposure_variation * g * std::sqrt(2.0 / 3.0);  // 1-sigma = variation
}

cv::Mat FrameImager::Image(const TruthPose& frame) const {
  const int samples = options_.exposure_time_s > 0 ? options_.blur_samples : 1;
  cv::Mat view;
  if (samples == 1) {
    view = renderer_.Render(frame.world_from_cam);
  } else {  // motion blur: the mean of sub-frames spread over the exposure time
    cv::Mat sum(renderer_.camera().height(), renderer_.camera().width(), CV_32FC3, cv::Scalar::all(0));
    for (int s = 0; s < samples; ++s) {
      const double offset = options_.exposure_time_s * ((s + 0.5) / samples - 0.5);
      cv::accumulate(renderer_.Render(flight_.PoseAt(frame.t_v_ns + SecondsToNs(offset))), sum);
    }
    sum.convertTo(view, CV_8UC3, 1.0 / samples);
  }
  // Exposure, vignetting and noise in one pass over the pixels (few large temporaries: on
  // this kind of machine page faults of fresh buffers cost more than the arithmetic).
  const float gain = static_cast<float>(ExposureGain(NsToSeconds(frame.t_v_ns - flight_.start_ns())));
  thread_local cv::Mat noise;
  noise.create(view.size(), CV_32FC3);
  if (options_.noise_sigma > 0) {
    cv::RNG rng(static_cast<uint64_t>(seed_) * 1000003ULL + static_cast<uint64_t>(frame.index));
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options_.noise_sigma);
  } else {
    noise.setTo(cv::Scalar::all(0));
  }
  for (int r = 0; r < view.rows; ++r) {
    cv::Vec3b* px = view.ptr<cv::Vec3b>(r);
    const float* vig = vignette_.ptr<float>(r);
    const cv::Vec3f* n = noise.ptr<cv::Vec3f>(r);
    for (int c = 0; c < view.cols; ++c) {
      const float g = gain * vig[c];
      for (int k = 0; k < 3; ++k) px[c][k] = cv::saturate_cast<uchar>(px[c][k] * g + n[c][k]);
    }
  }
  return view;
}

}  // namespace orthofuse
