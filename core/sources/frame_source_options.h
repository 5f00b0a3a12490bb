#pragma once

#include <cstdint>
#include <string>

#include "core/base/config.h"
#include "core/base/time.h"

namespace orthofuse {

// Which frames of a source a FrameSource yields. Applied before decoding, in this order: the
// time window, then the stride within the window, then the frame limit. Times are on the
// video clock, in seconds after the source's first frame (so the same values work for a video
// whose clock starts at 0 and for a dataset stamped in Unix time).
//
//   frame_source:
//     stride: 2        # every 2nd frame
//     start_s: 10.0    # from 10 s after the first frame
//     end_s: 70.0      # up to (not including) 70 s after it
//     max_frames: 500
struct FrameSourceOptions {
  int64_t stride = 1;      // take every n-th frame of the window; >= 1
  double start_s = 0.0;    // window start, s after the first frame, inclusive; >= 0
  double end_s = -1.0;     // window end, s after the first frame, exclusive; < 0: to the end
  int64_t max_frames = 0;  // yield at most this many frames; 0: no limit; >= 0
  // Play the frames backwards on a forward-running clock (t' = first + last - t), as in the
  // TUM monoVO protocol's reversed runs. Frame lists only (frame folders, photo folders, NPU
  // datasets); a video cannot be decoded backwards lazily and is refused. The window and
  // stride apply to the reversed sequence.
  bool reverse = false;

  // False with "<field>: <why>" in *reason when a field is out of range.
  bool Check(std::string* reason) const;
};

// Fills *options from the `frame_source` section (keys named as the fields); absent keys
// keep their value. Throws InputError naming file, line and key on a bad type or range.
void LoadFrameSourceOptions(const ConfigNode& section, FrameSourceOptions* options);

// Applies FrameSourceOptions to a stream of frames, before they are decoded: each source
// calls Consider() with every frame of the source in order (including frames it will fail
// to decode, so the stride does not shift), and Yielded() for each frame it hands out.
// Not thread-safe (one per FrameSource).
class FrameSelector {
 public:
  enum class Decision { kTake, kSkip, kStop };

  explicit FrameSelector(const FrameSourceOptions& options) : options_(options) {}

  // What to do with the next frame of the source, stamped t_v_ns (video clock). The first
  // call fixes the origin of start_s / end_s. kStop: no later frame will be taken either.
  Decision Consider(TimestampNs t_v_ns);
  // Counts one frame handed out (for max_frames).
  void Yielded() { ++yielded_; }

 private:
  FrameSourceOptions options_;
  bool have_origin_ = false;
  TimestampNs origin_ns_ = 0;
  int64_t in_window_ = 0;  // frames seen inside the window so far
  int64_t yielded_ = 0;
};

}  // namespace orthofuse
