// `orthofuse merge`: sessions → one regional mosaic (plan, tile ranges, finish).
#include "app/merge_command.h"

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "blender/region_merge.h"
#include "core/base/exit_codes.h"
#include "core/base/input_error.h"
#include "core/base/io_error.h"

namespace orthofuse {

int RunMerge(const MergeArgs& args, const AppConfig& config) {
  const auto t0 = std::chrono::steady_clock::now();
  RegionMergeOptions options;
  options.num_bands = args.bands > 0 ? args.bands : std::min(config.blender.num_bands, 7);
  options.memory_budget_mb = args.memory_mb;
  options.coregister = !args.no_coregister;
  options.gain_matching = !args.no_gain;
  options.reference = args.reference;
  options.reregister = args.reregister;
  options.use_session_weights = !args.no_session_weights;
  options.gcp_file = args.gcp;
  int k = 0, n = 1;
  if (!args.tiles.empty()) ParseTileRange(args.tiles, &k, &n);
  if (args.finish && !args.tiles.empty()) throw InputError("--finish", "--finish and --tiles are separate steps");
  RegionMerger merger(args.out_dir, args.sessions, options);
  const RegionPlan& plan = merger.Plan();
  std::printf("merge: region %s: %zu sessions, EPSG:%d, level %d (%.3f m/px), %d bands, %s weights, %zu tiles\n",
              merger.region_dir().c_str(), plan.sessions.size(), plan.epsg, plan.level, merger.grid().GsdM(plan.level),
              plan.num_bands, plan.weights.c_str(), merger.Tiles().size());
  for (const RegionSession& s : plan.sessions) {
    std::printf("merge:   %s: %s; %s; gain %.3f %.3f %.3f", s.name.c_str(), s.registered_to.c_str(),
                s.region_from_session.BriefReport().c_str(), s.gain[2], s.gain[1], s.gain[0]);
    if (s.before_px >= 0) std::printf("; overlap %.2f px -> %.2f px (%d windows)", s.before_px, s.after_px, s.windows);
    std::printf("\n");
  }
  if (!plan.gcp_file.empty()) {
    std::printf("merge: pinned to %d ground control points of %s: %s, RMS residual %.3f m\n", plan.gcp_points,
                plan.gcp_file.c_str(), plan.gcp_correction.BriefReport().c_str(), plan.gcp_rms_m);
  }
  std::fflush(stdout);
  if (args.plan_only) return kExitOk;
  if (args.agreement) {
    const AgreementReport before = merger.MeasureAgreement(false), after = merger.MeasureAgreement(true);
    std::printf("merge: flights agree in their overlap to %s without co-registration, %s with it\n",
                before.BriefReport().c_str(), after.BriefReport().c_str());
    std::ofstream json(merger.region_dir() + "/agreement.json");
    json << "{\n  \"gsd_m\": " << merger.grid().GsdM(plan.level) << ",\n  \"before_median_px\": " << before.median_px
         << ",\n  \"before_p90_px\": " << before.p90_px << ",\n  \"after_median_px\": " << after.median_px
         << ",\n  \"after_p90_px\": " << after.p90_px << ",\n  \"windows\": " << after.windows
         << ",\n  \"pairs\": " << after.pairs << "\n}\n";
    json.flush();
    if (!json) throw IoError(merger.region_dir() + "/agreement.json", "write failed", errno);
  }
  if (!args.finish) {
    const TileRangeSummary s = merger.MergeRange(k, n);
    std::printf("merge: %s\n", s.BriefReport().c_str());
    std::fflush(stdout);
  }
  if (args.finish || args.tiles.empty()) {
    bool skipped = false;
    const std::string cog = merger.Finish(&skipped);
    std::printf("merge: %s (%s), VRT %s/mosaic.vrt\n", cog.c_str(), skipped ? "already current" : "written",
                merger.region_dir().c_str());
  }
  std::printf("merge: done in %.1f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return kExitOk;
}

}  // namespace orthofuse
