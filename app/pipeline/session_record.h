#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "app/pipeline/events.h"
#include "core/geometry/camera.h"

namespace orthofuse {

struct PipelineResult;

// Listens to a MappingPipeline's events and writes the session folder's record of the run
// beside the mosaic, for the report, the viewer and scripts:
//   frames.csv          index,t_v_s,state,map_id: every frame pushed, its tracking state
//   footprints.geojson  RFC 7946 FeatureCollection (WGS84 lon/lat): each blended keyframe's
//                       ground footprint as a Polygon, properties id, t_v_s, order, map_id
//   camera.yaml         the camera the frames were taken with (a profile `--camera` reads)
//   stats.json          counts, the georeference, stage timings, frame rate and warnings
// The pipeline owns one and calls OnEvent from its (serialised) event dispatch; Write* are
// called from Finish. Not thread-safe on its own.
class SessionRecord {
 public:
  void OnEvent(const PipelineEvent& event);

  // Throw IoError naming the file when it cannot be written (each file is written to a
  // temporary name and renamed, so a reader never sees half a file).
  void WriteFramesCsv(const std::string& path) const;
  void WriteFootprints(const std::string& path) const;
  static void WriteCamera(const Camera& camera, const std::string& path);
  void WriteStats(const PipelineResult& result, const std::string& path) const;

  int64_t frames() const { return static_cast<int64_t>(frames_.size()); }
  int64_t footprints() const { return static_cast<int64_t>(footprints_.size()); }
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  std::vector<FrameEvent> frames_;
  std::map<int64_t, FootprintEvent> footprints_;  // by keyframe id, the latest blend
  std::vector<std::string> warnings_;
  std::vector<TimingEvent> timings_;
  bool origin_known_ = false;
  double origin_lat_deg_ = 0, origin_lon_deg_ = 0, origin_alt_m_ = 0;
  int epsg_ = 0, level_ = 0;
  double gsd_m_ = 0;
  int64_t tiles_written_ = 0;  // tile write events (a tile rewritten counts again)
};

}  // namespace orthofuse
