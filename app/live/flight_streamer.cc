#include "app/live/flight_streamer.h"

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <thread>
#include <vector>

#include "app/pipeline/input_summary.h"
#include "core/base/input_error.h"
#include "core/sources/frame_source.h"
#include "core/sources/video_streamer.h"
#include "gps_sync/gps_log.h"
#include "gps_sync/telemetry_sender.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// The true t_vg: the option, the simulator's truth, the SRT's video times, or 0.
double TrueTvg(const FlightStreamOptions& o, const GpsLog* log, std::string* source) {
  if (o.t_vg_s) {
    *source = "--t-vg";
    return *o.t_vg_s;
  }
  const fs::path scenario = fs::path(o.flight) / "truth" / "scenario.yaml";
  std::error_code ec;
  if (fs::is_regular_file(scenario, ec)) {
    try {
      const YAML::Node root = YAML::LoadFile(scenario.string());
      if (root["truth"] && root["truth"]["t_vg_flight_clock_s"]) {
        *source = scenario.string();
        return root["truth"]["t_vg_flight_clock_s"].as<double>();
      }
    } catch (const YAML::Exception& e) {
      throw InputError(scenario.string(), std::string("cannot read truth.t_vg_flight_clock_s: ") + e.what());
    }
  }
  if (log != nullptr) {
    std::vector<double> offsets;
    for (const GpsFix& f : log->fixes) {
      if (f.t_v_ns) offsets.push_back(NsToSeconds(f.t_g_ns - *f.t_v_ns));
    }
    if (!offsets.empty()) {
      *source = "the log's video times (median t_g - t_v of " + std::to_string(offsets.size()) + " fixes)";
      std::nth_element(offsets.begin(), offsets.begin() + offsets.size() / 2, offsets.end());
      return offsets[offsets.size() / 2];
    }
  }
  *source = "none known (0; give --t-vg)";
  LOG(WARNING) << o.flight << ": the true t_vg is not known (no truth/scenario.yaml, no video "
               << "times in the log); streaming with t_vg = 0 s (give --t-vg S)";
  return 0.0;
}

// The GPS log: --gps, else the flight's log with the most fixes.
GpsLog PickLog(const FlightStreamOptions& o, const AppConfig& config, std::string* path) {
  if (!o.gps.empty()) {
    *path = o.gps;
    return ReadGpsLog(o.gps, config.gps);
  }
  const InputSummary summary = SummariseInput(o.flight, config.camera.profile, config);
  const GpsSummary* best = nullptr;
  for (const GpsSummary& g : summary.gps) {
    if (!g.error.empty() || g.log.fixes.empty()) continue;
    if (best == nullptr || g.log.fixes.size() > best->log.fixes.size()) best = &g;
  }
  if (best == nullptr) {
    throw InputError(o.flight, "no GPS log with fixes to stream as telemetry (give one with --gps FILE, "
                               "or stream video only by leaving out --telemetry)");
  }
  *path = best->path;
  return best->log;
}

// True when flight time `t_s` (seconds after the first frame) is inside one of `outages`.
bool InOutage(const std::vector<FlightStreamOptions::Outage>& outages, double t_s) {
  for (const FlightStreamOptions::Outage& o : outages) {
    if (t_s >= o.start_s && t_s < o.start_s + o.duration_s) return true;
  }
  return false;
}

// Sleeps until `t` or *stop; false when stopping.
bool SleepUntil(Clock::time_point t, const std::atomic<bool>* stop) {
  while (Clock::now() < t) {
    if (stop != nullptr && *stop) return false;
    std::this_thread::sleep_for(std::min<Clock::duration>(t - Clock::now(), std::chrono::milliseconds(5)));
  }
  return stop == nullptr || !*stop;
}

}  // namespace

bool FlightStreamOptions::Check(std::string* reason) const {
  auto fail = [&](const std::string& text) {
    *reason = text;
    return false;
  };
  if (flight.empty()) return fail("flight: empty");
  if (video_url.empty() && telemetry_url.empty()) return fail("video, telemetry: give at least one URL");
  if (format != "nmea" && format != "mavlink") return fail("format: '" + format + "' is not nmea or mavlink");
  if (mavlink_version != 1 && mavlink_version != 2) return fail("mavlink_version: must be 1 or 2");
  if (!(speed >= 0.1 && speed <= 10.0)) return fail("speed: must be 0.1 .. 10");
  if (t_vg_s && !(std::fabs(*t_vg_s) <= 3600.0)) return fail("t_vg: must be within +-3600 s");
  if (!(lead_s >= 0.0)) return fail("lead_s: must be >= 0");
  if (!(max_late_s > 0.0)) return fail("max_late_s: must be > 0");
  if (max_frames < 0) return fail("max_frames: must be >= 0");
  if (bitrate_kbps < 0) return fail("bitrate_kbps: must be >= 0");
  for (const auto* list : {&video_outages, &telemetry_outages}) {
    for (const Outage& o : *list) {
      if (!(o.start_s >= 0.0) || !(o.duration_s > 0.0)) {
        return fail("outage: start must be >= 0 s and duration > 0 s");
      }
    }
  }
  return true;
}

std::string FlightStreamStats::BriefReport() const {
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "%lld/%lld frames sent (%dx%d, %.3f fps; %lld skipped as late, latest write %.3f s "
                "behind), %lld fixes sent, t_vg %.3f s (%s), %.1f s%s",
                static_cast<long long>(frames_sent), static_cast<long long>(frames), width, height, fps,
                static_cast<long long>(frames_late), max_lateness_s, static_cast<long long>(fixes_sent),
                t_vg_s, t_vg_source.c_str(), duration_s, stopped ? ", stopped" : "");
  std::string out = buf;
  if (frames_in_outage > 0 || fixes_in_outage > 0) {
    out += "; outages: " + std::to_string(frames_in_outage) + " frames and " + std::to_string(fixes_in_outage) +
           " fixes not sent";
  }
  if (!video_error.empty()) out += "; video: " + video_error;
  return out;
}

FlightStreamStats StreamFlight(const FlightStreamOptions& o, const AppConfig& config,
                               const std::atomic<bool>* stop) {
  std::string why;
  if (!o.Check(&why)) throw InputError(o.flight, "stream: " + why);
  FlightStreamStats stats;

  // Everything that can fail is opened before the clock starts.
  std::unique_ptr<FrameSource> frames;
  if (!o.video_url.empty()) {
    frames = OpenFrameSource(o.flight, config.frames);
  }
  std::optional<GpsLog> log;
  if (!o.telemetry_url.empty()) log = PickLog(o, config, &stats.gps_path);
  stats.t_vg_s = TrueTvg(o, log ? &*log : nullptr, &stats.t_vg_source);
  const DurationNs t_vg_ns = SecondsToNs(stats.t_vg_s);

  // The first frame fixes the video clock's origin (and the frame size for ffmpeg).
  Frame frame;
  bool have_frame = false;
  TimestampNs first_t_v = 0, last_t_v = 0;
  if (frames) {
    have_frame = frames->Next(&frame);
    if (!have_frame) throw InputError(o.flight, "no frame to stream");
    first_t_v = frame.t_v_ns;
    const FrameSourceInfo& info = frames->Info();
    last_t_v = std::max(first_t_v, info.last_t_v_ns);
    stats.frames = info.frame_count > 0 ? info.frame_count : 0;
    if (o.max_frames > 0 && (stats.frames == 0 || stats.frames > o.max_frames)) stats.frames = o.max_frames;
    stats.width = frame.image.cols & ~1;
    stats.height = frame.image.rows & ~1;
    stats.fps = info.nominal_fps > 0 ? info.nominal_fps : 30.0;
  } else if (log && !log->fixes.empty()) {
    first_t_v = log->fixes.front().t_g_ns - t_vg_ns;
    last_t_v = log->fixes.back().t_g_ns - t_vg_ns;
  }
  // The stream's origin on the video clock.
  TimestampNs s0 = first_t_v;
  if (log && !log->fixes.empty()) {
    s0 = std::min(s0, std::max(log->fixes.front().t_g_ns - t_vg_ns, first_t_v - SecondsToNs(o.lead_s)));
  }

  std::unique_ptr<FfmpegVideoStreamer> streamer;
  if (frames) {
    VideoStreamOptions v;
    v.url = o.video_url;
    v.width = stats.width;
    v.height = stats.height;
    v.fps = stats.fps * o.speed;
    v.bitrate_kbps = o.bitrate_kbps;
    streamer = std::make_unique<FfmpegVideoStreamer>(v);
  }
  std::unique_ptr<UdpTelemetrySender> sender;
  std::unique_ptr<TelemetryEncoder> encoder;
  if (log) {
    sender = std::make_unique<UdpTelemetrySender>(o.telemetry_url);
    TelemetryEncoderOptions e;
    e.format = o.format == "mavlink" ? TelemetryFormat::kMavlink : TelemetryFormat::kNmea;
    e.mavlink_version = o.mavlink_version;
    encoder = std::make_unique<TelemetryEncoder>(e);
  }

  // The common clock: steady for sleeping, system for the re-based fix times.
  const Clock::time_point start = Clock::now();
  const TimestampNs start_system_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  auto offset_of = [&](TimestampNs t_v) {  // stream time of a video instant, ns
    return static_cast<DurationNs>(std::llround(static_cast<double>(t_v - s0) / o.speed));
  };
  auto due = [&](TimestampNs t_v) { return start + std::chrono::nanoseconds(offset_of(t_v)); };
  LOG(INFO) << "stream: " << o.flight << ": t_vg " << stats.t_vg_s << " s (" << stats.t_vg_source << ")";

  // Telemetry on its own thread, video on this one.
  std::atomic<bool> video_done{false};
  std::thread telemetry;
  if (log) {
    telemetry = std::thread([&] {
      const TimestampNs lo = first_t_v - SecondsToNs(o.lead_s);
      const TimestampNs hi = last_t_v + kNsPerSecond;
      for (const GpsFix& fix : log->fixes) {
        const TimestampNs x = fix.t_g_ns - t_vg_ns;  // its video instant
        if (x < lo) continue;
        if (x > hi || (o.max_frames > 0 && video_done)) break;
        if (!SleepUntil(due(x), stop)) break;
        if (InOutage(o.telemetry_outages, NsToSeconds(x - first_t_v))) {
          ++stats.fixes_in_outage;
          continue;
        }
        GpsFix sent = fix;
        if (!o.keep_gps_time) sent.t_g_ns = start_system_ns + offset_of(x) + t_vg_ns;
        if (sender->Send(encoder->Encode(sent))) ++stats.fixes_sent;
      }
    });
  }
  if (frames) {
    int64_t index = 0;
    while (have_frame) {
      if (o.max_frames > 0 && index >= o.max_frames) break;
      if (!SleepUntil(due(frame.t_v_ns), stop)) {
        stats.stopped = true;
        break;
      }
      const double late = std::chrono::duration<double>(Clock::now() - due(frame.t_v_ns)).count();
      if (InOutage(o.video_outages, NsToSeconds(frame.t_v_ns - first_t_v))) {
        ++stats.frames_in_outage;
      } else if (late > o.max_late_s) {
        ++stats.frames_late;
      } else if (!streamer->Write(frame.image)) {
        stats.video_error = streamer->error();
        break;
      } else {
        ++stats.frames_sent;
        stats.max_lateness_s = std::max(stats.max_lateness_s, late);
      }
      ++index;
      have_frame = frames->Next(&frame);
    }
    if (stats.frames == 0 || stats.frames < index) stats.frames = index;
    if (!streamer->Close() && stats.video_error.empty() && !streamer->error().empty()) {
      stats.video_error = streamer->error();
    }
  }
  video_done = true;
  if (telemetry.joinable()) telemetry.join();
  if (stop != nullptr && *stop) stats.stopped = true;
  stats.duration_s = std::chrono::duration<double>(Clock::now() - start).count();
  return stats;
}

std::vector<FlightStreamOptions::Outage> ParseOutages(const std::string& flag,
                                                      const std::vector<std::string>& texts) {
  std::vector<FlightStreamOptions::Outage> out;
  for (const std::string& text : texts) {
    const size_t colon = text.find(':');
    FlightStreamOptions::Outage o;
    char* end = nullptr;
    bool ok = colon != std::string::npos;
    if (ok) {
      const std::string a = text.substr(0, colon), b = text.substr(colon + 1);
      o.start_s = std::strtod(a.c_str(), &end);
      ok = !a.empty() && *end == '\0';
      o.duration_s = std::strtod(b.c_str(), &end);
      ok = ok && !b.empty() && *end == '\0' && o.start_s >= 0 && o.duration_s > 0;
    }
    if (!ok) throw InputError(flag, "'" + text + "' is not START:DURATION in seconds (e.g. 20:5)");
    out.push_back(o);
  }
  return out;
}

}  // namespace orthofuse
