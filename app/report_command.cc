// `orthofuse report` and `orthofuse serve`.
#include "app/report_command.h"

#include <pthread.h>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <ctime>

#include "app/report/report.h"
#include "app/report/session_server.h"

namespace orthofuse {

int RunReport(const ReportArgs& args) {
  const ReportSummary r = WriteReport(args.session_dir);
  std::printf("report: %s (%zu sections, %d charts)\nreport: map viewer %s\nreport: figures in %s\n",
              r.report_path.c_str(), r.sections.size(), r.charts, r.viewer_path.c_str(), r.stats_path.c_str());
  if (!r.missing.empty()) {
    std::printf("report: not in the session:");
    for (const std::string& m : r.missing) std::printf(" %s", m.c_str());
    std::printf("\n");
  }
  return 0;
}

void WriteReportAfterExport(const std::string& session_dir) {
  try {
    const ReportSummary r = WriteReport(session_dir);
    std::printf("export: report %s (%zu sections, %d charts), map viewer %s\n", r.report_path.c_str(), r.sections.size(),
                r.charts, r.viewer_path.c_str());
  } catch (const std::exception& e) {
    std::printf("export: warning: no report: %s\n", e.what());
  }
  std::fflush(stdout);
}

int RunServe(const ServeArgs& args) {
  // SIGINT/SIGTERM are blocked here (the server's threads inherit the mask) and awaited
  // with sigwait/sigtimedwait below: no handler, no polling.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  SessionServerOptions options;
  options.root = args.root;
  options.port = args.port;
  options.bind = args.bind;
  SessionServer server(options);
  const int port = server.Start();
  std::printf("serve: %s on http://%s:%d/ (index.html: the map, report.html: the report); Ctrl-C stops\n",
              args.root.c_str(), args.bind.c_str(), port);
  std::fflush(stdout);
  if (args.seconds > 0) {
    timespec timeout{static_cast<time_t>(args.seconds), static_cast<long>((args.seconds - static_cast<time_t>(args.seconds)) * 1e9)};
    sigtimedwait(&signals, nullptr, &timeout);
  } else {
    int sig = 0;
    sigwait(&signals, &sig);
  }
  server.Stop();
  std::printf("serve: stopped\n");
  return 0;
}

}  // namespace orthofuse
