#pragma once
// The photo-folder path of `orthofuse run` (issue 22): every photo's features → PhotoAligner
// (self-calibrating BA, robust georeference from the EXIF fixes) → PhotoSelection (take-off
// and landing, blurred, badly exposed, too oblique, unaligned photos left out, with reasons)
// → ground model from the aligned points → one blend per photo, read again from disk (the
// decoding of the next photo overlaps the blending of this one), nothing kept for re-blends:
// the poses are final. Writes tiles/ + mosaic.vrt, keyframes.csv, camera.yaml (the calibrated
// camera, loadable with --camera) and photos.csv (per photo: aligned, group, in the mosaic or
// why not, GPS residual and weight).
#include <map>
#include <string>

#include "app/input_summary.h"
#include "app/run_command.h"
#include "gps_sync/geodesy.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// Figures of a photo run, for the session's stats.json.
struct PhotoRunStats {
  int photos_read = 0;
  int photos_aligned = 0;
  int photos_in_mosaic = 0;
  std::map<std::string, int> left_out;  // reason → count
  std::string camera_text;              // the calibrated camera, one line
  std::string camera_rule;              // where its start came from (profile, EXIF rule)
  double reprojection_rms_px = 0;       // photo pixels, after self-calibration
  double gps_residual_rms_m = 0;        // aligned centres vs their fixes (all aligned)
  double gps_inlier_rms_m = 0;          // over the fixes the robust georeference kept
  double median_neighbour_shift_px = -1;  // with check_alignment; -1 when not measured
  double align_s = 0, blend_s = 0, total_s = 0;
  double peak_rss_mb = 0;
  double gsd_m = 0;
  int level = 0;
};

// Runs the photo path; `log` holds the photos' EXIF fixes (source_name = the file). Returns
// the exit status (0 when something was blended). Throws InputError on bad input.
int RunPhotoFolder(const RunArgs& args, const AppConfig& config, const InputSummary& summary, const GpsLog& log,
                   const LocalEnu& enu, int epsg, PhotoRunStats* stats);

}  // namespace orthofuse
