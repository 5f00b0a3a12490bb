#pragma once

#include <string>

namespace orthofuse {

// `orthofuse report SESSION`: writes SESSION/report.html, index.html (the map viewer),
// report/*.png, assets/ and the report's sections of stats.json (app/report/report.h), and
// prints where they are. Returns the exit code; throws InputError for an unreadable session.
struct ReportArgs {
  std::string session_dir;  // the session folder
};
int RunReport(const ReportArgs& args);

// The report after `export --xyz-...` (the viewer then uses the web tiles): WriteReport on the
// session, one line saying where it is; a failure is printed as a warning (the session's other
// files stay), never thrown. (`run` gets its report from MappingPipeline::Finish.)
void WriteReportAfterExport(const std::string& session_dir);

// `orthofuse serve SESSION|DIR [--port N] [--bind ADDR]`: serves a session (or a folder of
// sessions) over HTTP (app/report/session_server.h) until SIGINT or SIGTERM (or for
// `seconds` when > 0). Returns the exit code; throws InputError when it cannot listen.
struct ServeArgs {
  std::string root;              // session folder or folder of sessions
  int port = 8000;               // 0 = any free port
  std::string bind = "127.0.0.1";  // loopback by default
  double seconds = 0;            // stop after this long (0: run until interrupted)
};
int RunServe(const ServeArgs& args);

}  // namespace orthofuse
