#pragma once

#include <string>
#include <vector>

#include "app/pipeline/app_config.h"

namespace orthofuse {

// `orthofuse merge SESSION... --out REGION`: many flights into one regional mosaic on the same
// tile grid (blender/region_merge.h). Every step is idempotent and skips finished work:
//   merge S1 S2 S3 --out R                 plan (co-registration, gains) + every tile + finish
//   merge S1 S2 S3 --out R --plan-only     the plan alone (REGION/region.json)
//   merge S1 S2 S3 --out R --tiles K/N     the K-th of N tile ranges (0 <= K < N), e.g. one
//                                          Slurm array task or Kubernetes Indexed Job pod each
//   merge --out R --finish                 mosaic.vrt + mosaic.tif (COG with overviews)
//   merge S4 --out R                       adds S4: re-merges only the tiles it touches
struct MergeArgs {
  std::vector<std::string> sessions;
  std::string out_dir;
  std::string tiles;          // "K/N"; "" = all
  bool finish = false;        // only the finish step
  bool plan_only = false;
  std::string reference;      // session that keeps its georeference ("" = the first)
  bool no_coregister = false;
  bool no_gain = false;
  bool reregister = false;
  bool agreement = false;     // measure the flights' disagreement before/after (agreement.json)
  bool no_session_weights = false;  // blend by coverage distance even when sessions wrote weights
  int bands = 0;              // 0 = config blender.num_bands
  int memory_mb = 256;
  std::string gcp;            // gcp_list.txt (OpenDroneMap format, points picked in session mosaics)
};
int RunMerge(const MergeArgs& args, const AppConfig& config);

}  // namespace orthofuse
