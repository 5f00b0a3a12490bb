#pragma once

#include <opencv2/videoio.hpp>

#include <string>

#include "core/sources/frame_source.h"
#include "core/sources/frame_source_options.h"
#include "core/sources/video_container.h"

namespace orthofuse {

// Frames of a video file, decoded through OpenCV's FFmpeg backend (cv::CAP_FFMPEG), one per
// Next(). t_v is the presentation timestamp of each frame (CAP_PROP_POS_MSEC, which in
// OpenCV 4.6 is the PTS of the frame just grabbed, relative to the stream's start time), so
// a variable frame rate keeps each frame's own time.
//
// Recorded-video quirks, each handled and reported once in Report() (one issue per kind,
// its count kept up to date):
//   - a PTS that is NaN, negative or absurd: the frame is timed one interval (1 / fps)
//     after the previous one;
//   - a PTS that is not after the previous frame's (it goes back, repeats, restarts at 0
//     after a concatenation, or a last frame with PTS 0): the frame is timed one interval
//     after the previous one and later frames keep their own steps from there (the clock is
//     re-based), except that a lone glitch (the next frame fits the old clock again, within
//     10 intervals) does not shift the frames after it;
//   - variable frame rate (the container's mean rate differs from its base rate by > 1 %,
//     or frame steps differ from 1 / fps by > 10 %): noted, frames keep their own PTS;
//   - rotation metadata: frames are decoded turned to display orientation (as players
//     show them and `ffmpeg -i` extracts them), so Info() gives the turned size and
//     camera.yaml must describe frames of that size;
//   - interlaced sources (field order from the container): each frame is deinterlaced by
//     keeping its first field and interpolating the other field's rows (no combing on
//     motion; the vertical detail of one field).
// The fps is the container's, or 30 when it gives none.
//
// Info(): frame count and fps come from the container header (frame_count_exact is false:
// some containers only give an estimate from duration x fps); last_t_v_ns is estimated as
// first + (count - 1) / fps. Container(): creation_time, start, rotation and field order
// from ProbeVideoContainer (core/video_container.h). Opening grabs the first frame to learn its
// timestamp. Not thread-safe; use from one thread.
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
  // What the container says (creation_time, start, rotation, field order); empty fields
  // when libavformat could not read it.
  const VideoContainerInfo& Container() const { return container_; }

 private:
  bool Grab();                         // grabs the next frame, stamping it; false at the end
  TimestampNs Stamp(int64_t index);    // t_v of the frame just grabbed
  void ReadInfo();                     // fills info_ from the container properties
  // Records or updates the one issue of a quirk kind (`slot`: its index in report_.issues).
  void NoteQuirk(int* slot, const std::string& message);
  void Deinterlace(cv::Mat* image) const;

  cv::VideoCapture capture_;
  FrameSourceInfo info_;
  VideoContainerInfo container_;
  InputReport report_;
  FrameSelector selector_;
  bool grabbed_ = false;               // a frame is grabbed and not yet considered
  bool ended_ = false;
  int64_t grabbed_index_ = -1;         // index of the grabbed frame
  TimestampNs grabbed_t_ns_ = 0;       // its t_v
  FrameClock clock_{0.0};              // PTS → t_v (core/video_container.h)
  int64_t noted_irregular_ = 0;
  int bad_pts_slot_ = -1;
  int vfr_slot_ = -1;
  int slot_unused_ = -1;               // one-off notes
  bool vfr_from_container_ = false;
  bool top_field_first_ = true;        // interlaced: which field is kept
  bool deinterlace_ = false;
  bool own_rotation_ = false;          // frames are turned here, not by OpenCV
};

}  // namespace orthofuse
