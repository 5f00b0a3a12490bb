#pragma once

#include <string>

#include "app/pipeline/app_config.h"

namespace orthofuse {

// `orthofuse slam INPUT --out DIR`: runs the feature SLAM alone over the input's frames and
// writes slam_keyframes.csv and slam_frames.csv (local SLAM frame: time,map,x,y,z,qw,qx,qy,qz),
// and slam_eval.json. When the input has a reference trajectory (an NPU dataset's
// trajectory.txt, a simulated flight's truth/poses.csv) it scores the largest map against it
// (ATE after Sim3 alignment, RPE over 1 s) and draws slam_ate_cumulative.png. --reverse
// plays the frames backwards (times in the outputs are the source's).
struct SlamArgs {
  std::string input;
  std::string out_dir;
  bool reverse = false;
  bool deterministic = false;
};
int RunSlam(const SlamArgs& args, const AppConfig& config);

}  // namespace orthofuse
