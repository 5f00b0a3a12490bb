// Latency of the live inputs on loopback (issue 20), for docs/benchmarks.md "Live inputs":
// numbered frames written to FfmpegVideoStreamer (ffmpeg -> H.264 MPEG-TS -> UDP) and read
// back by LiveVideoSource, and GPS fixes sent by UdpTelemetrySender and delivered by a
// TelemetrySource. Prints one "live: key=value" line per figure. Driven by
// scripts/bench-live-inputs.sh.
//
//   live_inputs_benchmark --width 1920 --height 1080 --fps 30 --seconds 20 --format mavlink

#include <opencv2/imgproc.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/sources/live_video_source.h"
#include "core/sources/video_streamer.h"
#include "gps_sync/telemetry_sender.h"
#include "gps_sync/telemetry_source.h"

namespace {

using namespace orthofuse;
using Clock = std::chrono::steady_clock;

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

// Textured frame with its number in 12 blocks along the top (bit 11 first).
cv::Mat Numbered(const cv::Mat& base, int n) {
  cv::Mat image = base.clone();
  const int w = image.cols / 12;
  for (int bit = 0; bit < 12; ++bit) {
    cv::rectangle(image, cv::Rect(bit * w, 0, w, image.rows / 6),
                  cv::Scalar::all(((n >> (11 - bit)) & 1) ? 255 : 0), cv::FILLED);
  }
  return image;
}

int NumberOf(const cv::Mat& image) {
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  const int w = image.cols / 12;
  int n = 0;
  for (int bit = 0; bit < 12; ++bit) {
    n = n * 2 + (cv::mean(gray(cv::Rect(bit * w + 4, 4, w - 8, image.rows / 6 - 8)))[0] > 128 ? 1 : 0);
  }
  return n;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p / 100.0 * (v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
  int width = 960, height = 540;
  double fps = 30.0, seconds = 15.0, fix_hz = 10.0;
  std::string format = "mavlink";
  int decoder_threads = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--width") width = std::atoi(v.c_str());
    else if (k == "--height") height = std::atoi(v.c_str());
    else if (k == "--fps") fps = std::atof(v.c_str());
    else if (k == "--seconds") seconds = std::atof(v.c_str());
    else if (k == "--fix-hz") fix_hz = std::atof(v.c_str());
    else if (k == "--format") format = v;
    else if (k == "--decoder-threads") decoder_threads = std::atoi(v.c_str());
    else {
      std::fprintf(stderr, "unknown option %s\n", k.c_str());
      return 2;
    }
  }
  // Video: receiver first, then ffmpeg, frames at fps on this thread.
  const std::string video_url = "udp://127.0.0.1:" + std::to_string(FreeUdpPort());
  LiveVideoOptions video_options;
  video_options.decoder_threads = decoder_threads;
  LiveVideoSource video(video_url, video_options);
  video.Start();
  // Telemetry receiver.
  auto telemetry = OpenTelemetrySource("udp://127.0.0.1:0?format=" + format, TelemetrySourceOptions());
  std::mutex mutex;
  std::vector<double> fix_latency_ms;
  std::vector<TimestampNs> fix_sent_ns(static_cast<size_t>(seconds * fix_hz) + 10, 0);
  const TimestampNs t0_g = UtcToUnixNs(2026, 12, 20, 12, 0, 0.0);
  telemetry->Start([&](const TelemetryFix& f) {
    const size_t k = static_cast<size_t>(std::llround(NsToSeconds(f.fix.t_g_ns - t0_g) * fix_hz));
    std::lock_guard<std::mutex> lock(mutex);
    if (k < fix_sent_ns.size() && fix_sent_ns[k] > 0) {
      fix_latency_ms.push_back(NsToSeconds(f.arrival.steady_ns - fix_sent_ns[k]) * 1e3);
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));

  const int frames = static_cast<int>(seconds * fps);
  // Written by the sender, read by the consumer thread.
  std::unique_ptr<std::atomic<TimestampNs>[]> written_ns(new std::atomic<TimestampNs>[frames]);
  for (int n = 0; n < frames; ++n) written_ns[n] = 0;
  std::vector<double> video_latency_ms;
  std::atomic<bool> sending{true};
  std::thread consumer([&] {
    while (sending || !video.ended()) {
      LiveFrame f;
      if (!video.Next(&f, 200)) {
        if (!sending) break;
        continue;
      }
      const int n = NumberOf(f.image);
      if (n >= 0 && n < frames && written_ns[n] > 0) {
        video_latency_ms.push_back(NsToSeconds(f.arrival.steady_ns - written_ns[n]) * 1e3);
      }
    }
  });
  std::thread sender([&] {
    UdpTelemetrySender out("udp://127.0.0.1:" + std::to_string(telemetry->local_port()));
    TelemetryEncoderOptions e;
    e.format = format == "nmea" ? TelemetryFormat::kNmea : TelemetryFormat::kMavlink;
    TelemetryEncoder encoder(e);
    const auto start = Clock::now();
    for (int k = 0; k < static_cast<int>(seconds * fix_hz); ++k) {
      std::this_thread::sleep_until(start + std::chrono::duration<double>(k / fix_hz));
      GpsFix fix;
      fix.t_g_ns = t0_g + SecondsToNs(k / fix_hz);
      fix.lat_deg = 46.5 + k * 1e-6;
      fix.lon_deg = 6.6;
      fix.alt_m = 500;
      fix.hacc_m = 1.0;
      fix.vacc_m = 2.0;
      const std::string bytes = encoder.Encode(fix);
      {
        std::lock_guard<std::mutex> lock(mutex);
        fix_sent_ns[k] = ArrivalStamp::Now().steady_ns;
      }
      out.Send(bytes);
    }
  });

  cv::Mat base(height, width, CV_8UC3);
  cv::randu(base, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(base, base, cv::Size(0, 0), 3.0);
  VideoStreamOptions vo;
  vo.url = video_url;
  vo.width = width;
  vo.height = height;
  vo.fps = fps;
  FfmpegVideoStreamer streamer(vo);
  const auto start = Clock::now();
  std::vector<double> write_ms;
  int late = 0;
  for (int n = 0; n < frames; ++n) {
    std::this_thread::sleep_until(start + std::chrono::duration<double>(n / fps));
    const cv::Mat image = Numbered(base, n);  // a fresh frame each time, as a decoder would give
    written_ns[n] = ArrivalStamp::Now().steady_ns;
    const auto w0 = Clock::now();
    streamer.Write(image);
    write_ms.push_back(std::chrono::duration<double>(Clock::now() - w0).count() * 1e3);
    if (Clock::now() > start + std::chrono::duration<double>((n + 1) / fps)) ++late;
  }
  streamer.Close();
  sender.join();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  sending = false;
  consumer.join();
  const LiveVideoStats vs = video.stats();
  video.Stop();
  telemetry->Stop();
  const TelemetryStats ts = telemetry->stats();

  std::printf("live: size=%dx%d\nlive: fps=%.1f\nlive: seconds=%.1f\nlive: decoder_threads=%d\n", width, height,
              fps, seconds, decoder_threads);
  std::printf("live: frames_written=%d\nlive: frames_late_written=%d\n", frames, late);
  std::printf("live: frames_received=%lld\nlive: frames_delivered=%lld\nlive: frames_dropped=%lld\n",
              static_cast<long long>(vs.received), static_cast<long long>(vs.delivered),
              static_cast<long long>(vs.dropped));
  std::printf("live: write_ms_p50=%.1f\nlive: write_ms_p95=%.1f\n", Percentile(write_ms, 50), Percentile(write_ms, 95));
  std::printf("live: video_latency_ms_p50=%.0f\nlive: video_latency_ms_p95=%.0f\nlive: video_latency_ms_max=%.0f\n",
              Percentile(video_latency_ms, 50), Percentile(video_latency_ms, 95), Percentile(video_latency_ms, 100));
  std::printf("live: telemetry_format=%s\nlive: fixes_sent=%d\nlive: fixes_received=%lld\n", format.c_str(),
              static_cast<int>(seconds * fix_hz), static_cast<long long>(ts.fixes));
  std::printf("live: fix_latency_ms_p50=%.2f\nlive: fix_latency_ms_p95=%.2f\nlive: fix_latency_ms_max=%.2f\n",
              Percentile(fix_latency_ms, 50), Percentile(fix_latency_ms, 95), Percentile(fix_latency_ms, 100));
  return 0;
}
