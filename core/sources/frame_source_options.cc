#include "core/sources/frame_source_options.h"

#include <cmath>

namespace orthofuse {

bool FrameSourceOptions::Check(std::string* reason) const {
  if (stride < 1) {
    *reason = "stride: must be >= 1, is " + std::to_string(stride);
    return false;
  }
  if (!(std::isfinite(start_s) && start_s >= 0.0)) {
    *reason = "start_s: must be a finite number of seconds >= 0, is " + std::to_string(start_s);
    return false;
  }
  if (!std::isfinite(end_s) || (end_s >= 0.0 && end_s <= start_s)) {
    *reason = "end_s: must be < 0 (to the end) or > start_s (" + std::to_string(start_s) +
              " s), is " + std::to_string(end_s);
    return false;
  }
  if (max_frames < 0) {
    *reason = "max_frames: must be >= 0 (0: no limit), is " + std::to_string(max_frames);
    return false;
  }
  return true;
}

void LoadFrameSourceOptions(const ConfigNode& section, FrameSourceOptions* options) {
  section.Get("stride", &options->stride);
  section.Get("start_s", &options->start_s);
  section.Get("end_s", &options->end_s);
  section.Get("max_frames", &options->max_frames);
  section.Get("reverse", &options->reverse);
  section.Validate(*options);
}

FrameSelector::Decision FrameSelector::Consider(TimestampNs t_v_ns) {
  if (options_.max_frames > 0 && yielded_ >= options_.max_frames) return Decision::kStop;
  if (!have_origin_) {
    have_origin_ = true;
    origin_ns_ = t_v_ns;
  }
  const TimestampNs since_ns = t_v_ns - origin_ns_;
  if (options_.end_s >= 0.0 && since_ns >= SecondsToNs(options_.end_s)) return Decision::kStop;
  if (since_ns < SecondsToNs(options_.start_s)) return Decision::kSkip;
  const bool take = in_window_ % options_.stride == 0;
  ++in_window_;
  return take ? Decision::kTake : Decision::kSkip;
}

}  // namespace orthofuse
