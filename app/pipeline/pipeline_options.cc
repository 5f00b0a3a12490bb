#include "app/pipeline/pipeline_options.h"

namespace orthofuse {
namespace {

bool Fail(std::string* reason, const std::string& text) {
  *reason = text;
  return false;
}

}  // namespace

bool PipelineOptions::Check(std::string* reason) const {
  if (settle_keyframes < 0) return Fail(reason, "settle_keyframes: must be >= 0");
  if (update_batch_keyframes < 1) return Fail(reason, "update_batch_keyframes: must be >= 1");
  if (!(repose_px > 0)) return Fail(reason, "repose_px: must be > 0");
  if (!(live_reblend_px > 0)) return Fail(reason, "live_reblend_px: must be > 0");
  if (!(final_reblend_px > 0)) return Fail(reason, "final_reblend_px: must be > 0");
  if (!(max_keyframe_overlap > 0 && max_keyframe_overlap <= 1)) {
    return Fail(reason, "max_keyframe_overlap: must be in (0, 1]");
  }
  if (!(central_window > 0 && central_window <= 1)) return Fail(reason, "central_window: must be in (0, 1]");
  if (!(coverage_cell_px > 0)) return Fail(reason, "coverage_cell_px: must be > 0");
  if (!(ground_cell_m > 0)) return Fail(reason, "ground_cell_m: must be > 0");
  if (!(ground_inlier_threshold_m > 0)) return Fail(reason, "ground_inlier_threshold_m: must be > 0");
  if (keyframe_queue < 1) return Fail(reason, "keyframe_queue: must be >= 1");
  return true;
}

void LoadPipelineOptions(const ConfigNode& section, PipelineOptions* options) {
  section.Get("settle_keyframes", &options->settle_keyframes);
  section.Get("update_batch_keyframes", &options->update_batch_keyframes);
  section.Get("repose_px", &options->repose_px);
  section.Get("live_reblend_px", &options->live_reblend_px);
  section.Get("final_reblend_px", &options->final_reblend_px);
  section.Get("max_keyframe_overlap", &options->max_keyframe_overlap);
  section.Get("central_window", &options->central_window);
  section.Get("coverage_cell_px", &options->coverage_cell_px);
  section.Get("ground_cell_m", &options->ground_cell_m);
  section.Get("ground_inlier_threshold_m", &options->ground_inlier_threshold_m);
  section.Get("keyframe_queue", &options->keyframe_queue);
  section.Validate(*options);
}

}  // namespace orthofuse
