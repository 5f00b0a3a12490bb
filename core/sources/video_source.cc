#include "core/sources/video_source.h"

#include <glog/logging.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <system_error>

namespace orthofuse {
namespace {

constexpr double kMaxPlausibleFps = 1000.0;
constexpr double kMaxPlausibleMs = 1e12;  // ~31 years: beyond is a bogus timestamp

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
  ReadInfo();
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
    fallback_fps_ = fps;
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

TimestampNs VideoSource::Stamp(int64_t index) {
  if (!fallback_) {
    const double ms = capture_.get(cv::CAP_PROP_POS_MSEC);
    const bool finite = std::isfinite(ms) && ms >= 0.0 && ms < kMaxPlausibleMs;
    const TimestampNs t_ns = finite ? std::llround(ms * 1e6) : 0;
    if (finite && (index == 0 || t_ns > base_t_ns_)) {
      base_index_ = index;
      base_t_ns_ = t_ns;
      return t_ns;
    }
    fallback_ = true;
    if (index == 0) {
      base_index_ = 0;
      base_t_ns_ = 0;
    }
    const std::string message =
        FrameName(index) + ": presentation timestamp " + std::to_string(ms) +
        " ms is not valid or not after the previous frame's; timing it and all later frames "
        "as index / fps (" + std::to_string(fallback_fps_) + " fps" +
        (info_.nominal_fps > 0.0 ? "" : ", assumed: the container gives none") + ")";
    LOG(WARNING) << report_.file << ": " << message;
    ReportWarn(&report_, InputLocation{report_.file, 0, -1}, message);
  }
  return base_t_ns_ + std::llround(static_cast<double>(index - base_index_) * 1e9 /
                                   fallback_fps_);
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
