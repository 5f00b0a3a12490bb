#pragma once

// Frames out as a live H.264 stream, through the `ffmpeg` program fed raw BGR frames on a
// pipe (Debian's ffmpeg has libx264). For `orthofuse stream` and the tests of live video:
//
//   VideoStreamOptions options;
//   options.url = "udp://127.0.0.1:5600";     // MPEG-TS over UDP, the ground-station convention
//   options.width = 960; options.height = 540; options.fps = 30;
//   FfmpegVideoStreamer streamer(options);   // starts ffmpeg
//   streamer.Write(frame);                     // BGR CV_8UC3 of width x height, at your pace
//   streamer.Close();                          // ends the stream, waits for ffmpeg

#include <opencv2/core.hpp>

#include <sys/types.h>

#include <string>
#include <vector>

namespace orthofuse {

// What ffmpeg is told. Plain data.
struct VideoStreamOptions {
  std::string url;        // ffmpeg output: udp://HOST:PORT, rtp://..., tcp://..., or a file
  std::string format = "mpegts";  // ffmpeg muxer (-f): mpegts for UDP/TCP/files, rtp, ...
  int width = 0, height = 0;      // frame size, pixels (even: yuv420p)
  double fps = 30.0;              // the stream's nominal rate (frames are written at it)
  std::string codec = "libx264";  // ffmpeg encoder; libx264 is tuned for zero latency
  int bitrate_kbps = 0;           // target bitrate; 0: constant quality (crf 23)
  // Keyframe interval, seconds: a receiver that joins (or reopens) waits at most this long
  // for a picture it can decode.
  double keyframe_interval_s = 0.5;
  std::string ffmpeg = "ffmpeg";  // the program (PATH is searched)
  std::string loglevel = "error"; // ffmpeg -loglevel (its messages go to our stderr)

  // True when every field is in range; otherwise false with "field: why" in *reason.
  bool Check(std::string* reason) const;
};

// The ffmpeg command line for `options` (without the program name), for logs and tests.
std::vector<std::string> FfmpegStreamArguments(const VideoStreamOptions& options);

// One ffmpeg process encoding and sending the frames written to it. Write() blocks while
// ffmpeg is busy (the pipe is full), which is the pace of the encoder. SIGPIPE is ignored
// from the first construction on (a dead ffmpeg must not kill the caller; writes then fail
// with EPIPE). Not thread-safe: one owner.
class FfmpegVideoStreamer {
 public:
  // Starts ffmpeg. Throws InputError naming the URL for bad options or when the program
  // cannot be started.
  explicit FfmpegVideoStreamer(const VideoStreamOptions& options);
  ~FfmpegVideoStreamer();  // Close()
  FfmpegVideoStreamer(const FfmpegVideoStreamer&) = delete;
  FfmpegVideoStreamer& operator=(const FfmpegVideoStreamer&) = delete;

  // Sends one frame (BGR, CV_8UC3, width x height; other sizes are resized, gray is
  // converted). False once ffmpeg has exited (see error()).
  bool Write(const cv::Mat& frame);
  // Ends the stream: closes the pipe, waits up to 5 s for ffmpeg to finish, then kills it.
  // Returns true when ffmpeg exited with status 0. Idempotent.
  bool Close();

  int64_t frames() const { return frames_; }
  const std::string& error() const { return error_; }

 private:
  VideoStreamOptions options_;
  pid_t pid_ = -1;
  int pipe_fd_ = -1;
  int64_t frames_ = 0;
  bool exit_ok_ = false;
  std::string error_;
  cv::Mat scratch_;
};

}  // namespace orthofuse
