#include "core/sources/live_video_source.h"

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "core/base/input_error.h"

namespace orthofuse {
namespace {

bool StartsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// OpenCV reads OPENCV_FFMPEG_CAPTURE_OPTIONS when a capture opens; the variable is process
// wide, so opens that set it are serialised.
std::mutex& EnvMutex() {
  static std::mutex m;
  return m;
}

// Sets an environment variable for its lifetime (when `value` is not empty), then puts back
// what was there. Callers hold EnvMutex().
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (value.empty()) return;
    const char* old = std::getenv(name);
    had_ = old != nullptr;
    if (had_) saved_ = old;
    ::setenv(name, value.c_str(), 1);
    set_ = true;
  }
  ~ScopedEnv() {
    if (!set_) return;
    if (had_) {
      ::setenv(name_, saved_.c_str(), 1);
    } else {
      ::unsetenv(name_);
    }
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  bool set_ = false, had_ = false;
  std::string saved_;
};

// The FFmpeg options for one source ("key;value|key;value").
std::string CaptureOptions(const std::string& url, LiveVideoKind kind, const LiveVideoOptions& o) {
  std::vector<std::string> items;
  if (o.low_delay && kind == LiveVideoKind::kStream) {
    items.push_back("fflags;nobuffer");
    items.push_back("flags;low_delay");
    items.push_back("probesize;1000000");
    items.push_back("analyzeduration;" + std::to_string(static_cast<int64_t>(o.analyze_ms) * 1000));
  }
  if (StartsWith(url, "udp://")) {
    // A large socket buffer read by FFmpeg's own thread; a full buffer drops, never aborts.
    items.push_back("buffer_size;8388608");
    items.push_back("fifo_size;1000000");
    items.push_back("overrun_nonfatal;1");
  }
  if (StartsWith(url, "rtsp://") && o.ffmpeg_options.find("rtsp_transport") == std::string::npos) {
    items.push_back("rtsp_transport;tcp");
  }
  if (EndsWith(url, ".sdp")) items.push_back("protocol_whitelist;file,udp,rtp,crypto,data");
  std::string out;
  for (const std::string& s : items) out += (out.empty() ? "" : "|") + s;
  if (!o.ffmpeg_options.empty()) out += (out.empty() ? "" : "|") + o.ffmpeg_options;
  return out;
}

}  // namespace

bool LiveVideoOptions::Check(std::string* reason) const {
  auto fail = [&](const std::string& text) {
    *reason = text;
    return false;
  };
  if (open_timeout_ms < 100) return fail("open_timeout_ms: must be >= 100");
  if (read_timeout_ms < 100) return fail("read_timeout_ms: must be >= 100");
  if (analyze_ms < 0) return fail("analyze_ms: must be >= 0");
  if (decoder_threads < 0 || decoder_threads > 16) return fail("decoder_threads: must be 0..16");
  if (reopen_min_ms < 10) return fail("reopen_min_ms: must be >= 10");
  if (reopen_max_ms < reopen_min_ms) return fail("reopen_max_ms: must be >= reopen_min_ms");
  return true;
}

std::string LiveVideoStats::BriefReport() const {
  char buf[320];
  std::snprintf(buf, sizeof(buf),
                ": %lld frames received, %lld delivered, %lld dropped, %lld opens (%lld failed), "
                "%lld stream ends",
                static_cast<long long>(received), static_cast<long long>(delivered),
                static_cast<long long>(dropped), static_cast<long long>(opens),
                static_cast<long long>(open_failures), static_cast<long long>(stream_ends));
  std::string out = url + buf;
  if (width > 0) out += ", " + std::to_string(width) + "x" + std::to_string(height);
  if (!last_error.empty()) out += "; last error: " + last_error;
  return out;
}

LiveVideoKind ClassifyLiveVideo(const std::string& url) {
  if (StartsWith(url, "/dev/video")) return LiveVideoKind::kDevice;
  if (url.find("://") != std::string::npos && !StartsWith(url, "file://")) return LiveVideoKind::kStream;
  if (EndsWith(url, ".sdp")) return LiveVideoKind::kStream;  // RTP described by a file: live
  return LiveVideoKind::kFile;
}

LiveVideoSource::LiveVideoSource(std::string url, const LiveVideoOptions& options)
    : url_(std::move(url)), options_(options), kind_(ClassifyLiveVideo(url_)) {
  std::string why;
  if (!options_.Check(&why)) throw InputError(url_, "live video options: " + why);
  if (kind_ != LiveVideoKind::kStream) {
    const std::string path = StartsWith(url_, "file://") ? url_.substr(7) : url_;
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
      throw InputError(url_, kind_ == LiveVideoKind::kDevice ? "no such capture device"
                                                             : "no such file");
    }
  }
  stats_.url = url_;
}

LiveVideoSource::~LiveVideoSource() { Stop(); }

void LiveVideoSource::Start() {
  CHECK(!thread_.joinable()) << "LiveVideoSource::Start called twice";
  thread_ = std::thread([this] { Run(); });
}

void LiveVideoSource::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

bool LiveVideoSource::ended() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stop_ || (reader_done_ && !slot_);
}

LiveVideoStats LiveVideoSource::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

bool LiveVideoSource::WaitOrStop(int ms) {
  std::unique_lock<std::mutex> lock(mutex_);
  return !cv_.wait_for(lock, std::chrono::milliseconds(ms), [&] { return stop_.load(); });
}

bool LiveVideoSource::Next(LiveFrame* frame, int timeout_ms) {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait_for(lock, std::chrono::milliseconds(std::max(0, timeout_ms)),
               [&] { return stop_ || slot_.has_value() || reader_done_; });
  if (!slot_ || stop_) return false;
  *frame = std::move(*slot_);
  slot_.reset();
  ++stats_.delivered;
  lock.unlock();
  cv_.notify_all();  // a lossless reader waits for the slot to empty
  return true;
}

void LiveVideoSource::Hand(LiveFrame frame) {
  std::unique_lock<std::mutex> lock(mutex_);
  ++stats_.received;
  stats_.width = frame.image.cols;
  stats_.height = frame.image.rows;
  if (kind_ == LiveVideoKind::kFile && !options_.realtime) {
    cv_.wait(lock, [&] { return stop_ || !slot_; });  // a file as fast as it is consumed
    if (stop_) return;
  } else if (slot_) {
    ++stats_.dropped;  // the consumer is behind: only the newest frame is kept
  }
  slot_ = std::move(frame);
  lock.unlock();
  cv_.notify_all();
}

bool LiveVideoSource::Open(cv::VideoCapture* capture) {
  if (kind_ == LiveVideoKind::kDevice) return capture->open(url_, cv::CAP_V4L2);
  const std::string path = StartsWith(url_, "file://") ? url_.substr(7) : url_;
  const std::vector<int> params = {cv::CAP_PROP_OPEN_TIMEOUT_MSEC, options_.open_timeout_ms,
                                   cv::CAP_PROP_READ_TIMEOUT_MSEC, options_.read_timeout_ms};
  const std::string ffmpeg_options = CaptureOptions(url_, kind_, options_);
  std::lock_guard<std::mutex> env_lock(EnvMutex());
  ScopedEnv capture_options("OPENCV_FFMPEG_CAPTURE_OPTIONS", ffmpeg_options);
  ScopedEnv threads("OPENCV_FFMPEG_THREADS", kind_ == LiveVideoKind::kStream && options_.decoder_threads > 0
                                                 ? std::to_string(options_.decoder_threads) : "");
  VLOG(1) << url_ << ": opening with OPENCV_FFMPEG_CAPTURE_OPTIONS=" << ffmpeg_options;
  bool ok = false;
  try {
    ok = capture->open(path, cv::CAP_FFMPEG, params);
  } catch (const cv::Exception& e) {
    std::lock_guard<std::mutex> lock(mutex_);
    stats_.last_error = e.what();
  }
  return ok && capture->isOpened();
}

void LiveVideoSource::ReadAll(cv::VideoCapture* capture, int64_t session) {
  const double fps = capture->get(cv::CAP_PROP_FPS);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stats_.nominal_fps = std::isfinite(fps) && fps > 0 ? fps : 0.0;
  }
  const bool paced = kind_ == LiveVideoKind::kFile && options_.realtime;
  std::optional<TimestampNs> pace_origin_ns;  // steady time of PTS 0 in this session
  int64_t in_session = 0;
  while (!stop_) {
    cv::Mat image;
    bool ok = false;
    try {
      ok = capture->read(image);
    } catch (const cv::Exception& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.last_error = e.what();
    }
    if (!ok || image.empty()) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (kind_ != LiveVideoKind::kFile) {
        stats_.last_error = "no frame for " + std::to_string(options_.read_timeout_ms) +
                            " ms (read timeout) or the stream ended";
      }
      return;
    }
    LiveFrame frame;
    const double ms = capture->get(cv::CAP_PROP_POS_MSEC);
    if (std::isfinite(ms) && ms >= 0) frame.pts_ns = static_cast<TimestampNs>(std::llround(ms * 1e6));
    if (paced) {
      // At the file's own rate: PTS, or the frame count over the container's fps.
      const TimestampNs t_ns = frame.pts_ns ? *frame.pts_ns
                                            : SecondsToNs(in_session / (stats_.nominal_fps > 0 ? stats_.nominal_fps : 30.0));
      const TimestampNs now = ArrivalStamp::Now().steady_ns;
      if (!pace_origin_ns) pace_origin_ns = now - t_ns;
      const TimestampNs wait_ns = *pace_origin_ns + t_ns - now;
      if (wait_ns > 0 && !WaitOrStop(static_cast<int>((wait_ns + 999999) / 1000000))) return;
    }
    frame.arrival = ArrivalStamp::Now();
    frame.session = session;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      frame.sequence = stats_.received;
    }
    if (image.type() != CV_8UC3) {
      cv::Mat bgr;
      if (image.channels() == 1) {
        cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
      } else if (image.channels() == 4) {
        cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
      } else {
        image.convertTo(bgr, CV_8UC3);
      }
      image = bgr;
    }
    frame.image = std::move(image);
    Hand(std::move(frame));
    ++in_session;
  }
}

void LiveVideoSource::Run() {
  int backoff_ms = options_.reopen_min_ms;
  int64_t session = 0;
  while (!stop_) {
    cv::VideoCapture capture;
    if (!Open(&capture)) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.open_failures;
        if (stats_.last_error.empty() || stats_.open_failures == 1) {
          stats_.last_error = "cannot open (FFmpeg gave up after at most " +
                              std::to_string(options_.open_timeout_ms) + " ms)";
        }
      }
      if (kind_ == LiveVideoKind::kFile) {
        LOG(WARNING) << url_ << ": cannot open the video file";
        break;
      }
      if (stats().open_failures % 10 == 1) {
        LOG(WARNING) << url_ << ": cannot open (attempt " << stats().open_failures
                     << "); retrying, next in " << backoff_ms << " ms";
      }
      if (!WaitOrStop(backoff_ms)) break;
      backoff_ms = std::min(2 * backoff_ms, options_.reopen_max_ms);
      continue;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.opens;
      stats_.open = true;
    }
    LOG(INFO) << url_ << ": open (session " << session << ")";
    backoff_ms = options_.reopen_min_ms;
    ReadAll(&capture, session++);
    capture.release();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.open = false;
      if (!stop_) ++stats_.stream_ends;
    }
    if (kind_ == LiveVideoKind::kFile || stop_) break;
    LOG(WARNING) << url_ << ": the stream stopped; reopening";
    if (!WaitOrStop(options_.reopen_min_ms)) break;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    reader_done_ = true;
  }
  cv_.notify_all();
}

}  // namespace orthofuse

namespace orthofuse {

LiveFrameSource::LiveFrameSource(std::string url, const LiveVideoOptions& options, LiveFrameClock clock,
                                 double max_pts_drift_s)
    : live_(std::move(url), options), clock_(clock), max_drift_ns_(SecondsToNs(max_pts_drift_s)) {
  info_.kind = FrameSourceKind::kLive;
  info_.path = live_.url();
  info_.frame_count = -1;
  info_.frame_count_exact = false;
  report_.file = live_.url();
  live_.Start();
}

LiveFrameSource::~LiveFrameSource() { live_.Stop(); }

bool LiveFrameSource::Next(Frame* frame) {
  LiveFrame f;
  while (!live_.Next(&f, 200)) {
    if (live_.ended()) return false;
  }
  TimestampNs t_v = f.arrival.system_ns;
  if (clock_ == LiveFrameClock::kPtsAnchored && f.pts_ns) {
    if (f.session != session_) {
      session_ = f.session;
      anchor_arrival_ns_ = f.arrival.system_ns;
      anchor_pts_ns_ = *f.pts_ns;
    }
    t_v = anchor_arrival_ns_ + (*f.pts_ns - anchor_pts_ns_);
    if (std::llabs(t_v - f.arrival.system_ns) > max_drift_ns_) {
      anchor_arrival_ns_ = f.arrival.system_ns;
      anchor_pts_ns_ = *f.pts_ns;
      t_v = f.arrival.system_ns;
    }
  }
  // t_v increases over Next() calls (FrameSource's contract), whatever the clocks do.
  if (last_t_v_ns_ != 0) t_v = std::max(t_v, last_t_v_ns_ + 1);
  last_t_v_ns_ = t_v;
  if (info_.width_px == 0) {
    info_.width_px = f.image.cols;
    info_.height_px = f.image.rows;
    info_.first_t_v_ns = t_v;
    info_.nominal_fps = live_.stats().nominal_fps;
  }
  info_.last_t_v_ns = t_v;
  frame->index = f.sequence;
  frame->t_v_ns = t_v;
  frame->image = f.image;
  frame->name = "frame " + std::to_string(f.sequence) + " (session " + std::to_string(f.session) + ")";
  last_ = std::move(f);
  return true;
}

const InputReport& LiveFrameSource::Report() const {
  const LiveVideoStats s = live_.stats();
  report_.records_used = s.delivered;
  report_.records_skipped = s.dropped;
  return report_;
}

}  // namespace orthofuse
