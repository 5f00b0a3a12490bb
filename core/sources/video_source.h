#pragma once

#include <opencv2/videoio.hpp>

#include <string>

#include "core/sources/frame_source.h"
#include "core/sources/frame_source_options.h"

namespace orthofuse {

// Frames of a video file, decoded through OpenCV's FFmpeg backend (cv::CAP_FFMPEG), one per
// Next(). t_v is the presentation timestamp of each frame (CAP_PROP_POS_MSEC, which in
// OpenCV 4.6 is the PTS of the frame just grabbed, relative to the stream's start time). A
// file whose timestamps come back NaN, negative or not increasing is timed from then on as
// the last good timestamp + (index - its index) / fps, reported once in Report(); the fps is
// the container's, or 30 when it gives none.
//
// Info(): frame count and fps come from the container header (frame_count_exact is false:
// some containers only give an estimate from duration x fps); last_t_v_ns is estimated as
// first + (count - 1) / fps. Opening grabs the first frame to learn its timestamp.
// Not thread-safe; use from one thread.
//
//   VideoSource video("flight/video.mp4", FrameSourceOptions());
//   Frame frame;
//   while (video.Next(&frame)) ...
class VideoSource : public FrameSource {
 public:
  // Opens `path`. Throws InputError naming it when it does not exist, FFmpeg cannot open it,
  // or it has no decodable frame.
  VideoSource(const std::string& path, const FrameSourceOptions& options);

  const FrameSourceInfo& Info() const override { return info_; }
  bool Next(Frame* frame) override;
  const InputReport& Report() const override { return report_; }

 private:
  bool Grab();                         // grabs the next frame, stamping it; false at the end
  TimestampNs Stamp(int64_t index);    // t_v of the frame just grabbed
  void ReadInfo();                     // fills info_ from the container properties

  cv::VideoCapture capture_;
  FrameSourceInfo info_;
  InputReport report_;
  FrameSelector selector_;
  bool grabbed_ = false;               // a frame is grabbed and not yet considered
  bool ended_ = false;
  int64_t grabbed_index_ = -1;         // index of the grabbed frame
  TimestampNs grabbed_t_ns_ = 0;       // its t_v
  bool fallback_ = false;              // timestamps come from index / fps since base_index_
  int64_t base_index_ = 0;             // last frame with a good timestamp
  TimestampNs base_t_ns_ = 0;          // its timestamp
  double fallback_fps_ = 30.0;         // fps used by the fallback
};

}  // namespace orthofuse
