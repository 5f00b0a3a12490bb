#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "app/pipeline/app_config.h"
#include "app/pipeline/events.h"
#include "app/pipeline/footprint_coverage.h"
#include "blender/mosaic_session.h"
#include "core/geometry/camera.h"
#include "core/geometry/geodesy.h"
#include "core/geometry/height_grid.h"
#include "core/slam/bundle_adjuster.h"
#include "core/slam/keyframe_message.h"
#include "core/slam/slam_system.h"
#include "gps_sync/time_sync.h"

namespace orthofuse {

// Everything downstream of the SLAM (internal to the pipeline library; MappingPipeline runs
// it on the back-end thread): the time sync and georeference, the keyframe cache, when each
// keyframe is blended (PipelineOptions: the settle window, redundant views, re-pose and
// re-blend thresholds), the ground model from the georeferenced map points, the
// MosaicSession, keyframes.csv and sync.json.
//
// Keyframes wait (in memory) until the first georeference is published, and each one until
// it has settled: local BA moves a keyframe on every new keyframe while it is in the BA
// window, so it is blended (and its map points go into the ground model) once it has not
// moved for settle_keyframes new keyframes. A keyframe whose central ground is mostly in the
// mosaic's already (max_keyframe_overlap) is left out: on a video flight consecutive
// keyframes overlap by 90 % and more. BA moving a blended keyframe later re-blends it once
// it has settled again; a new georeference re-poses every keyframe at once. The final pass,
// at the final georeference and ground model, brings every keyframe to within
// final_reblend_px of where it belongs.
//
// Thread-safety: Handle/Finish/WriteOutputs from one thread (the back end); the SLAM hooks
// (MakeBaFactory, MakePredictor) from the SLAM's threads; AddFixes from any thread.
class MosaicBackend {
 public:
  using Emit = std::function<void(const PipelineEvent&)>;

  MosaicBackend(const AppConfig& config, const Camera& camera, const LocalEnu& enu, int epsg,
                std::vector<GpsFix> fixes, bool known_t_vg, std::string out_dir, double gsd_m, Emit emit);

  // Thread-safe hooks for the SLAM (its mapper and tracker threads).
  BaExtensionFactory MakeBaFactory();
  PositionPredictor MakePredictor();

  // Fixes that arrived after the start (live telemetry); taken at the next keyframe.
  void AddFixes(const std::vector<GpsFix>& fixes);
  // One keyframe message from the SLAM (or the photo aligner).
  void Handle(const KeyframeMessage& m);
  // Photo sets arrive all at once: blending waits for the final georeference (one blend each).
  void HoldMosaic(bool hold) { hold_mosaic_ = hold; }
  // Final georeference and a last pass over every keyframe; flushes the tiles.
  void Finish();
  // keyframes.csv (every keyframe of a georeferenced map at the final georeference) and
  // sync.json. Throws InputError naming a file that cannot be written.
  void WriteOutputs(const std::string& out_dir);

  // Counts for the summary.
  int64_t keyframes() const { return static_cast<int64_t>(keyframes_.size()); }
  int64_t keyframes_in_mosaic() const;
  int64_t redundant() const { return redundant_; }
  double busy_s() const { return busy_s_; }
  double final_s() const { return final_s_; }
  // The published georeference (a copy, under the lock).
  Georeference published() const;
  // Why no georeference was published (the sync's last status), "" once one was.
  std::string NoGeoreferenceReason() const;
  // Multi-line text: sync, mosaic, left-out reasons, ground, back-end time.
  std::string Report() const;
  const MosaicSession* session() const { return session_.get(); }
  const LocalEnu& enu() const { return enu_; }
  int epsg() const { return epsg_; }

 private:
  struct KeptKeyframe {
    cv::Mat image;  // until it is in the mosaic (kept to retry a rejected keyframe)
    TimestampNs t_ns = 0;
    int map_id = 0;
    Rigid3d local;  // world_from_cam, SLAM frame
    std::vector<Eigen::Vector3d> points;
    Rigid3d enu;          // as last given to the mosaic
    bool in_mosaic = false;
    bool tried = false;   // AddKeyframe was called (and rejected unless in_mosaic)
    bool culled = false;
    bool points_in_ground = false;
  };

  void HandleMessage(const KeyframeMessage& m);
  void TakePendingFixes();
  void Apply(bool new_keyframe, bool final_pass = false);
  void BlendOrUpdate(bool sims_changed, bool batch, bool final_pass, const std::map<int, Sim3d>& sims);
  void RebuildCoverage();
  std::vector<cv::Point2f> GroundFootprint(const Rigid3d& enu_pose, double window) const;
  bool RedundantView(int64_t id, const Rigid3d& enu_pose) const;
  bool Settled(int64_t id) const;
  std::vector<Eigen::Vector3d> GroundPoints(const std::map<int, Sim3d>& sims, bool all);
  void RebuildGround(const std::map<int, Sim3d>& sims);
  size_t AddSettledGroundPoints(const std::map<int, Sim3d>& sims);
  void StartSession(const std::map<int, Sim3d>& sims);
  void EmitFootprint(int64_t id, const KeptKeyframe& k);
  void Progress();

  const AppConfig& config_;
  const PipelineOptions& options_;
  Camera camera_;
  LocalEnu enu_;
  int epsg_;
  std::string out_dir_;
  double gsd_m_;
  Emit emit_;
  mutable std::mutex sync_mutex_;  // guards sync_ and pending_fixes_
  std::unique_ptr<TimeSync> sync_;
  std::vector<GpsFix> pending_fixes_;
  std::map<int64_t, KeptKeyframe> keyframes_;
  std::map<int, Sim3d> applied_;
  std::unique_ptr<MosaicSession> session_;
  HeightGrid ground_;
  int64_t blended_ = 0;
  int64_t redundant_ = 0;  // keyframes left out of the mosaic as redundant views
  std::unique_ptr<FootprintCoverage> coverage_;  // ground of the blended keyframes (after StartSession)
  bool hold_mosaic_ = false;
  double busy_s_ = 0;   // in Handle()
  double final_s_ = 0;  // in Finish()
  int64_t new_keyframes_ = 0;
  int64_t footprints_ = 0;  // FootprintEvents emitted (their order)
  std::map<int64_t, int64_t> last_moved_;  // keyframe new or moved by BA -> new_keyframes_ then (until settled)
};

}  // namespace orthofuse
