#include "app/stream_command.h"

#include <csignal>
#include <cstdlib>
#include <iostream>

#include "core/input_error.h"

namespace orthofuse {
namespace {

std::atomic<bool> g_stop{false};

extern "C" void OnStopSignal(int) { g_stop = true; }

}  // namespace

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
