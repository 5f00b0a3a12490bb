#include <iostream>

#include "app/commands.h"

namespace orthofuse {

int RunConfig(const ConfigArgs& args) {
  const AppConfig config = args.file.empty() ? DefaultAppConfig() : LoadAppConfig(args.file);
  std::cout << config.source << ": valid\n"
            << "  frames: stride " << config.frames.stride << ", window [" << config.frames.start_s
            << ", " << (config.frames.end_s > 0 ? std::to_string(config.frames.end_s) : "end")
            << "] s, max_frames " << config.frames.max_frames << "\n"
            << "  map:    crs " << config.map.crs << "\n"
            << "  camera: profile "
            << (config.camera.profile.empty() ? "(from the input)" : config.camera.profile)
            << "\n"
            << "  blender: " << config.blender.num_bands << " bands, memory budget "
            << config.blender.memory_budget_mb << " MiB, gain compensation "
            << (config.blender.gain.enabled ? "on" : "off") << ", view angle clip "
            << config.blender.ortho.max_view_angle_deg << " deg\n"
            << "  pipeline: blend after " << config.pipeline.settle_keyframes << " keyframes settled, keyframes overlapping more than "
            << config.pipeline.max_keyframe_overlap << " left out, ground cells " << config.pipeline.ground_cell_m << " m (run)\n"
            << "  sync:   t_vg searched over +-" << config.sync.search_window_s << " s, fixes without accuracy "
            << config.sync.default_hacc_m << " m / " << config.sync.default_vacc_m << " m, outlier gate "
            << config.sync.outlier_gate_m << " m, nadir prior ";
  if (config.sync.nadir_sigma_deg > 0) {
    std::cout << config.sync.nadir_sigma_deg << " deg per keyframe\n";
  } else {
    std::cout << "off\n";
  }
  return 0;
}

}  // namespace orthofuse
