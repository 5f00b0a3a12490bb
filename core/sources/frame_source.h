#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>

#include "core/sources/frame_source_options.h"
#include "core/base/input_error.h"
#include "core/base/time.h"

namespace orthofuse {

// One decoded image of a frame source.
struct Frame {
  int64_t index = -1;     // 0-based position in the whole source (before stride / window)
  TimestampNs t_v_ns = 0;  // video clock; increasing over Next() calls (photo folders: ties
                           // of equal EXIF times keep file-name order)
  cv::Mat image;           // BGR, 8 bit per channel (CV_8UC3)
  std::string name;        // the image file's path, or "frame 123" for a video
};

// The kinds of frame source OpenFrameSource opens.
// kLive: a live stream (core/sources/live_video_source.h; not opened by OpenFrameSource).
enum class FrameSourceKind { kVideo, kFrameFolder, kPhotoFolder, kNpuDataset, kLive };
// "video", "frame-folder", "photo-folder", "npu-dataset", "live".
const char* ToString(FrameSourceKind kind);

// What a frame source is, known without decoding it all.
struct FrameSourceInfo {
  FrameSourceKind kind = FrameSourceKind::kVideo;
  std::string path;              // the file or folder opened
  int64_t frame_count = -1;      // frames in the whole source (before options); -1 unknown
  bool frame_count_exact = true;  // false for videos: from the container, may be estimated
  int width_px = 0;              // frame size; 0 unknown (then set by the first decoded frame)
  int height_px = 0;
  // Photo folders: frames may differ in size (a camera's photos resized, a first photo
  // smaller); width_px x height_px is then the most common size. Elsewhere a frame of
  // another size is skipped.
  bool mixed_sizes = false;
  TimestampNs first_t_v_ns = 0;  // video clock of the first and last frame of the source;
  TimestampNs last_t_v_ns = 0;   // for videos last is estimated from count and fps
  double nominal_fps = 0.0;      // frames per second (container's, or the mean rate); 0 unknown
  std::string codec;             // video only: the FourCC, e.g. "avc1", "MJPG"

  // "video clip.mp4: 1200 frames (approx.), 1920x1080, 30.000 fps, avc1, t_v 0.0..39.967 s".
  std::string BriefReport() const;
};

// A sequence of frames, decoded lazily: each Next() decodes one frame and nothing beyond the
// current frame is kept, so memory is bounded whatever the length. Frames that cannot be
// decoded are skipped and recorded in Report() with their name; they never throw or abort.
// Errors that make the whole source unusable are thrown as InputError by the Open functions.
// Not thread-safe: a FrameSource is used from one thread (the frame-source stage's).
//
//   std::unique_ptr<FrameSource> source = OpenFrameSource("flight/", FrameSourceOptions());
//   Frame frame;
//   while (source->Next(&frame)) Track(frame);
//   LOG(INFO) << source->Report().BriefReport();
class FrameSource {
 public:
  virtual ~FrameSource() = default;

  // What the source is; width_px / height_px may be filled by the first Next().
  virtual const FrameSourceInfo& Info() const = 0;
  // Decodes the next selected frame into *frame; false at the end (no more frames).
  virtual bool Next(Frame* frame) = 0;
  // Frames yielded (records_used), frames skipped as bad (records_skipped; not those left
  // out by the options) and why, each issue naming its file and line or frame.
  virtual const InputReport& Report() const = 0;
};

// Opens whatever `path` is, choosing by its layout (a folder is tried in this order):
//  - a frames.csv file, or a folder holding frames.csv (`file,time`): a frame folder,
//    which also covers a flight folder with frames/ + frames.csv;
//  - a folder with config.cfg + trajectory.txt + rgb/: an NPU Drone-Map dataset;
//  - a flight folder with one video.* file: that video;
//  - a folder of JPEG files: a photo folder (ordered by EXIF capture time);
//  - any other file: a video file (anything FFmpeg reads: .mp4, .mov, .avi, .mkv, ...).
// Throws InputError naming the path and listing these layouts when it is none of them, or
// naming the file when the chosen source cannot be opened. Options are checked first.
std::unique_ptr<FrameSource> OpenFrameSource(const std::string& path,
                                             const FrameSourceOptions& options);

// Records a skipped record at `where` (which may be a different file than report->file,
// e.g. one photo of a folder), keeping at most InputReport::kMaxIssues issues.
void ReportSkip(InputReport* report, const InputLocation& where, const std::string& message);
// Same, for a problem that did not skip a record.
void ReportWarn(InputReport* report, const InputLocation& where, const std::string& message);

// True when `path` ends in .jpg or .jpeg, any case.
bool IsJpegPath(const std::string& path);

}  // namespace orthofuse
