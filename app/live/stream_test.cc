#include "app/live/flight_streamer.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>
#include <vector>

#include "app/live/flight_streamer.h"
#include "app/pipeline/app_config.h"
#include "core/base/input_error.h"
#include "core/sources/live_video_source.h"
#include "gps_sync/telemetry_source.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kWidth = 320, kHeight = 240;
constexpr int kFrames = 100;  // 5 s: the receiver's first ~1.5 s go to probing the stream
constexpr double kFps = 20.0;
constexpr double kFirstTv = 1000.0;  // video clock of frame 0, s
constexpr double kTvg = 2.5;         // the flight's true t_g - t_v
constexpr double kFixRate = 10.0;

// Frame n carries n in 10 black/white blocks across its top half.
cv::Mat NumberedFrame(int n) {
  cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(60, 120, 90));
  const int w = kWidth / 10;
  for (int bit = 0; bit < 10; ++bit) {
    const bool on = (n >> (9 - bit)) & 1;
    cv::rectangle(image, cv::Rect(bit * w, 0, w, kHeight / 2), cv::Scalar::all(on ? 255 : 0), cv::FILLED);
  }
  return image;
}

int FrameNumber(const cv::Mat& image) {
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  const int w = image.cols / 10;
  int n = 0;
  for (int bit = 0; bit < 10; ++bit) {
    n = n * 2 + (cv::mean(gray(cv::Rect(bit * w + 4, 4, w - 8, image.rows / 2 - 8)))[0] > 128 ? 1 : 0);
  }
  return n;
}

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

double FixLat(int k) { return 46.5 + k * 1e-5; }

// A flight folder as `simulate` writes one: frames/ + frames.csv, gps.csv, truth/scenario.yaml.
std::string MakeFlight() {
  const std::string dir = testing::MakeTempDir("stream_flight");
  std::ofstream frames(dir + "/frames.csv");
  frames << "file,time\n";
  std::filesystem::create_directories(dir + "/frames");
  for (int i = 0; i < kFrames; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "frames/%06d.jpg", i);
    cv::imwrite(dir + "/" + name, NumberedFrame(i), {cv::IMWRITE_JPEG_QUALITY, 95});
    char line[64];
    std::snprintf(line, sizeof(line), "%s,%.6f\n", name, kFirstTv + i / kFps);
    frames << line;
  }
  frames.close();
  // Fixes from 1 s before the first frame to the last one, on the GPS clock.
  std::ofstream gps(dir + "/gps.csv");
  gps << "time,lat,lon,alt,hacc,vacc\n";
  for (int k = 0; k <= static_cast<int>((kFrames / kFps + 1.0) * kFixRate); ++k) {
    char line[128];
    std::snprintf(line, sizeof(line), "%.6f,%.9f,6.6,420.5,1.5,3.0\n", kFirstTv + kTvg - 1.0 + k / kFixRate,
                  FixLat(k));
    gps << line;
  }
  gps.close();
  testing::WriteFile(dir + "/truth/scenario.yaml", "truth:\n  t_vg_flight_clock_s: 2.5\n");
  return dir;
}

struct Received {
  std::vector<LiveFrame> frames;
  std::vector<TelemetryFix> fixes;
  FlightStreamStats sent;
};

Received StreamAndReceive(const std::string& flight, const std::string& format, double speed,
                          const std::function<void(FlightStreamOptions*)>& adjust = nullptr,
                          const LiveVideoOptions& video_options = LiveVideoOptions()) {
  const std::string video_url = "udp://127.0.0.1:" + std::to_string(FreeUdpPort());
  auto telemetry = OpenTelemetrySource("udp://127.0.0.1:0", TelemetrySourceOptions());
  telemetry->Start();
  LiveVideoSource video(video_url, video_options);
  video.Start();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // both listen before the stream starts

  FlightStreamOptions o;
  o.flight = flight;
  o.video_url = video_url;
  o.telemetry_url = "udp://127.0.0.1:" + std::to_string(telemetry->local_port());
  o.format = format;
  o.speed = speed;
  if (adjust) adjust(&o);
  Received r;
  std::atomic<bool> done{false};
  std::thread streamer([&] {
    r.sent = StreamFlight(o, DefaultAppConfig());
    done = true;
  });
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < deadline) {
    LiveFrame f;
    if (video.Next(&f, 100)) r.frames.push_back(f);
    while (auto fix = telemetry->TryPop()) r.fixes.push_back(*fix);
    if (done && !video.Next(&f, 1500)) break;  // the stream is over and drained
    if (done && !f.image.empty()) r.frames.push_back(f);
  }
  streamer.join();
  telemetry->Stop();
  while (auto fix = telemetry->TryPop()) r.fixes.push_back(*fix);
  video.Stop();
  return r;
}

TEST(StreamTest, FlightFolderStreamsVideoAndNmeaAtItsOwnClock) {
  const std::string flight = MakeFlight();
  const Received r = StreamAndReceive(flight, "nmea", 1.0);
  EXPECT_EQ(r.sent.frames, kFrames);
  EXPECT_EQ(r.sent.frames_sent + r.sent.frames_late, kFrames) << r.sent.BriefReport();
  EXPECT_DOUBLE_EQ(r.sent.t_vg_s, kTvg);
  EXPECT_EQ(r.sent.width, kWidth);
  const int fixes_in_log = static_cast<int>((kFrames / kFps + 1.0) * kFixRate) + 1;
  EXPECT_EQ(r.sent.fixes_sent, fixes_in_log) << r.sent.BriefReport();

  // Video: whole frames in order, most of them (UDP on loopback loses none; the first ~1 s
  // goes to the receiver's probe, LiveVideoOptions::low_delay).
  ASSERT_GE(r.frames.size(), static_cast<size_t>(kFrames * 2 / 5)) << r.sent.BriefReport();
  for (size_t i = 1; i < r.frames.size(); ++i) {
    EXPECT_GT(FrameNumber(r.frames[i].image), FrameNumber(r.frames[i - 1].image));
  }
  // The last few frames of a stream stay inside the receiver's demuxer and parser: over
  // MPEG-TS the end of a frame is known only when the next one begins (docs/live.md).
  EXPECT_GE(FrameNumber(r.frames.back().image), kFrames - 6);

  // Telemetry: every fix, its position, and a time re-based so that t_g' - arrival is the
  // true t_vg less the sending delay (positive, small; 1 s allows a loaded machine).
  ASSERT_EQ(static_cast<int>(r.fixes.size()), r.sent.fixes_sent);
  for (size_t k = 0; k < r.fixes.size(); ++k) {
    EXPECT_NEAR(r.fixes[k].fix.lat_deg, FixLat(static_cast<int>(k)), 1e-8);
    EXPECT_NEAR(*r.fixes[k].fix.hacc_m, 1.5, 1e-6);
    const double offset = NsToSeconds(r.fixes[k].fix.t_g_ns - r.fixes[k].arrival.system_ns);
    EXPECT_LE(offset, kTvg + 0.01) << k;
    EXPECT_GE(offset, kTvg - 1.0) << k;
    if (k > 0) {
      EXPECT_NEAR(NsToSeconds(r.fixes[k].fix.t_g_ns - r.fixes[k - 1].fix.t_g_ns), 1.0 / kFixRate, 0.0015);
    }
  }

  // The live t_vg: a frame's arrival against the fix clock. Fix k belongs to video instant
  // kFirstTv - 1 + k / rate, the stream's origin (1 s before frame 0), so the wall clock of
  // the stream's start is t_g'(k) - t_vg - (k / rate); frame n was due 1 + n / fps later.
  const TimestampNs start_ns = r.fixes[0].fix.t_g_ns - SecondsToNs(kTvg);
  std::vector<double> latency;
  for (const LiveFrame& f : r.frames) {
    const double due_s = 1.0 + FrameNumber(f.image) / kFps;
    latency.push_back(NsToSeconds(f.arrival.system_ns - start_ns) - due_s);
  }
  std::sort(latency.begin(), latency.end());
  const double median = latency[latency.size() / 2];
  EXPECT_GT(median, 0.0);   // a frame cannot arrive before it is sent
  EXPECT_LT(median, 2.0);   // sanity only: the figure is measured, not asserted
  RecordProperty("video_latency_median_ms", std::to_string(static_cast<int>(median * 1000)));
  std::printf("video write -> decoded latency: median %.0f ms, max %.0f ms over %zu frames\n",
              median * 1000, latency.back() * 1000, latency.size());
}

TEST(StreamTest, MavlinkAtDoubleSpeed) {
  const std::string flight = MakeFlight();
  const Received r = StreamAndReceive(flight, "mavlink", 2.0);
  ASSERT_EQ(static_cast<int>(r.fixes.size()), r.sent.fixes_sent) << r.sent.BriefReport();
  ASSERT_GT(r.fixes.size(), 10u);
  for (size_t k = 1; k < r.fixes.size(); ++k) {
    // The fix clock runs at the stream's pace: 10 Hz fixes 50 ms apart at 2x (MAVLink: ms).
    EXPECT_NEAR(NsToSeconds(r.fixes[k].fix.t_g_ns - r.fixes[k - 1].fix.t_g_ns), 0.5 / kFixRate, 0.0015);
    EXPECT_NEAR(r.fixes[k].fix.lat_deg, FixLat(static_cast<int>(k)), 1e-7);
  }
  EXPECT_GE(r.frames.size(), static_cast<size_t>(kFrames / 5)) << r.sent.BriefReport();
  EXPECT_LT(r.sent.duration_s, 10.0);
}

TEST(StreamTest, OutagesSilenceEachStreamAndTheReceiverReopens) {
  const std::string flight = MakeFlight();
  LiveVideoOptions video_options;
  // A 1.5 s silence ends the session; the timeout must exceed a keyframe interval (0.5 s),
  // as the first frames after a probe cannot be decoded before the next keyframe.
  video_options.read_timeout_ms = 800;
  video_options.reopen_min_ms = 50;
  const Received r = StreamAndReceive(
      flight, "nmea", 1.0,
      [](FlightStreamOptions* o) {
        o->video_outages = {{1.5, 1.5}};      // frames 30..59 (20 fps)
        o->telemetry_outages = {{2.0, 1.0}};  // fixes of video instants 1002..1003 s
      },
      video_options);
  EXPECT_EQ(r.sent.frames_in_outage, 30) << r.sent.BriefReport();
  EXPECT_EQ(r.sent.frames_sent + r.sent.frames_late + r.sent.frames_in_outage, kFrames);
  EXPECT_EQ(r.sent.fixes_in_outage, 10) << r.sent.BriefReport();
  ASSERT_EQ(static_cast<int>(r.fixes.size()), r.sent.fixes_sent);
  for (const TelemetryFix& f : r.fixes) {
    const int k = static_cast<int>(std::lround((f.fix.lat_deg - 46.5) / 1e-5));
    EXPECT_TRUE(k < 30 || k >= 40) << k;
  }
  ASSERT_FALSE(r.frames.empty());
  for (const LiveFrame& f : r.frames) {
    const int n = FrameNumber(f.image);
    EXPECT_TRUE(n < 30 || n >= 60) << n;
  }
  // The stream resumed after the outage and the receiver caught it in a new session.
  EXPECT_GE(FrameNumber(r.frames.back().image), 75);
  EXPECT_GT(r.frames.back().session, 0);
  EXPECT_THROW(ParseOutages("--video-outage", {"20"}), InputError);
  EXPECT_THROW(ParseOutages("--video-outage", {"20:-1"}), InputError);
  EXPECT_EQ(ParseOutages("--video-outage", {"20:5", "1.5:0.5"}).size(), 2u);
}

TEST(StreamTest, StopsOnRequestAndRejectsBadInput) {
  const std::string flight = MakeFlight();
  FlightStreamOptions o;
  o.flight = flight;
  o.video_url = "udp://127.0.0.1:" + std::to_string(FreeUdpPort());  // nobody listens: fine for UDP
  o.telemetry_url = "udp://127.0.0.1:" + std::to_string(FreeUdpPort());
  o.speed = 0.5;  // 12 s of stream
  std::atomic<bool> stop{false};
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(700));
    stop = true;
  });
  const auto t0 = Clock::now();
  const FlightStreamStats stats = StreamFlight(o, DefaultAppConfig(), &stop);
  stopper.join();
  EXPECT_TRUE(stats.stopped);
  EXPECT_LT(stats.frames_sent, kFrames);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 8.0);

  FlightStreamOptions bad = o;
  bad.format = "ubx";
  EXPECT_THROW(StreamFlight(bad, DefaultAppConfig()), InputError);
  bad = o;
  bad.telemetry_url = "tcp://127.0.0.1:5760";
  EXPECT_THROW(StreamFlight(bad, DefaultAppConfig()), InputError);
  bad = o;
  bad.flight = flight + "/missing";
  EXPECT_THROW(StreamFlight(bad, DefaultAppConfig()), InputError);
}

}  // namespace
}  // namespace orthofuse
