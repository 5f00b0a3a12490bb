// `orthofuse run`: the command line's side of a replay — options in, console lines out.
#include "app/run_command.h"

#include <cstdio>

#include "app/console_events.h"
#include "core/base/exit_codes.h"

namespace orthofuse {

int RunRun(const ReplayRequest& request, const AppConfig& config) {
  ConsoleEvents console("run");
  const ReplayResult result = ReplayFlight(request, config, [&](const PipelineEvent& e) { console(e); });
  const PipelineResult& r = result.pipeline;
  if (!r.slam_report.empty()) std::printf("run: %s\n", r.slam_report.c_str());
  if (!r.backend_report.empty()) std::printf("%s\n", r.backend_report.c_str());
  const char* unit = result.photos ? "photos" : "frames";
  std::printf("run: %lld %s in %.1f s (%.1f %s/s end to end), %lld keyframes in the mosaic\n",
              static_cast<long long>(r.frames), unit, r.wall_s, r.frames / std::max(1e-9, r.wall_s), unit,
              static_cast<long long>(r.keyframes_in_mosaic));
  if (!r.georeferenced) {
    std::printf("run: could not georeference the map: %s\n"
                "run: session in %s holds keyframes.csv (empty: no georeference) and sync.json (every estimate and why it "
                "failed); no mosaic\n",
                r.no_georeference_reason.c_str(), request.out_dir.c_str());
    return kExitNoGeoreference;
  }
  if (r.keyframes_in_mosaic == 0) {
    std::printf("run: no keyframe could be blended (see 'rejected' above); session in %s holds keyframes.csv and "
                "sync.json\n",
                request.out_dir.c_str());
    return kExitNoMosaic;
  }
  std::printf("run: session in %s (mosaic.vrt, tiles/, keyframes.csv, sync.json)\n", request.out_dir.c_str());
  return kExitOk;
}

}  // namespace orthofuse
