#pragma once

// Live video in: a network stream, a capture device or a file played as if live, read on
// its own thread through OpenCV (the FFmpeg backend; V4L2 for /dev/video*), handing on only
// the newest frame.
//
//   LiveVideoOptions options;                  // timeouts, low delay, reopen back-off
//   LiveVideoSource video("udp://127.0.0.1:5600", options);
//   video.Start();                              // opens on the reader thread, retrying
//   LiveFrame frame;
//   while (video.Next(&frame, 1000) || !video.ended()) { if (!frame.image.empty()) ... }
//   video.Stop();                               // bounded: about read_timeout_ms at most
//
// Sources (anything FFmpeg opens, plus devices):
//   udp://127.0.0.1:5600            MPEG-TS over UDP (listens on the port; 0.0.0.0 for any
//                                   interface) — QGroundControl / Mission Planner forward here
//   rtsp://192.168.0.10:8554/live   RTSP (TCP transport unless the URL says otherwise)
//   rtp via an SDP file: /path/stream.sdp   (FFmpeg's protocol whitelist is widened for it)
//   http://..., tcp://..., srt://... as FFmpeg supports them
//   /dev/video0                      a V4L2 capture device (OpenCV's V4L2 backend)
//   flight.mp4 (any file)            decoded as fast as Next() is called, or, with
//                                    LiveVideoOptions::realtime, at its own frame rate

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "core/base/time.h"
#include "core/sources/arrival_stamp.h"
#include "core/sources/frame_source.h"

namespace orthofuse {

// How a live video source opens and reads. Plain data.
struct LiveVideoOptions {
  int open_timeout_ms = 5000;  // CAP_PROP_OPEN_TIMEOUT_MSEC (FFmpeg), ms >= 100
  int read_timeout_ms = 2000;  // CAP_PROP_READ_TIMEOUT_MSEC: a stream silent this long is
                               // closed and reopened; also the bound on Stop(), ms >= 100.
                               // Must exceed the stream's keyframe interval: after the
                               // probe the decoder waits for a keyframe inside one read
  // Low-delay demuxing (OPENCV_FFMPEG_CAPTURE_OPTIONS): fflags nobuffer, flags low_delay,
  // a small probe (probesize / analyzeduration), a large UDP receive buffer that never
  // aborts on overrun. Off: FFmpeg's defaults (more latency, more robust probing).
  bool low_delay = true;
  int analyze_ms = 1000;       // analyzeduration with low_delay: must cover a keyframe
  // Extra FFmpeg options, "key;value|key;value" (OpenCV's syntax), appended to the above.
  std::string ffmpeg_options;
  // Decoder threads for streams (OPENCV_FFMPEG_THREADS while opening; 0: OpenCV's default,
  // one per CPU). FFmpeg's frame threading can hold threads - 1 frames back; on loopback at
  // 960x540 30 fps 1 and 0 measured the same latency (docs/benchmarks.md "Live inputs"),
  // so the default keeps OpenCV's, which decodes 1080p faster.
  int decoder_threads = 0;
  bool realtime = false;       // files: deliver at the file's own rate (PTS), as if live
  int reopen_min_ms = 250;     // first reopen after a failure or end of stream, ms >= 10
  int reopen_max_ms = 4000;    // back-off doubles up to this, ms >= reopen_min_ms

  // True when every field is in range; otherwise false with "field: why" in *reason.
  bool Check(std::string* reason) const;
};

// One frame as received.
struct LiveFrame {
  int64_t sequence = -1;       // frames received since Start() (0-based, across reopens)
  int64_t session = 0;         // which open of the source it came from (0: the first)
  ArrivalStamp arrival;        // when the reader had it decoded (both clocks)
  // Presentation time from the stream (CAP_PROP_POS_MSEC: the PTS relative to the stream's
  // start, restarting with each session), nullopt when the stream gives none.
  std::optional<TimestampNs> pts_ns;
  cv::Mat image;               // BGR CV_8UC3
};

// Counters, a snapshot.
struct LiveVideoStats {
  std::string url;
  int64_t received = 0;       // frames decoded by the reader
  int64_t delivered = 0;      // frames returned by Next()
  int64_t dropped = 0;        // frames replaced by a newer one before Next() took them
  int64_t opens = 0;          // successful opens (1 + reopens)
  int64_t open_failures = 0;  // failed open attempts
  int64_t stream_ends = 0;    // times the stream stopped delivering (read timeout or end)
  bool open = false;          // the source is open now
  int width = 0, height = 0;  // of the latest frame
  double nominal_fps = 0.0;   // the stream's (CAP_PROP_FPS), 0 unknown
  std::string last_error;     // the latest open or read failure, "" none

  // "udp://127.0.0.1:5600: 900 frames received, 880 delivered, 20 dropped, 2 opens (1 failed)".
  std::string BriefReport() const;
};

// Kinds of source, from the URL.
enum class LiveVideoKind { kStream, kDevice, kFile };
LiveVideoKind ClassifyLiveVideo(const std::string& url);

// The reader thread and its newest-frame slot. Thread-safe: Start/Stop/Next/stats from any
// thread (one consumer calls Next()).
//
// Streams and devices are reopened with back-off (reopen_min_ms doubling to reopen_max_ms)
// whenever they fail to open or stop delivering; they end only with Stop(). A file ends at
// its last frame (ended() is then true once its frames are taken); without `realtime` its
// frames are handed on one by one without drops, with `realtime` at its own rate with
// drops like a stream.
class LiveVideoSource {
 public:
  // Checks the options (throws InputError naming the URL) but does not open: Start() does,
  // on the reader thread.
  LiveVideoSource(std::string url, const LiveVideoOptions& options);
  ~LiveVideoSource();  // Stop()
  LiveVideoSource(const LiveVideoSource&) = delete;
  LiveVideoSource& operator=(const LiveVideoSource&) = delete;

  void Start();
  // Stops the reader (it may be inside a blocking open or read: bounded by open_timeout_ms
  // / read_timeout_ms) and wakes Next(). Idempotent.
  void Stop();

  // The newest frame not yet returned, waiting up to timeout_ms for one. False on timeout,
  // after Stop(), or once a file has ended.
  bool Next(LiveFrame* frame, int timeout_ms);
  // A file's last frame has been taken, or Stop() was called.
  bool ended() const;

  LiveVideoStats stats() const;
  const std::string& url() const { return url_; }

 private:
  void Run();
  bool Open(cv::VideoCapture* capture);
  // Reads frames from an open capture until it fails or stop; false when stopping.
  void ReadAll(cv::VideoCapture* capture, int64_t session);
  // Sleeps ms or until Stop(); false when stopping.
  bool WaitOrStop(int ms);
  void Hand(LiveFrame frame);

  const std::string url_;
  const LiveVideoOptions options_;
  const LiveVideoKind kind_;
  std::thread thread_;
  std::atomic<bool> stop_{false};

  mutable std::mutex mutex_;
  std::condition_variable cv_;        // a frame is waiting / taken / stop / end
  std::optional<LiveFrame> slot_;     // guarded by mutex_
  bool reader_done_ = false;          // guarded by mutex_: the reader has ended (file end)
  LiveVideoStats stats_;              // guarded by mutex_
};

}  // namespace orthofuse

namespace orthofuse {

// Which time a LiveFrameSource gives its frames.
enum class LiveFrameClock {
  kArrival,  // t_v = arrival on the system clock (Unix ns): what docs/live.md's t_vg assumes
  // t_v = arrival of the session's first frame + (PTS - its PTS): the sender's own frame
  // spacing, without network and decoder jitter, re-anchored to the arrival whenever the
  // two drift more than max_pts_drift_s apart (a sender restart, a PTS jump, a clock that
  // is not real time). Frames without a PTS use their arrival.
  kPtsAnchored,
};

// A LiveVideoSource as a FrameSource, for code written against frame sources (`run`'s
// SLAM loop): Next() blocks until the newest frame is there (frames the consumer was too
// slow for are dropped by the source, counted in live().stats()), and returns false only
// once the source has ended (a file's end) or Stop() was called. Frame::index is the
// receive sequence number (gaps are drops), Frame::name "frame N (session S)". Info():
// kind "live", frame count unknown (-1), size and fps from the first frame. Report(): frames
// handed out as used, drops as skipped. Thread-safe like LiveVideoSource for Stop(); Next()
// from one thread.
class LiveFrameSource : public FrameSource {
 public:
  // Starts the source now.
  LiveFrameSource(std::string url, const LiveVideoOptions& options,
                  LiveFrameClock clock = LiveFrameClock::kArrival, double max_pts_drift_s = 0.5);
  ~LiveFrameSource() override;

  const FrameSourceInfo& Info() const override { return info_; }
  bool Next(Frame* frame) override;
  const InputReport& Report() const override;

  // Ends the stream: a Next() waiting returns false. Any thread.
  void Stop() { live_.Stop(); }
  LiveVideoSource& live() { return live_; }
  // The arrival stamp and PTS of the frame the last Next() returned.
  const LiveFrame& last() const { return last_; }

 private:
  LiveVideoSource live_;
  const LiveFrameClock clock_;
  const DurationNs max_drift_ns_;
  FrameSourceInfo info_;
  mutable InputReport report_;
  LiveFrame last_;
  int64_t session_ = -1;
  TimestampNs anchor_arrival_ns_ = 0, anchor_pts_ns_ = 0;
  TimestampNs last_t_v_ns_ = 0;
};

}  // namespace orthofuse
