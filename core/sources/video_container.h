#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/base/input_error.h"
#include "core/base/time.h"

namespace orthofuse {

// What a video container says about its clock and its frames, read through libavformat
// (FFmpeg) from the header, without decoding anything. This is how a video's clock is
// related to UTC where the container says so, and how the recorded-video quirks are found
// before (or while) the frames are decoded:
//   - creation_time: the container's "creation_time" tag (MP4/MOV mvhd, Matroska
//     DateUTC), ISO 8601. Cameras write their own clock there: GoPro and DJI write local
//     time marked as UTC ("Z"), phones write UTC. It is a prior for the time sync, good to
//     the camera clock and the time zone, never the truth.
//   - start_time_s: the video stream's first PTS. The video clock t_v (VideoSource, the
//     telemetry tracks of video_telemetry.h) counts from it, so t_v = 0 is the first frame.
//   - rotation_deg: the display matrix; frames are decoded turned to display orientation.
//   - field_order: interlaced sources ("tt", "bb", "tb", "bt").
struct VideoContainerInfo {
  std::string path;
  std::string format;             // libavformat's name, e.g. "mov,mp4,m4a,3gp,3g2,mj2"
  int video_stream = -1;          // index of the video stream (-1: none)
  std::string codec;              // its codec name, e.g. "h264", "mpeg4"
  int width_px = 0, height_px = 0;  // coded size, before rotation
  std::optional<TimestampNs> creation_time_ns;  // ns since the Unix epoch, read as UTC
  std::string creation_time_text;               // the tag as written; empty when absent
  double start_time_s = 0.0;      // the video stream's start (its first PTS), s
  double duration_s = 0.0;        // the video stream's (else the container's) duration; 0 unknown
  double avg_fps = 0.0;           // mean frame rate (frames / duration); 0 unknown
  double r_fps = 0.0;             // the stream's base rate (lowest rate all PTS fit); 0 unknown
  int64_t frame_count = -1;       // the header's frame count (nb_frames); -1 unknown
  bool has_timestamps = true;     // false for raw streams (.h264, .mjpeg): rates are guesses
  int rotation_deg = 0;           // clockwise turn a player applies to show the frames: 0, 90, 180, 270
  std::string field_order;        // "progressive", "tt" (top field first), "bb", "tb", "bt"; "" unknown
  int subtitle_streams = 0, data_streams = 0;   // telemetry candidates (video_telemetry.h)

  bool interlaced() const;
  // The video's t_v = 0 in UTC per creation_time (nullopt without one): a prior for t_vg.
  std::optional<TimestampNs> UtcAtVideoStart() const { return creation_time_ns; }
  // "mov,mp4,..., h264 1920x1080, start 0.000 s, 29.970 fps (base 29.970), created
  // 2020-04-02T15:19:58Z, rotated 90, interlaced (tt)".
  std::string BriefReport() const;
};

// Reads the header of `path`. Throws InputError naming the file when libavformat cannot
// open it or it has no video stream. Thread-safe.
VideoContainerInfo ProbeVideoContainer(const std::string& path);

// The presentation times of every frame of the video stream, read from its packets
// (libavformat; no decoding, so a long file is read at disk speed), relative to
// start_time_s, in presentation order (packets are reordered within the stream's B-frame
// delay, so a restart of the PTS stays where it is), and what is odd about them.
struct VideoFrameTimes {
  std::vector<TimestampNs> t_v_ns;  // one per frame; a packet without PTS gets its DTS
  int64_t without_pts = 0;          // packets with neither PTS nor DTS (left out of t_v_ns)
  double median_interval_s = 0.0;   // of the forward steps
  double min_interval_s = 0.0, max_interval_s = 0.0;
  bool variable_rate = false;       // forward steps differ from the median by > 10 % (beyond 1 in 20)
  int64_t backward_steps = 0;       // frames whose PTS is not after the previous frame's
  int64_t first_backward = -1;      // index of the first such frame
  bool last_is_zero = false;        // the last frame's PTS is 0 (some recorders write that)
  // What a user should know, one line per quirk: "variable frame rate: ...", ...
  std::vector<std::string> Notes() const;
};

// Reads every video packet of `path`. Throws InputError as ProbeVideoContainer. Thread-safe.
VideoFrameTimes ReadVideoFrameTimes(const std::string& path);

// Turns the PTS of decoded frames, in the order a decoder gives them, into an increasing
// video clock, handling the recorded-video quirks (VideoSource uses it; see there):
//   - a PTS that is NaN, negative or absurd (> ~31 years): 1 / fps after the last
//     well-timed frame; the clock stays, so the next good PTS continues it;
//   - a PTS not after the previous frame's (back, repeated, restarted at 0, a last frame
//     at 0): 1 / fps after the last well-timed frame, and the clock is re-based there so
//     later frames keep their own steps; when the next frame fits the clock from before
//     again (a lone glitch, within 10 intervals), that clock is taken back.
//   - steps off 1 / fps by more than 10 %: counted (variable frame rate).
// Not thread-safe.
class FrameClock {
 public:
  // fps: the container's rate; <= 0 or absurd → 30, `assumed` true.
  explicit FrameClock(double fps);

  // t_v of frame `index` (0, 1, 2, ... in decoding order) whose PTS is pts_ms.
  TimestampNs Stamp(int64_t index, double pts_ms);

  double fps() const { return fps_; }
  bool fps_assumed() const { return fps_assumed_; }
  int64_t bad_frames() const { return bad_frames_; }        // timed by 1 / fps
  int64_t rebases() const { return rebases_; }              // PTS back / repeated / restarted
  int64_t irregular_steps() const { return irregular_steps_; }
  int64_t first_bad_index() const { return first_bad_index_; }
  double first_bad_pts_ms() const { return first_bad_pts_ms_; }

 private:
  double fps_ = 30.0;
  bool fps_assumed_ = true;
  DurationNs offset_ = 0;        // t_v = PTS + offset_
  bool may_revert_ = false;      // the last frame re-based the clock: ...
  DurationNs revert_offset_ = 0;  // ... the offset before it
  TimestampNs last_t_ns_ = 0;
  int64_t anchor_index_ = 0;     // the last well-timed frame
  TimestampNs anchor_t_ns_ = 0;
  int64_t bad_frames_ = 0, rebases_ = 0, irregular_steps_ = 0;
  int64_t first_bad_index_ = -1;
  double first_bad_pts_ms_ = 0.0;
};

// "2020-04-02T15:19:58.000000Z" (also with a space, without fraction, with "Z" or a
// "+hh:mm"/"-hhmm" offset) → ns since the Unix epoch (UTC); false when it is not such a
// date-time.
bool ParseIsoDateTime(const std::string& text, TimestampNs* t_ns);

}  // namespace orthofuse
