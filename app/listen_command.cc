#include "app/listen_command.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <deque>
#include <iostream>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "core/base/input_error.h"
#include "core/sources/live_video_source.h"
#include "gps_sync/telemetry_source.h"

namespace orthofuse {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void OnListenSignal(int) { g_stop = true; }

using Clock = std::chrono::steady_clock;

// The fixes of the last seconds, for rates and the t_g − arrival median.
struct FixWindow {
  std::mutex mutex;
  std::deque<TelemetryFix> fixes;  // the last 10 s
  void Add(const TelemetryFix& f) {
    std::lock_guard<std::mutex> lock(mutex);
    fixes.push_back(f);
    while (!fixes.empty() && f.arrival.steady_ns - fixes.front().arrival.steady_ns > 10 * kNsPerSecond) {
      fixes.pop_front();
    }
  }
};

}  // namespace

int RunListen(const ListenArgs& args) {
  if (args.video_url.empty() && args.telemetry_url.empty()) {
    throw InputError("listen", "give --video URL and/or --telemetry URL");
  }
  if (!(args.seconds >= 0.0)) throw InputError("--seconds", "must be >= 0");
  g_stop = false;
  struct sigaction action {};
  action.sa_handler = OnListenSignal;
  sigemptyset(&action.sa_mask);
  struct sigaction old_int {}, old_term {};
  ::sigaction(SIGINT, &action, &old_int);
  ::sigaction(SIGTERM, &action, &old_term);

  std::unique_ptr<TelemetrySource> telemetry;
  FixWindow window;
  if (!args.telemetry_url.empty()) {
    TelemetrySourceOptions options;
    if (!ParseTelemetryFormat(args.format, &options.decoder.format)) {
      throw InputError("--format", "'" + args.format + "' is not auto, nmea or mavlink");
    }
    telemetry = OpenTelemetrySource(args.telemetry_url, options);
    telemetry->Start([&](const TelemetryFix& f) { window.Add(f); });
  }
  std::unique_ptr<LiveVideoSource> video;
  std::mutex frame_mutex;
  LiveFrame last_frame;
  std::vector<TimestampNs> frame_arrivals;  // steady ns, the last 2 s
  std::thread consumer;
  if (!args.video_url.empty()) {
    LiveVideoOptions options;
    options.realtime = args.realtime;
    video = std::make_unique<LiveVideoSource>(args.video_url, options);
    video->Start();
    consumer = std::thread([&] {
      while (!g_stop && !video->ended()) {
        LiveFrame f;
        if (!video->Next(&f, 200)) continue;
        std::lock_guard<std::mutex> lock(frame_mutex);
        frame_arrivals.push_back(f.arrival.steady_ns);
        last_frame = std::move(f);
      }
    });
  }
  std::cout << "listen: video " << (args.video_url.empty() ? "(none)" : args.video_url) << ", telemetry "
            << (args.telemetry_url.empty() ? "(none)" : args.telemetry_url) << "; Ctrl-C stops\n"
            << std::flush;
  const auto start = Clock::now();
  auto next = start + std::chrono::seconds(1);
  while (!g_stop) {
    std::this_thread::sleep_until(std::min(next, start + std::chrono::duration_cast<Clock::duration>(
                                                              std::chrono::duration<double>(args.seconds > 0 ? args.seconds : 1e9))));
    const double t = std::chrono::duration<double>(Clock::now() - start).count();
    if (args.seconds > 0 && t >= args.seconds) break;
    if (Clock::now() < next) continue;
    next += std::chrono::seconds(1);
    char line[512];
    std::string out = "listen: " + std::to_string(static_cast<int>(t + 0.5)) + " s";
    if (video) {
      const TimestampNs now = ArrivalStamp::Now().steady_ns;
      std::lock_guard<std::mutex> lock(frame_mutex);
      frame_arrivals.erase(std::remove_if(frame_arrivals.begin(), frame_arrivals.end(),
                                          [&](TimestampNs a) { return now - a > 2 * kNsPerSecond; }),
                           frame_arrivals.end());
      const LiveVideoStats s = video->stats();
      std::snprintf(line, sizeof(line), " | video %s %.1f fps %dx%d, %lld frames, %lld dropped, %lld opens",
                    s.open ? "open" : "closed", frame_arrivals.size() / 2.0, s.width, s.height,
                    static_cast<long long>(s.received), static_cast<long long>(s.dropped),
                    static_cast<long long>(s.opens));
      out += line;
      if (last_frame.pts_ns) {
        std::snprintf(line, sizeof(line), ", pts %.3f s", NsToSeconds(*last_frame.pts_ns));
        out += line;
      }
    }
    if (telemetry) {
      const TelemetryStats s = telemetry->stats();
      std::lock_guard<std::mutex> lock(window.mutex);
      const TimestampNs now = ArrivalStamp::Now().steady_ns;
      int recent = 0;
      std::vector<double> offsets;
      for (const TelemetryFix& f : window.fixes) {
        if (now - f.arrival.steady_ns <= 2 * kNsPerSecond) ++recent;
        offsets.push_back(NsToSeconds(f.fix.t_g_ns - f.arrival.system_ns));
      }
      std::snprintf(line, sizeof(line), " | telemetry %s %.1f fixes/s, %lld fixes, %lld rejected",
                    ToString(s.format), recent / 2.0, static_cast<long long>(s.fixes),
                    static_cast<long long>(s.issues));
      out += line;
      if (!window.fixes.empty()) {
        const GpsFix& f = window.fixes.back().fix;
        std::nth_element(offsets.begin(), offsets.begin() + offsets.size() / 2, offsets.end());
        std::snprintf(line, sizeof(line), ", last %.7f %.7f %.1f m, %.1f s ago, t_g - arrival %+.3f s",
                      f.lat_deg, f.lon_deg, f.alt_m, s.last_fix_age_s ? *s.last_fix_age_s : 0.0,
                      offsets[offsets.size() / 2]);
        out += line;
      }
    }
    std::cout << out << "\n" << std::flush;
  }
  g_stop = true;
  if (consumer.joinable()) consumer.join();
  bool ok = true;
  if (video) {
    video->Stop();
    const LiveVideoStats s = video->stats();
    std::cout << "listen: " << s.BriefReport() << "\n";
    ok = ok && s.received > 0;
    if (!args.snapshot.empty()) {
      std::lock_guard<std::mutex> lock(frame_mutex);
      if (last_frame.image.empty()) {
        std::cout << "listen: no frame to write to " << args.snapshot << "\n";
      } else if (!cv::imwrite(args.snapshot, last_frame.image)) {
        std::cout << "listen: cannot write " << args.snapshot << "\n";
      } else {
        std::cout << "listen: wrote the last frame to " << args.snapshot << "\n";
      }
    }
  }
  if (telemetry) {
    telemetry->Stop();
    const TelemetryStats s = telemetry->stats();
    std::cout << "listen: " << s.BriefReport() << "\n";
    if (!s.last_issue.empty()) std::cout << "listen: last rejected: " << s.last_issue << "\n";
    ok = ok && s.fixes > 0;
  }
  ::sigaction(SIGINT, &old_int, nullptr);
  ::sigaction(SIGTERM, &old_term, nullptr);
  return ok ? 0 : 1;
}

}  // namespace orthofuse
