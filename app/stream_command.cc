#include "app/stream_command.h"

#include <csignal>
#include <cstdlib>
#include <iostream>

#include "core/base/input_error.h"

namespace orthofuse {
namespace {

std::atomic<bool> g_stop{false};

extern "C" void OnStopSignal(int) { g_stop = true; }

}  // namespace

int RunStream(const StreamArgs& args, const AppConfig& config) {
  g_stop = false;
  struct sigaction action {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  struct sigaction old_int {}, old_term {};
  ::sigaction(SIGINT, &action, &old_int);
  ::sigaction(SIGTERM, &action, &old_term);
  const FlightStreamOptions& o = args.options;
  std::cout << "stream: " << o.flight << " -> video " << (o.video_url.empty() ? "(none)" : o.video_url)
            << ", telemetry " << (o.telemetry_url.empty() ? "(none)" : o.telemetry_url + " (" + o.format + ")")
            << ", speed " << o.speed << "x; Ctrl-C stops\n"
            << std::flush;
  FlightStreamStats stats;
  try {
    stats = StreamFlight(o, config, &g_stop);
  } catch (...) {
    ::sigaction(SIGINT, &old_int, nullptr);
    ::sigaction(SIGTERM, &old_term, nullptr);
    throw;
  }
  ::sigaction(SIGINT, &old_int, nullptr);
  ::sigaction(SIGTERM, &old_term, nullptr);
  std::cout << "stream: " << stats.BriefReport() << "\n";
  if (!stats.gps_path.empty()) std::cout << "stream: telemetry from " << stats.gps_path << "\n";
  return stats.video_error.empty() ? 0 : 1;
}

}  // namespace orthofuse
