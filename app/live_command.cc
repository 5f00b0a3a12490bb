// `orthofuse live`: the command line's side of a live session — signals in, console lines out.
#include "app/live_command.h"

#include <atomic>
#include <csignal>
#include <cstdio>

#include "app/console_events.h"
#include "core/base/exit_codes.h"

namespace orthofuse {
namespace {

std::atomic<bool> g_live_stop{false};

// The first signal asks for a clean finish; the second (SA_RESETHAND) kills as usual.
extern "C" void OnLiveStopSignal(int) { g_live_stop = true; }

class SignalGuard {
 public:
  SignalGuard() {
    struct sigaction action {};
    action.sa_handler = OnLiveStopSignal;
    action.sa_flags = SA_RESETHAND;
    sigemptyset(&action.sa_mask);
    ::sigaction(SIGINT, &action, &old_int_);
    ::sigaction(SIGTERM, &action, &old_term_);
  }
  ~SignalGuard() {
    ::sigaction(SIGINT, &old_int_, nullptr);
    ::sigaction(SIGTERM, &old_term_, nullptr);
  }

 private:
  struct sigaction old_int_ {}, old_term_ {};
};

}  // namespace

int RunLive(const LiveRequest& request, const AppConfig& config) {
  g_live_stop = false;
  SignalGuard guard;
  std::printf("live: video %s, telemetry %s (%s) -> %s; Ctrl-C finishes the session\n", request.video_url.c_str(),
              request.telemetry_url.c_str(), request.format.c_str(), request.out_dir.c_str());
  std::fflush(stdout);
  ConsoleEvents console("live");
  const LiveResult result = RunLiveSession(request, config, [&](const PipelineEvent& e) { console(e); }, &g_live_stop);
  const PipelineResult& r = result.pipeline;
  std::printf("live: stopped (%s); %s\n", result.stop_reason.c_str(), result.video.BriefReport().c_str());
  std::printf("live: %s\n", result.telemetry.BriefReport().c_str());
  if (!r.slam_report.empty()) std::printf("live: %s\n", r.slam_report.c_str());
  if (!r.backend_report.empty()) std::printf("%s\n", r.backend_report.c_str());
  std::printf("live: frames %lld received, %lld processed, %lld dropped; %lld keyframes, %lld in the mosaic\n",
              static_cast<long long>(result.frames_received), static_cast<long long>(result.frames_processed),
              static_cast<long long>(result.frames_dropped), static_cast<long long>(r.keyframes),
              static_cast<long long>(r.keyframes_in_mosaic));
  std::printf("live: latency frame arrival -> pose: %s\n", result.frame_to_pose.BriefReport().c_str());
  std::printf("live: latency keyframe arrival -> pose: %s\n", result.keyframe_to_pose.BriefReport().c_str());
  std::printf("live: latency keyframe arrival -> tiles on disk: %s\n", result.keyframe_to_tiles.BriefReport().c_str());
  std::printf("live: final pass %.1f s; latency record %s\n", r.final_pass_s, result.latency_json.c_str());
  if (!r.georeferenced) {
    std::printf("live: could not georeference the map: %s\n", r.no_georeference_reason.c_str());
    return kExitNoGeoreference;
  }
  if (r.keyframes_in_mosaic == 0) {
    std::printf("live: no keyframe could be blended; session in %s holds keyframes.csv and sync.json\n",
                request.out_dir.c_str());
    return kExitNoMosaic;
  }
  std::printf("live: session in %s (mosaic.vrt, tiles/, keyframes.csv, sync.json, latency.json)\n",
              request.out_dir.c_str());
  return kExitOk;
}

}  // namespace orthofuse
