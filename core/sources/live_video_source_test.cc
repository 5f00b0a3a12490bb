#include "core/sources/live_video_source.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <functional>
#include <thread>
#include <vector>

#include "core/base/input_error.h"
#include "core/sources/video_streamer.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int kWidth = 320, kHeight = 240;

// A frame that carries its number in 10 black/white blocks (bit 9 .. bit 0) across the
// top half: survives H.264 at any quality.
cv::Mat NumberedFrame(int n) {
  cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(40, 90, 140));
  const int w = kWidth / 10;
  for (int bit = 0; bit < 10; ++bit) {
    const bool on = (n >> (9 - bit)) & 1;
    cv::rectangle(image, cv::Rect(bit * w, 0, w, kHeight / 2), on ? cv::Scalar::all(255) : cv::Scalar::all(0),
                  cv::FILLED);
  }
  cv::putText(image, std::to_string(n), {10, kHeight - 20}, cv::FONT_HERSHEY_SIMPLEX, 1.5,
              cv::Scalar(0, 255, 255), 3);
  return image;
}

int FrameNumber(const cv::Mat& image) {
  if (image.cols != kWidth || image.rows != kHeight) return -1;
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  const int w = kWidth / 10;
  int n = 0;
  for (int bit = 0; bit < 10; ++bit) {
    const double mean = cv::mean(gray(cv::Rect(bit * w + 4, 4, w - 8, kHeight / 2 - 8)))[0];
    n = n * 2 + (mean > 128 ? 1 : 0);
  }
  return n;
}

// A UDP port free at the moment (bound to port 0 and released).
int FreeUdpPort() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

// Streams numbered frames first..last at `fps` to `url` on its own thread.
class Sender {
 public:
  Sender(const std::string& url, int first, int last, double fps) {
    VideoStreamOptions o;
    o.url = url;
    o.width = kWidth;
    o.height = kHeight;
    o.fps = fps;
    streamer_ = std::make_unique<FfmpegVideoStreamer>(o);
    thread_ = std::thread([this, first, last, fps] {
      const auto t0 = Clock::now();
      for (int i = first; i <= last && !stop_; ++i) {
        std::this_thread::sleep_until(t0 + std::chrono::duration<double>((i - first) / fps));
        if (!streamer_->Write(NumberedFrame(i))) break;
      }
      streamer_->Close();
      done_ = true;
    });
  }
  ~Sender() {
    stop_ = true;
    thread_.join();
  }
  bool done() const { return done_; }
  int64_t frames() const { return streamer_->frames(); }

 private:
  std::unique_ptr<FfmpegVideoStreamer> streamer_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, done_{false};
};

struct Received {
  std::vector<int> numbers;
  std::vector<int64_t> sessions;
  std::vector<LiveFrame> frames;  // only the last few are kept whole
};

// Takes frames until `until` says stop or `seconds` pass.
Received Take(LiveVideoSource* video, double seconds, const std::function<bool(const Received&)>& until,
              int consumer_delay_ms = 0) {
  Received r;
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < deadline && !until(r)) {
    LiveFrame f;
    if (!video->Next(&f, 100)) {
      if (video->ended()) break;
      continue;
    }
    r.numbers.push_back(FrameNumber(f.image));
    r.sessions.push_back(f.session);
    r.frames.push_back(f);
    if (r.frames.size() > 5) r.frames.erase(r.frames.begin());
    if (consumer_delay_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(consumer_delay_ms));
  }
  return r;
}

TEST(LiveVideoSourceTest, UdpMpegTsStreamIsReadBack) {
  const std::string url = "udp://127.0.0.1:" + std::to_string(FreeUdpPort());
  LiveVideoOptions options;
  options.open_timeout_ms = 3000;
  LiveVideoSource video(url, options);
  video.Start();  // listens before the sender starts: the stream is caught from its first GOP
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  Sender sender(url, 0, 89, 30.0);  // 3 s
  const Received r = Take(&video, 15.0, [](const Received& x) { return !x.numbers.empty() && x.numbers.back() >= 80; });
  const LiveVideoStats stats = video.stats();
  ASSERT_GE(r.numbers.size(), 30u) << stats.BriefReport();
  // Frames are whole (their numbers decode) and in order. With low_delay (fflags nobuffer)
  // the packets FFmpeg reads while probing the stream (analyze_ms, 1 s) are not delivered:
  // the first frame is one of the first ~1.5 s.
  for (size_t i = 1; i < r.numbers.size(); ++i) EXPECT_GT(r.numbers[i], r.numbers[i - 1]) << i;
  EXPECT_LT(r.numbers.front(), 45);
  EXPECT_GE(r.numbers.back(), 80);
  const LiveFrame& last = r.frames.back();
  EXPECT_EQ(last.image.cols, kWidth);
  EXPECT_EQ(last.image.rows, kHeight);
  EXPECT_EQ(last.image.type(), CV_8UC3);
  ASSERT_TRUE(last.pts_ns.has_value());
  // PTS advance at 30 fps (frame numbers and PTS agree to a frame).
  const LiveFrame& prev = r.frames[r.frames.size() - 2];
  const double dn = FrameNumber(last.image) - FrameNumber(prev.image);
  EXPECT_NEAR(NsToSeconds(*last.pts_ns - *prev.pts_ns), dn / 30.0, 0.5 / 30.0);
  EXPECT_GT(last.arrival.steady_ns, prev.arrival.steady_ns);
  EXPECT_LE(stats.delivered + stats.dropped, stats.received);  // + the one in the slot
  EXPECT_GE(stats.delivered + stats.dropped + 1, stats.received);
  const auto t0 = Clock::now();
  video.Stop();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 10.0);  // bounded (read timeout 2 s)
}

TEST(LiveVideoSourceTest, ReopensAfterTheSenderStopsForSeconds) {
  const std::string url = "udp://127.0.0.1:" + std::to_string(FreeUdpPort());
  LiveVideoOptions options;
  options.open_timeout_ms = 2000;
  options.read_timeout_ms = 500;
  options.reopen_min_ms = 50;
  options.reopen_max_ms = 400;
  LiveVideoSource video(url, options);
  video.Start();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  Received first;
  {
    Sender sender(url, 0, 44, 30.0);  // 1.5 s, then silence
    first = Take(&video, 10.0, [](const Received& x) { return !x.numbers.empty() && x.numbers.back() >= 40; });
  }
  ASSERT_FALSE(first.numbers.empty()) << video.stats().BriefReport();
  std::this_thread::sleep_for(std::chrono::seconds(3));  // the outage: reads time out, reopen retries
  Sender again(url, 500, 589, 30.0);  // a new ffmpeg, new PTS, same port
  const Received second = Take(&video, 15.0, [](const Received& x) { return !x.numbers.empty() && x.numbers.back() >= 560; });
  const LiveVideoStats stats = video.stats();
  ASSERT_FALSE(second.numbers.empty()) << stats.BriefReport();
  EXPECT_GE(second.numbers.back(), 560) << stats.BriefReport();
  EXPECT_GT(second.sessions.back(), first.sessions.back());
  EXPECT_GE(stats.opens, 2);
  EXPECT_GE(stats.stream_ends, 1);
  video.Stop();
}

TEST(LiveVideoSourceTest, SlowConsumerGetsTheNewestFrameAndDropsAreCounted) {
  const std::string url = "udp://127.0.0.1:" + std::to_string(FreeUdpPort());
  LiveVideoSource video(url, LiveVideoOptions());
  video.Start();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  Sender sender(url, 0, 89, 30.0);
  // 150 ms per frame taken: about 1 in 5 of a 30 fps stream.
  const Received r = Take(&video, 15.0, [&](const Received& x) { return sender.done() && x.numbers.size() >= 5; }, 150);
  const LiveVideoStats stats = video.stats();
  video.Stop();
  ASSERT_GE(r.numbers.size(), 5u) << stats.BriefReport();
  EXPECT_GT(stats.dropped, 0) << stats.BriefReport();
  EXPECT_LE(stats.delivered + stats.dropped, stats.received);
  EXPECT_GE(stats.delivered + stats.dropped + 1, stats.received);
  for (size_t i = 1; i < r.numbers.size(); ++i) EXPECT_GT(r.numbers[i], r.numbers[i - 1]);
}

fs::path WriteTestVideo(int frames, double fps) {
  const fs::path dir = fs::temp_directory_path() / ("live_video_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path path = dir / "clip.mp4";
  cv::VideoWriter writer(path.string(), cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps,
                         cv::Size(kWidth, kHeight));
  for (int i = 0; i < frames; ++i) writer.write(NumberedFrame(i));
  writer.release();
  return path;
}

TEST(LiveVideoSourceTest, FileIsReadWholeOrAtItsOwnRate) {
  const fs::path path = WriteTestVideo(20, 10.0);  // 2 s of video
  {
    LiveVideoSource video(path.string(), LiveVideoOptions());
    video.Start();
    const Received r = Take(&video, 20.0, [](const Received&) { return false; }, 5);
    EXPECT_TRUE(video.ended());
    ASSERT_EQ(r.numbers.size(), 20u);  // without realtime nothing is dropped
    for (int i = 0; i < 20; ++i) EXPECT_EQ(r.numbers[i], i);
    EXPECT_EQ(video.stats().dropped, 0);
  }
  {
    LiveVideoOptions options;
    options.realtime = true;
    LiveVideoSource video(path.string(), options);
    const auto t0 = Clock::now();
    video.Start();
    const Received r = Take(&video, 20.0, [](const Received&) { return false; });
    const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    EXPECT_TRUE(video.ended());
    ASSERT_EQ(r.numbers.size(), 20u);
    // Frame 19 is due 1.9 s after frame 0: playback cannot be faster than the file.
    EXPECT_GE(elapsed, 1.85);
    const LiveFrame& last = r.frames.back();
    const LiveFrame& first = r.frames.front();
    EXPECT_GE(NsToSeconds(last.arrival.steady_ns - first.arrival.steady_ns), 0.38);  // frames 15..19
  }
  fs::remove_all(path.parent_path());
}

TEST(LiveFrameSourceTest, AFileAsLiveFramesOnTheArrivalOrPtsClock) {
  const fs::path path = WriteTestVideo(20, 10.0);
  LiveVideoOptions options;
  options.realtime = true;
  for (LiveFrameClock clock : {LiveFrameClock::kArrival, LiveFrameClock::kPtsAnchored}) {
    LiveFrameSource source(path.string(), options, clock);
    std::vector<Frame> frames;
    Frame f;
    const TimestampNs before = ArrivalStamp::Now().system_ns;
    while (source.Next(&f)) frames.push_back(f);
    ASSERT_EQ(frames.size(), 20u);
    EXPECT_EQ(source.Info().kind, FrameSourceKind::kLive);
    EXPECT_EQ(source.Info().width_px, kWidth);
    EXPECT_EQ(source.Report().records_used, 20);
    EXPECT_EQ(source.Report().records_skipped, 0);
    EXPECT_GE(frames.front().t_v_ns, before);  // the system clock: Unix ns of arrival
    for (size_t i = 0; i < frames.size(); ++i) {
      EXPECT_EQ(frames[i].index, static_cast<int64_t>(i));
      EXPECT_EQ(FrameNumber(frames[i].image), static_cast<int>(i));
      if (i == 0) continue;
      EXPECT_GT(frames[i].t_v_ns, frames[i - 1].t_v_ns);
      if (clock == LiveFrameClock::kPtsAnchored) {
        // The file's own spacing, 100 ms, without the reader's jitter.
        EXPECT_NEAR(NsToSeconds(frames[i].t_v_ns - frames[i - 1].t_v_ns), 0.1, 0.002) << i;
      }
    }
  }
  fs::remove_all(path.parent_path());
}

TEST(LiveVideoSourceTest, NothingToOpenIsReportedAndStopIsBounded) {
  EXPECT_THROW(LiveVideoSource("/no/such/clip.mp4", LiveVideoOptions()), InputError);
  EXPECT_THROW(LiveVideoSource("/dev/video99", LiveVideoOptions()), InputError);
  LiveVideoOptions bad;
  bad.read_timeout_ms = 5;
  EXPECT_THROW(LiveVideoSource("udp://127.0.0.1:5600", bad), InputError);
  EXPECT_EQ(ClassifyLiveVideo("rtsp://10.0.0.1/live"), LiveVideoKind::kStream);
  EXPECT_EQ(ClassifyLiveVideo("/tmp/stream.sdp"), LiveVideoKind::kStream);
  EXPECT_EQ(ClassifyLiveVideo("/dev/video0"), LiveVideoKind::kDevice);
  EXPECT_EQ(ClassifyLiveVideo("flight/video.mp4"), LiveVideoKind::kFile);

  // A port nobody sends to: opens time out and are retried until Stop().
  LiveVideoOptions options;
  options.open_timeout_ms = 300;
  options.reopen_min_ms = 20;
  options.reopen_max_ms = 50;
  LiveVideoSource video("udp://127.0.0.1:" + std::to_string(FreeUdpPort()), options);
  video.Start();
  LiveFrame f;
  EXPECT_FALSE(video.Next(&f, 1500));
  EXPECT_FALSE(video.ended());
  const auto t0 = Clock::now();
  video.Stop();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 5.0);
  const LiveVideoStats stats = video.stats();
  EXPECT_GE(stats.open_failures, 2) << stats.BriefReport();
  EXPECT_EQ(stats.received, 0);
  EXPECT_TRUE(video.ended());
}

TEST(VideoStreamerTest, CommandLineAndBadOptions) {
  VideoStreamOptions o;
  o.url = "udp://127.0.0.1:5600";
  o.width = 960;
  o.height = 540;
  o.fps = 30;
  const std::vector<std::string> a = FfmpegStreamArguments(o);
  EXPECT_EQ(a.back(), "udp://127.0.0.1:5600?pkt_size=1316");
  EXPECT_NE(std::find(a.begin(), a.end(), "zerolatency"), a.end());
  EXPECT_NE(std::find(a.begin(), a.end(), "960x540"), a.end());
  o.width = 961;
  EXPECT_THROW(FfmpegVideoStreamer{o}, InputError);
  o.width = 960;
  o.ffmpeg = "/no/such/ffmpeg";
  EXPECT_THROW(FfmpegVideoStreamer{o}, InputError);
}

}  // namespace
}  // namespace orthofuse
