#include "core/sources/video_streamer.h"

#include <opencv2/imgproc.hpp>

#include <fcntl.h>
#include <glog/logging.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include "core/base/input_error.h"

extern char** environ;

namespace orthofuse {
namespace {

std::string Number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", x);
  return buf;
}

}  // namespace

bool VideoStreamOptions::Check(std::string* reason) const {
  auto fail = [&](const std::string& text) {
    *reason = text;
    return false;
  };
  if (url.empty()) return fail("url: empty");
  if (width <= 0 || height <= 0 || width % 2 != 0 || height % 2 != 0) {
    return fail("width, height: must be positive and even, got " + std::to_string(width) + "x" +
                std::to_string(height));
  }
  if (!(fps > 0.0) || fps > 1000.0) return fail("fps: must be in (0, 1000], got " + Number(fps));
  if (bitrate_kbps < 0) return fail("bitrate_kbps: must be >= 0");
  if (!(keyframe_interval_s > 0.0)) return fail("keyframe_interval_s: must be > 0");
  if (format.empty() || codec.empty() || ffmpeg.empty()) return fail("format, codec, ffmpeg: must not be empty");
  return true;
}

std::vector<std::string> FfmpegStreamArguments(const VideoStreamOptions& o) {
  const int gop = std::max(1, static_cast<int>(std::lround(o.keyframe_interval_s * o.fps)));
  std::vector<std::string> a = {
      "-hide_banner", "-nostdin", "-loglevel", o.loglevel,
      // Input: raw BGR frames on stdin at the nominal rate.
      "-f", "rawvideo", "-pix_fmt", "bgr24", "-video_size",
      std::to_string(o.width) + "x" + std::to_string(o.height), "-framerate", Number(o.fps),
      "-i", "pipe:0", "-an",
      "-c:v", o.codec};
  if (o.codec == "libx264") {
    // No B-frames, no look-ahead: each frame leaves the encoder as soon as it is coded.
    a.insert(a.end(), {"-preset", "ultrafast", "-tune", "zerolatency"});
  }
  a.insert(a.end(), {"-pix_fmt", "yuv420p", "-g", std::to_string(gop), "-bf", "0"});
  if (o.bitrate_kbps > 0) {
    a.insert(a.end(), {"-b:v", std::to_string(o.bitrate_kbps) + "k", "-maxrate",
                       std::to_string(o.bitrate_kbps) + "k", "-bufsize",
                       std::to_string(o.bitrate_kbps / 2 + 1) + "k"});
  } else if (o.codec == "libx264") {
    a.insert(a.end(), {"-crf", "23"});
  }
  // Packets out at once (no muxing queue), MPEG-TS packets in 1316-byte UDP datagrams.
  a.insert(a.end(), {"-flush_packets", "1", "-muxdelay", "0", "-muxpreload", "0", "-f", o.format});
  std::string url = o.url;
  if (url.rfind("udp://", 0) == 0 && url.find("pkt_size") == std::string::npos) {
    url += (url.find('?') == std::string::npos ? "?" : "&") + std::string("pkt_size=1316");
  }
  a.push_back(url);
  return a;
}

FfmpegVideoStreamer::FfmpegVideoStreamer(const VideoStreamOptions& options) : options_(options) {
  std::string why;
  if (!options_.Check(&why)) throw InputError(options_.url, "video stream options: " + why);
  // A dead ffmpeg must not take the caller down with SIGPIPE: writes fail with EPIPE instead.
  struct sigaction old {};
  if (::sigaction(SIGPIPE, nullptr, &old) == 0 && old.sa_handler == SIG_DFL) {
    ::signal(SIGPIPE, SIG_IGN);
  }
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    throw InputError(options_.url, std::string("pipe: ") + std::strerror(errno));
  }
  std::vector<std::string> args = FfmpegStreamArguments(options_);
  args.insert(args.begin(), options_.ffmpeg);
  std::vector<char*> argv;
  for (std::string& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[0], STDIN_FILENO);
  // The child gets a default SIGPIPE (ffmpeg expects it) whatever the parent ignores.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t def;
  sigemptyset(&def);
  sigaddset(&def, SIGPIPE);
  posix_spawnattr_setsigdefault(&attr, &def);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF);
  const int rc = ::posix_spawnp(&pid_, options_.ffmpeg.c_str(), &actions, &attr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  ::close(fds[0]);
  if (rc != 0) {
    ::close(fds[1]);
    pid_ = -1;
    throw InputError(options_.url, "cannot start '" + options_.ffmpeg + "': " + std::strerror(rc) +
                                       " (install ffmpeg: scripts/install-deps.sh)");
  }
  pipe_fd_ = fds[1];
  std::string line;
  for (size_t i = 1; i < args.size(); ++i) line += " " + args[i];
  VLOG(1) << "video stream: " << options_.ffmpeg << line;
}

FfmpegVideoStreamer::~FfmpegVideoStreamer() { Close(); }

bool FfmpegVideoStreamer::Write(const cv::Mat& frame) {
  if (pipe_fd_ < 0) return false;
  const cv::Mat* image = &frame;
  if (frame.type() != CV_8UC3 || frame.cols != options_.width || frame.rows != options_.height ||
      !frame.isContinuous()) {
    cv::Mat bgr;
    if (frame.channels() == 1) {
      cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
    } else if (frame.channels() == 4) {
      cv::cvtColor(frame, bgr, cv::COLOR_BGRA2BGR);
    } else {
      bgr = frame;
    }
    if (bgr.depth() != CV_8U) bgr.convertTo(bgr, CV_8U);
    if (bgr.cols != options_.width || bgr.rows != options_.height) {
      cv::resize(bgr, scratch_, cv::Size(options_.width, options_.height), 0, 0, cv::INTER_AREA);
    } else {
      scratch_ = bgr.clone();
    }
    image = &scratch_;
  }
  const char* data = reinterpret_cast<const char*>(image->data);
  size_t left = image->total() * image->elemSize();
  while (left > 0) {
    const ssize_t n = ::write(pipe_fd_, data, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      error_ = std::string("ffmpeg stopped reading frames: ") + std::strerror(errno);
      LOG(WARNING) << options_.url << ": " << error_;
      ::close(pipe_fd_);
      pipe_fd_ = -1;
      return false;
    }
    data += n;
    left -= static_cast<size_t>(n);
  }
  ++frames_;
  return true;
}

bool FfmpegVideoStreamer::Close() {
  if (pipe_fd_ >= 0) {
    ::close(pipe_fd_);
    pipe_fd_ = -1;
  }
  if (pid_ < 0) return exit_ok_;
  int status = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  pid_t done = 0;
  while ((done = ::waitpid(pid_, &status, WNOHANG)) == 0 &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (done == 0) {
    LOG(WARNING) << options_.url << ": ffmpeg did not finish within 5 s; killing it";
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status, 0);
    error_ = "ffmpeg killed after 5 s";
  } else if (done > 0) {
    exit_ok_ = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (!exit_ok_ && error_.empty()) {
      error_ = WIFEXITED(status) ? "ffmpeg exited with status " + std::to_string(WEXITSTATUS(status))
                                 : "ffmpeg ended by signal " + std::to_string(WTERMSIG(status));
    }
  }
  pid_ = -1;
  return exit_ok_;
}

}  // namespace orthofuse
