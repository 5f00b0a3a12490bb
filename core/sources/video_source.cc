#include "core/sources/video_source.h"

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <system_error>
#include <utility>

#include "core/sources/video_container.h"

namespace orthofuse {
namespace {

constexpr double kMaxPlausibleFps = 1000.0;

std::string FourccToString(double value) {
  const int fourcc = static_cast<int>(value);
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (std::isprint(static_cast<unsigned char>(c))) s += c;
  }
  return s;
}

std::string FrameName(int64_t index) { return "frame " + std::to_string(index); }

std::string Number(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, v);
  return buf;
}

}  // namespace

VideoSource::VideoSource(const std::string& path, const FrameSourceOptions& options)
    : selector_(options) {
  report_.file = path;
  info_.kind = FrameSourceKind::kVideo;
  info_.path = path;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path, "no such video file");
  if (options.reverse) {
    throw InputError(path, "frames.reverse: a video cannot be played backwards; extract its frames "
                           "into a frame folder (frames/ + frames.csv) first");
  }
  try {
    capture_.open(path, cv::CAP_FFMPEG);
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot open video: ") + e.what());
  }
  if (!capture_.isOpened()) {
    throw InputError(path, "cannot open as a video (OpenCV FFmpeg backend)");
  }
  // OpenCV 4.6 turns ±90-degree display matrices the opposite way to FFmpeg's players and
  // `ffmpeg -i`: frames are turned here instead, by ProbeVideoContainer's rotation.
  own_rotation_ = capture_.set(cv::CAP_PROP_ORIENTATION_AUTO, 0.0) &&
                  capture_.get(cv::CAP_PROP_ORIENTATION_AUTO) == 0.0;
  ReadInfo();
  try {
    container_ = ProbeVideoContainer(path);
    const VideoContainerInfo& c = container_;
    if (own_rotation_ && (c.rotation_deg == 90 || c.rotation_deg == 270)) {
      std::swap(info_.width_px, info_.height_px);
    }
    if (c.rotation_deg != 0) {
      int slot = -1;
      NoteQuirk(&slot, "rotation metadata " + std::to_string(c.rotation_deg) +
                           " degrees: frames are decoded turned to display orientation (" +
                           std::to_string(info_.width_px) + "x" + std::to_string(info_.height_px) +
                           "); camera.yaml must describe frames of that size");
    }
    if (c.interlaced()) {
      deinterlace_ = true;
      top_field_first_ = c.field_order == "tt" || c.field_order == "tb";
      int slot = -1;
      NoteQuirk(&slot, std::string("interlaced source (") +
                           (top_field_first_ ? "top" : "bottom") +
                           " field first): each frame keeps that field and interpolates the "
                           "other field's rows");
    }
    if (c.avg_fps > 0.0 && c.r_fps > 0.0 && std::abs(c.avg_fps - c.r_fps) > 0.01 * c.r_fps) {
      vfr_from_container_ = true;
      NoteQuirk(&vfr_slot_, "variable frame rate: mean " + Number("%.3f", c.avg_fps) +
                                " fps, base rate " + Number("%.3f", c.r_fps) +
                                " fps; frames are timed by their own PTS");
    }
    if (c.creation_time_text.empty()) {
      VLOG(1) << path << ": no creation_time in the container";
    } else if (!c.creation_time_ns) {
      NoteQuirk(&slot_unused_, "creation_time '" + c.creation_time_text +
                                   "' is not an ISO 8601 date-time; ignored");
    }
  } catch (const InputError& e) {
    LOG(WARNING) << e.what() << " (container metadata unknown: no creation_time, rotation "
                 << "or field order)";
  }
  // OpenCV gives no rate for some containers (MPEG-TS joins, raw streams): the
  // container's mean (else base) rate then, else FrameClock's 30 (a raw stream's rate is
  // libavformat's guess, no better).
  for (const double fps : {container_.avg_fps, container_.r_fps}) {
    if (info_.nominal_fps <= 0.0 && container_.has_timestamps && fps > 0.0 && fps <= kMaxPlausibleFps) {
      info_.nominal_fps = fps;
    }
  }
  clock_ = FrameClock(info_.nominal_fps);
  if (!Grab()) throw InputError(path, "video has no decodable frame");
  info_.first_t_v_ns = grabbed_t_ns_;
  info_.last_t_v_ns = grabbed_t_ns_;
  if (info_.frame_count > 1 && info_.nominal_fps > 0.0) {
    info_.last_t_v_ns += SecondsToNs(static_cast<double>(info_.frame_count - 1) /
                                     info_.nominal_fps);
  }
  LOG(INFO) << "Opened " << info_.BriefReport();
}

void VideoSource::ReadInfo() {
  const double count = capture_.get(cv::CAP_PROP_FRAME_COUNT);
  info_.frame_count = std::isfinite(count) && count > 0 ? std::llround(count) : -1;
  info_.frame_count_exact = false;
  const double fps = capture_.get(cv::CAP_PROP_FPS);
  if (std::isfinite(fps) && fps > 0.0 && fps <= kMaxPlausibleFps) {
    info_.nominal_fps = fps;
  }
  info_.width_px = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH));
  info_.height_px = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT));
  info_.codec = FourccToString(capture_.get(cv::CAP_PROP_FOURCC));
}

bool VideoSource::Grab() {
  grabbed_ = false;
  if (ended_) return false;
  bool ok = false;
  try {
    ok = capture_.grab();
  } catch (const cv::Exception& e) {
    LOG(WARNING) << report_.file << ": grabbing " << FrameName(grabbed_index_ + 1)
                 << " failed, ending the video: " << e.what();
    ReportWarn(&report_, InputLocation{report_.file, 0, -1},
               FrameName(grabbed_index_ + 1) + ": cannot be read, video ended early");
  }
  if (!ok) {
    ended_ = true;
    capture_.release();
    return false;
  }
  ++grabbed_index_;
  grabbed_t_ns_ = Stamp(grabbed_index_);
  grabbed_ = true;
  return true;
}

void VideoSource::NoteQuirk(int* slot, const std::string& message) {
  if (*slot >= 0 && *slot < static_cast<int>(report_.issues.size())) {
    report_.issues[static_cast<size_t>(*slot)].message = message;
    return;
  }
  if (*slot >= 0) return;  // the issue list was full
  LOG(WARNING) << report_.file << ": " << message;
  const size_t before = report_.issues.size();
  ReportWarn(&report_, InputLocation{report_.file, 0, -1}, message);
  *slot = report_.issues.size() > before ? static_cast<int>(before) : -2;
}

TimestampNs VideoSource::Stamp(int64_t index) {
  const int64_t bad_before = clock_.bad_frames();
  const TimestampNs t = clock_.Stamp(index, capture_.get(cv::CAP_PROP_POS_MSEC));
  if (clock_.bad_frames() > bad_before) {
    NoteQuirk(&bad_pts_slot_,
              FrameName(clock_.first_bad_index()) + ": presentation timestamp " +
                  std::to_string(clock_.first_bad_pts_ms()) +
                  " ms is not valid or not after the previous frame's; " +
                  std::to_string(clock_.bad_frames()) + " such frame(s) so far (" +
                  std::to_string(clock_.rebases()) + " going back, repeated or restarted), " +
                  "each timed 1 / fps (" + std::to_string(clock_.fps()) + " fps" +
                  (clock_.fps_assumed() ? ", assumed: the container gives none" : "") +
                  ") after the last well-timed frame, later frames keeping their own steps");
  }
  // Variable frame rate seen in the steps (beyond 1 in 20 of them), when the container did
  // not already say so.
  const int64_t irregular = clock_.irregular_steps();
  if (irregular >= 3 && irregular * 20 > index && !vfr_from_container_ &&
      irregular != noted_irregular_) {
    noted_irregular_ = irregular;
    NoteQuirk(&vfr_slot_, "variable frame rate: " + std::to_string(irregular) +
                              " frame step(s) differ from 1 / " + Number("%.3f", clock_.fps()) +
                              " s by more than 10 %; frames are timed by their own PTS");
  }
  return t;
}

void VideoSource::Deinterlace(cv::Mat* image) const {
  const int rows = image->rows;
  const int keep = top_field_first_ ? 0 : 1;
  for (int r = 1 - keep; r < rows; r += 2) {
    const int above = r - 1 >= 0 ? r - 1 : r + 1;
    const int below = r + 1 < rows ? r + 1 : r - 1;
    if (above < 0 || above >= rows) continue;
    cv::addWeighted(image->row(above), 0.5, image->row(below), 0.5, 0.0, image->row(r));
  }
}

bool VideoSource::Next(Frame* frame) {
  while (grabbed_ || Grab()) {
    grabbed_ = false;
    const FrameSelector::Decision decision = selector_.Consider(grabbed_t_ns_);
    if (decision == FrameSelector::Decision::kStop) {
      ended_ = true;
      capture_.release();
      return false;
    }
    if (decision == FrameSelector::Decision::kSkip) continue;
    cv::Mat image;  // a fresh buffer per frame: frames handed out stay valid
    bool ok = false;
    try {
      ok = capture_.retrieve(image) && !image.empty() && image.type() == CV_8UC3;
    } catch (const cv::Exception& e) {
      VLOG(1) << report_.file << ": " << e.what();
    }
    if (!ok) {
      ReportSkip(&report_, InputLocation{report_.file, 0, -1},
                 FrameName(grabbed_index_) + ": cannot decode, skipped");
      continue;
    }
    if (deinterlace_) Deinterlace(&image);  // on the coded rows, before any turn
    if (own_rotation_ && container_.rotation_deg != 0) {
      cv::rotate(image, image,
                 container_.rotation_deg == 90    ? cv::ROTATE_90_CLOCKWISE
                 : container_.rotation_deg == 180 ? cv::ROTATE_180
                                                  : cv::ROTATE_90_COUNTERCLOCKWISE);
    }
    frame->index = grabbed_index_;
    frame->t_v_ns = grabbed_t_ns_;
    frame->image = image;
    frame->name = FrameName(grabbed_index_);
    selector_.Yielded();
    ++report_.records_used;
    VLOG(2) << report_.file << ": " << frame->name << " t_v " << FormatSeconds(frame->t_v_ns);
    return true;
  }
  return false;
}

}  // namespace orthofuse
