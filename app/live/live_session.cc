#include "app/live/live_session.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <thread>
#include <variant>

#include "core/base/input_error.h"
#include "core/base/io_error.h"
#include "core/geometry/camera_io.h"
#include "core/sources/arrival_stamp.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

TimestampNs SteadyNowNs() { return ArrivalStamp::Now().steady_ns; }

// Per-keyframe latency bookkeeping from the pipeline's events. Called from the pipeline's
// threads (serialised by the pipeline) and from the frame loop (Arrived), hence the mutex.
class LatencyRecorder {
 public:
  void Arrived(int64_t frame_index, TimestampNs arrival_steady_ns) {
    std::lock_guard<std::mutex> lock(mutex_);
    arrival_by_index_[frame_index] = arrival_steady_ns;
  }

  void operator()(const PipelineEvent& event) {
    const TimestampNs now = SteadyNowNs();
    std::lock_guard<std::mutex> lock(mutex_);
    if (const auto* f = std::get_if<FrameEvent>(&event)) {
      auto a = arrival_by_index_.find(f->frame_index);
      if (a == arrival_by_index_.end()) return;
      Times& t = by_t_v_[f->t_v_ns];
      t.arrival = a->second;
      t.pose = now;
      frame_to_pose_.push_back(1e-9 * static_cast<double>(now - a->second));
      arrival_by_index_.erase(a);
    } else if (const auto* fp = std::get_if<FootprintEvent>(&event)) {
      FinaliseFlush();
      if (!blended_.insert(fp->keyframe_id).second) return;  // a re-blend
      auto t = by_t_v_.find(fp->t_v_ns);
      if (t != by_t_v_.end()) waiting_.push_back(&t->second);
    } else if (std::holds_alternative<TileEvent>(event)) {
      for (Times* t : waiting_) flushing_.push_back(t);
      waiting_.clear();
      for (Times* t : flushing_) t->tiles = now;
    }
  }

  void Summarise(LiveResult* result) {
    std::lock_guard<std::mutex> lock(mutex_);
    FinaliseFlush();
    std::vector<double> pose, tiles;
    for (const auto& [t_v, t] : by_t_v_) {
      if (t.tiles_final == 0) continue;
      pose.push_back(1e-9 * static_cast<double>(t.pose - t.arrival));
      tiles.push_back(1e-9 * static_cast<double>(t.tiles_final - t.arrival));
    }
    result->frame_to_pose = LatencyStats::Of(frame_to_pose_);
    result->keyframe_to_pose = LatencyStats::Of(pose);
    result->keyframe_to_tiles = LatencyStats::Of(tiles);
  }

 private:
  struct Times {
    TimestampNs arrival = 0, pose = 0, tiles = 0, tiles_final = 0;
  };
  // The tiles written since the last footprint belong to the keyframes blended before them.
  void FinaliseFlush() {
    for (Times* t : flushing_) t->tiles_final = t->tiles;
    flushing_.clear();
  }

  std::mutex mutex_;
  std::map<int64_t, TimestampNs> arrival_by_index_;  // frames pushed, not yet tracked
  std::map<TimestampNs, Times> by_t_v_;              // frames tracked, by t_v (stable addresses)
  std::set<int64_t> blended_;                        // keyframe ids blended once
  std::vector<Times*> waiting_;                      // blended, no tile written since
  std::vector<Times*> flushing_;                     // in the tile flush under way
  std::vector<double> frame_to_pose_;
};

nlohmann::ordered_json LatencyJson(const LatencyStats& s) {
  return {{"count", s.count}, {"p50_s", s.p50_s}, {"p90_s", s.p90_s}, {"p95_s", s.p95_s},
          {"p99_s", s.p99_s}, {"max_s", s.max_s}};
}

void WriteLatencyJson(const LiveRequest& request, const LiveResult& r, const std::string& path) {
  nlohmann::ordered_json j;
  j["video"] = request.video_url;
  j["telemetry"] = request.telemetry_url;
  j["stop_reason"] = r.stop_reason;
  j["frames"] = {{"received", r.frames_received}, {"processed", r.frames_processed}, {"dropped", r.frames_dropped}};
  j["fixes"] = {{"received", r.telemetry.fixes}, {"pushed", r.fixes_pushed}, {"bad_crc", r.telemetry.bad_crc},
                {"issues", r.telemetry.issues}};
  j["video_reopens"] = std::max<int64_t>(0, r.video.opens - 1);
  j["georeferenced"] = r.pipeline.georeferenced;
  if (r.pipeline.georeferenced) j["t_vg_s"] = r.pipeline.georeference.t_vg_s;
  j["keyframes"] = r.pipeline.keyframes;
  j["keyframes_in_mosaic"] = r.pipeline.keyframes_in_mosaic;
  j["latency"] = {{"frame_arrival_to_pose", LatencyJson(r.frame_to_pose)},
                  {"keyframe_arrival_to_pose", LatencyJson(r.keyframe_to_pose)},
                  {"keyframe_arrival_to_tiles", LatencyJson(r.keyframe_to_tiles)}};
  j["wall_s"] = r.pipeline.wall_s;
  j["final_pass_s"] = r.pipeline.final_pass_s;
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << j.dump(2) << "\n";
    if (!out) throw IoError(tmp, "cannot write the latency record");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw IoError(path, "cannot write the latency record: " + ec.message());
}

}  // namespace

bool LiveRequest::Check(std::string* reason) const {
  if (video_url.empty()) return *reason = "--video: give the video source URL", false;
  if (telemetry_url.empty()) return *reason = "--telemetry: give the telemetry source URL", false;
  if (out_dir.empty()) return *reason = "--out: give the session folder", false;
  if (format != "auto" && format != "nmea" && format != "mavlink") {
    return *reason = "--format: '" + format + "' is not auto, nmea or mavlink", false;
  }
  if (!(max_seconds >= 0)) return *reason = "--seconds: must be >= 0", false;
  if (!(idle_stop_s >= 0)) return *reason = "--idle-stop: must be >= 0", false;
  if (!(gsd_m >= 0)) return *reason = "--gsd: must be >= 0", false;
  return true;
}

LatencyStats LatencyStats::Of(std::vector<double> s) {
  LatencyStats r;
  r.count = static_cast<int64_t>(s.size());
  if (s.empty()) return r;
  std::sort(s.begin(), s.end());
  // Nearest rank.
  const auto at = [&](double p) {
    const size_t k = static_cast<size_t>(std::ceil(p * static_cast<double>(s.size())));
    return s[std::min(s.size() - 1, k == 0 ? 0 : k - 1)];
  };
  r.p50_s = at(0.50);
  r.p90_s = at(0.90);
  r.p95_s = at(0.95);
  r.p99_s = at(0.99);
  r.max_s = s.back();
  return r;
}

std::string LatencyStats::BriefReport() const {
  if (count == 0) return "none";
  char text[160];
  std::snprintf(text, sizeof(text), "p50 %.0f ms, p95 %.0f ms, p99 %.0f ms, max %.0f ms (%lld)", 1e3 * p50_s,
                1e3 * p95_s, 1e3 * p99_s, 1e3 * max_s, static_cast<long long>(count));
  return text;
}

LiveResult RunLiveSession(const LiveRequest& request, const AppConfig& config, PipelineListener listener,
                          const std::atomic<bool>* stop) {
  std::string why;
  if (!request.Check(&why)) throw InputError("live", why);
  const std::string profile = request.camera.empty() ? config.camera.profile : request.camera;
  if (profile.empty()) {
    throw InputError("live", "--camera: a live stream carries no camera model: give a profile name or a camera YAML");
  }
  const Camera camera = LoadCameraYaml(ResolveCameraProfile(profile));
  {
    std::error_code ec;
    if (fs::exists(request.out_dir, ec) && !fs::is_empty(request.out_dir, ec) && !request.force) {
      throw InputError(request.out_dir, "the session folder is not empty (use --force to write into it)");
    }
    fs::create_directories(request.out_dir, ec);
    if (ec) throw IoError(request.out_dir, "cannot create the session folder: " + ec.message());
  }

  TelemetrySourceOptions telemetry_options;
  ParseTelemetryFormat(request.format, &telemetry_options.decoder.format);  // checked above
  std::unique_ptr<TelemetrySource> telemetry = OpenTelemetrySource(request.telemetry_url, telemetry_options);
  LiveVideoOptions video_options;
  video_options.realtime = request.realtime;
  video_options.open_timeout_ms = request.open_timeout_ms;
  video_options.read_timeout_ms = request.read_timeout_ms;
  LiveFrameSource video(request.video_url, video_options,
                        request.pts_clock ? LiveFrameClock::kPtsAnchored : LiveFrameClock::kArrival);

  LatencyRecorder latency;
  std::unique_ptr<MappingPipeline> pipeline;
  std::mutex pipeline_mutex;  // guards `pipeline` creation and the fixes held before it
  std::vector<GpsFix> held;
  int64_t fixes_pushed = 0;
  telemetry->Start([&](const TelemetryFix& f) {
    std::lock_guard<std::mutex> lock(pipeline_mutex);
    ++fixes_pushed;
    if (pipeline) {
      pipeline->PushGpsFix(f.fix);
    } else {
      held.push_back(f.fix);
    }
  });

  // The watcher: ends the frame loop (LiveFrameSource::Stop wakes a waiting Next()).
  LiveResult result;
  std::mutex watch_mutex;
  std::condition_variable watch_cv;
  bool loop_done = false;
  std::string stop_reason = "video ended";
  std::thread watcher([&] {
    const auto start = std::chrono::steady_clock::now();
    int64_t last_received = 0;
    auto last_change = start;
    std::unique_lock<std::mutex> lock(watch_mutex);
    while (!loop_done) {
      watch_cv.wait_for(lock, std::chrono::milliseconds(50));
      if (loop_done) break;
      const auto now = std::chrono::steady_clock::now();
      const int64_t received = video.live().stats().received;
      if (received != last_received) last_received = received, last_change = now;
      std::string reason;
      if (stop != nullptr && stop->load()) {
        reason = "signal";
      } else if (request.max_seconds > 0 && now - start >= std::chrono::duration<double>(request.max_seconds)) {
        reason = "max-seconds";
      } else if (request.idle_stop_s > 0 && last_received > 0 &&
                 now - last_change >= std::chrono::duration<double>(request.idle_stop_s)) {
        reason = "video idle";
      }
      if (!reason.empty()) {
        stop_reason = reason;
        video.Stop();
        break;
      }
    }
  });

  std::exception_ptr error;
  try {
    Frame frame;
    while (video.Next(&frame)) {
      if (!pipeline) {
        PipelineSetup setup;
        setup.mode = PipelineSetup::Mode::kVideo;
        setup.camera = camera.width() == frame.image.cols && camera.height() == frame.image.rows
                           ? camera
                           : camera.Scaled(frame.image.cols, frame.image.rows);
        setup.out_dir = request.out_dir;
        setup.gsd_m = request.gsd_m;
        setup.total_frames = -1;
        setup.progress_every_frames = 100;
        auto p = std::make_unique<MappingPipeline>(config, setup);
        p->AddListener([&](const PipelineEvent& e) {
          latency(e);
          listener(e);
        });
        std::lock_guard<std::mutex> lock(pipeline_mutex);
        for (const GpsFix& f : held) p->PushGpsFix(f);
        held.clear();
        pipeline = std::move(p);
      }
      latency.Arrived(frame.index, video.last().arrival.steady_ns);
      ++result.frames_processed;
      if (!pipeline->PushFrame(frame)) break;
    }
  } catch (...) {
    error = std::current_exception();
  }
  {
    std::lock_guard<std::mutex> lock(watch_mutex);
    loop_done = true;
  }
  watch_cv.notify_all();
  watcher.join();
  video.Stop();
  telemetry->Stop();
  result.stop_reason = stop_reason;
  result.video = video.live().stats();
  result.telemetry = telemetry->stats();
  {
    std::lock_guard<std::mutex> lock(pipeline_mutex);
    result.fixes_pushed = fixes_pushed;
  }
  result.frames_received = result.video.received;
  result.frames_dropped = result.video.dropped;
  if (error) std::rethrow_exception(error);
  if (!pipeline) {
    throw InputError(request.video_url, "no frame arrived from the video source (" + result.video.BriefReport() +
                                            (result.video.last_error.empty() ? "" : "; " + result.video.last_error) +
                                            ")");
  }
  result.pipeline = pipeline->Finish();
  latency.Summarise(&result);
  result.latency_json = (fs::path(request.out_dir) / "latency.json").string();
  WriteLatencyJson(request, result, result.latency_json);
  return result;
}

}  // namespace orthofuse
