#pragma once

// The mapping back end as one object (issue 4): keyframes with georeferenced poses in, a
// seamless multiband mosaic on the fixed tile grid out, as GeoTIFF tiles + mosaic.vrt in the
// session folder, with an event per written tile for a live renderer. Poses may change later
// (bundle adjustment, georeference updates): UpdateKeyframe() re-blends exactly the tiles the
// keyframe touched, under its old and its new footprint, and SetGroundModel() re-blends the
// keyframes whose footprint moved because the ground model changed.
//
// Per keyframe: the Orthorectifier warps the image onto the ground model (plane or height
// grid) at the session GSD with the adaptive KeyframeWeight; its exposure is matched to the
// mosaic under it (gain compensation); the TiledBlender adds it to every tile it touches;
// those tiles are collapsed at once (kept as pending) and written in batches (every
// Options::flush_every_keyframes keyframes, and on Flush()). A batch of re-blends (UpdateKeyframes, SetGroundModel) rectifies each keyframe on a
// second thread while the one before it is blended.
//
//   MosaicSession::Options options;
//   options.level = grid.LevelForGsd(0.1);
//   options.enable_reblend = true;                      // `run`: poses will change
//   MosaicSession session(out_dir, camera, LocalEnu(origin), 32649, TileGrid(),
//                         HeightGrid(plane), options);
//   session.AddTileListener([](const TileEvent& e) { renderer.Reload(e.tile, e.bgra); });
//   session.AddKeyframe(7, image, world_from_cam);       // ENU, camera-to-world, OpenCV axes
//   session.UpdateKeyframe(7, corrected_world_from_cam); // re-blends and re-writes its tiles
//   session.SetGroundModel(height_grid.Snapshot());
//   session.Flush();                                     // all dirty tiles + mosaic.vrt
//
// Memory: tile pyramids (and, with enable_reblend, the keyframe cache and the source images),
// the blender's working buffers, the collapsed tiles waiting to be written and the largest
// rectified patch stay under Options::memory_budget_mb, the least-recently-used tiles
// spilled to <session>/spill.
// Without enable_reblend nothing of a keyframe is kept once it is blended.
//
// Errors: a bad option or session folder throws InputError at construction; a keyframe that
// cannot be rectified is rejected with a counted reason (KeyframeReport::reason); a tile that
// cannot be written (disk full) throws InputError naming the file from the call that writes.
//
// Thread-safety: none; one back-end thread owns the session (and every GDAL dataset through
// its TileWriter). Listeners are called on that thread, synchronously, after the tile file
// is in place; they must not call back into the session. (The second thread of a re-blend
// batch only runs the const Orthorectifier::Rectify, joined before the call returns.)

#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "blender/gain_compensation.h"
#include "blender/orthorectifier.h"
#include "blender/tile_grid.h"
#include "blender/tile_store.h"
#include "blender/tile_writer.h"
#include "blender/tiled_blender.h"
#include "core/base/config.h"
#include "core/geometry/camera.h"
#include "core/geometry/height_grid.h"
#include "core/geometry/rigid3.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {

// A tile file that was just written (or rewritten) in the session folder.
struct TileEvent {
  enum class Kind {
    kWritten,  // first write of this tile in this session
    kUpdated,  // rewrite of a tile written before (new keyframes, a re-blend)
  };
  TileId tile;          // grid tile (level, col eastwards, row northwards)
  Kind kind = Kind::kWritten;
  std::string path;     // <session>/tiles/L<level>/<col>_<row>.tif, complete (renamed) on disk
  int64_t version = 0;  // 1 for the first write of the tile, +1 for each rewrite
  cv::Mat bgra;         // the written image, CV_8UC4, north up (shared, read-only)
};

// What happened to one AddKeyframe / UpdateKeyframe call.
struct KeyframeReport {
  enum class Status {
    kBlended,     // rectified and blended (again, for an update)
    kUnchanged,   // update below reblend_threshold_px or re-blend disabled: tiles untouched
    kRejected,    // no patch (see reason); for an update, the old contribution was removed
    kUnknownId,   // UpdateKeyframe of an id never added / duplicate AddKeyframe id
  };
  Status status = Status::kRejected;
  std::string reason;            // why rejected / unknown ("" when blended)
  std::vector<TileKey> tiles;    // blender tiles whose collapse changed (sorted)
  double footprint_shift_px = 0; // update: largest move of the footprint samples, mosaic px
  cv::Vec3d gain{1, 1, 1};       // exposure gain applied (B, G, R)
  double rectify_ms = 0;         // time to weight + rectify the keyframe
  double blend_ms = 0;           // time for gain + blend + collapse of the dirty tiles
  // AddKeyframe: the rectified patch as blended (shared Mats, read-only). Empty for
  // re-blends: a batch would hold every patch at once (hundreds of MB in a final pass).
  OrthoPatch patch;
};

// Counters of a session so far.
struct MosaicSessionSummary {
  int64_t keyframes_added = 0;     // AddKeyframe calls that blended
  int64_t keyframes_rejected = 0;  // AddKeyframe calls without a patch
  int64_t updates_reblended = 0;   // UpdateKeyframe / SetGroundModel re-blends
  int64_t updates_skipped = 0;     // updates below the threshold
  int64_t tile_writes = 0;         // tile files written (first writes and rewrites)
  std::map<std::string, int> rejected;  // reason (up to its first ':') → count
  // One line: "42 keyframes (3 rejected), 5 re-blends (2 below threshold), 310 tile writes".
  std::string BriefReport() const;
};

class MosaicSession {
 public:
  struct Options {
    // Tile-grid level of the mosaic (its GSD is TileGrid::GsdM(level)), [0, grid max_level].
    int level = 0;
    // Rectification (view-angle clip, footprint limit, lattice step).
    OrthoOptions ortho;
    // Adaptive per-pixel weight; gsd_ref_m is replaced by the level's GSD.
    KeyframeWeightOptions weight;
    // Exposure compensation against the mosaic under each keyframe.
    GainOptions gain;
    // Multiband pyramid bands, [1, 8].
    int num_bands = 5;
    // Memory for tile pyramids plus (with enable_reblend) keyframe patches and source images,
    // MiB, >= 1; the least-recently-used spill to <session>/spill.
    int memory_budget_mb = 1024;
    // Keep each keyframe's patch and source image so that UpdateKeyframe / SetGroundModel can
    // re-blend it; false (`map`): nothing of a keyframe is kept, updates are refused.
    bool enable_reblend = false;
    // An update (or a ground change) that moves every footprint sample less than this (mosaic
    // px at the session GSD) is not re-blended, >= 0.
    double reblend_threshold_px = 0.5;
    // Pending tiles are written every this many added keyframes (and on Flush()); 0 = only on
    // Flush(). >= 0.
    int flush_every_keyframes = 25;
    // Returns false and says why (starting with the field name) when a value is invalid.
    bool Check(std::string* reason) const;
  };

  // Opens (creates) the session folder's tiles/ and spill/. `enu`: the session's ENU frame
  // (poses and ground model are in it); `epsg`: the map CRS of the tiles (UTM/UPS or 3857).
  // Throws InputError on invalid options, an unknown EPSG code or an unwritable folder.
  MosaicSession(const std::string& session_dir, const Camera& camera, const LocalEnu& enu,
                int epsg, const TileGrid& grid, const HeightGrid& ground, const Options& options);
  ~MosaicSession();
  MosaicSession(const MosaicSession&) = delete;
  MosaicSession& operator=(const MosaicSession&) = delete;

  // Rectifies, gain-compensates and blends keyframe `id` (`image` CV_8UC3 of the camera's
  // size; `world_from_cam` ENU, camera-to-world). With enable_reblend a copy of the image is
  // kept (the caller may reuse its buffer). Writes the pending tiles every
  // flush_every_keyframes keyframes.
  KeyframeReport AddKeyframe(int64_t id, const cv::Mat& image, const Rigid3d& world_from_cam);

  // A new pose for keyframe `id`: when its footprint (the pose it was blended with → the new
  // pose, both on the current ground model; 9 × 9 image samples) moves by
  // reblend_threshold_px or more, the old
  // contribution leaves every tile it touched, the keyframe is re-rectified and blended with
  // its original gain, and the tiles of both footprints are re-collapsed and written at once
  // (listeners fire). Needs enable_reblend; otherwise kUnchanged with a reason.
  KeyframeReport UpdateKeyframe(int64_t id, const Rigid3d& world_from_cam);
  // Many new poses at once (one bundle adjustment): every keyframe is re-blended as by
  // UpdateKeyframe, then the tiles are written once. Reports in the order given.
  std::vector<KeyframeReport> UpdateKeyframes(const std::vector<std::pair<int64_t, Rigid3d>>& poses);

  // Removes keyframe `id` from the mosaic and writes the tiles it touched; false if unknown
  // or re-blend is disabled.
  bool RemoveKeyframe(int64_t id);

  // Replaces the ground model (e.g. a newer HeightGrid snapshot, or one from a DEM) and
  // re-blends every kept keyframe whose footprint samples move by reblend_threshold_px or
  // more under the new model; writes their tiles. `poses` (optional) are new poses for some
  // keyframes, taken in the same pass: each keyframe is compared (its footprint as blended,
  // i.e. with the pose and the ground model of its blend → its newest pose on the new model)
  // and re-blended at most once, which is what a new georeference (every pose and the ground
  // move together) needs. Returns the number re-blended. With `reblend` false (or without
  // enable_reblend) only later keyframes and re-blends use the new model; since each kept
  // keyframe's footprint as blended is remembered, a later SetGroundModel still sees how far
  // this one moved it (UpdateKeyframe measures the move of the pose alone).
  int SetGroundModel(const HeightGrid& ground, const std::vector<std::pair<int64_t, Rigid3d>>& poses = {},
                     bool reblend = true);

  // Writes every pending tile and refreshes mosaic.vrt; returns the tiles written. Listeners
  // fire once per tile, after its file is in place.
  int64_t Flush();

  // Registers a listener for written tiles; returns its handle for RemoveTileListener().
  int AddTileListener(std::function<void(const TileEvent&)> listener);
  void RemoveTileListener(int handle);

  // The current ground model, pose of a kept keyframe (nullptr if unknown), counters.
  const HeightGrid& ground() const { return ground_; }
  const Rigid3d* KeyframePose(int64_t id) const;
  const MosaicSessionSummary& summary() const { return summary_; }
  const TiledBlender& blender() const { return *blender_; }
  const TileWriter& writer() const { return *writer_; }
  const MapPixelGrid& pixels() const { return pixels_; }
  const MapProjection& map() const { return *map_; }
  int level() const { return options_.level; }
  // Options::reblend_threshold_px for the calls that follow (`run`: a coarser one while the
  // flight goes on, the exact one for its final pass); false (unchanged) if px < 0 or not
  // finite.
  bool set_reblend_threshold_px(double px) {
    if (!(px >= 0 && std::isfinite(px))) return false;
    options_.reblend_threshold_px = px;
    return true;
  }
  size_t num_tiles() const { return blender_->num_tiles(); }
  size_t num_pending_tiles() const { return pending_.size(); }
  // Bytes of the kept source images in memory and their spill counters.
  const SpillStats& source_stats() const { return sources_->stats(); }
  // One line: the blender's memory report plus the source images'.
  std::string MemoryReport() const;
  // Grid tile of a blender tile key (blender rows run south, grid rows north).
  TileId GridTile(const TileKey& key) const { return TileId{options_.level, key.col, -key.row - 1}; }

 private:
  struct KeptKeyframe {
    Rigid3d blended_pose;   // the pose its current contribution was rectified with
    Rigid3d latest_pose;    // the newest pose given (differs while below the threshold)
    cv::Vec3d gain{1, 1, 1};  // exposure gain it was first blended with, kept on re-blends
    std::vector<Eigen::Vector2d> blended_footprint;  // FootprintSamples as rectified (that pose, that ground)
  };
  // Footprint samples per image axis for the re-blend threshold.
  static constexpr int kFootprintSamples = 9;
  // Rectified patches alive at once in a re-blend batch (the one blended, the next one),
  // counted against the memory budget.
  static constexpr int kPatchesInFlight = 2;
  // Weight + rectification of `image` at `pose` on the current ground model; const and
  // reentrant (a re-blend batch runs it on a second thread).
  OrthoPatch Rectify(const cv::Mat& image, const Rigid3d& pose) const;
  // Collapses `keys` into pending_ (what a viewer gets at once).
  void CollapseIntoPending(const std::vector<TileKey>& keys);
  // Tells the blender the bytes of pending_ plus kPatchesInFlight × max_patch_bytes_, which
  // count against the memory budget.
  void ReservePendingBytes();
  // Re-blends kept keyframes at new poses, in the order given: each one's rectification runs
  // on a second thread while the one before it is blended. Reports in the same order.
  std::vector<KeyframeReport> ReblendAll(const std::vector<std::pair<int64_t, Rigid3d>>& jobs);
  // Blends kept keyframe `id` at `pose` from its new `patch` (rectified in `rectify_ms`) in
  // place of its old contribution; removes it from the mosaic if the patch is rejected.
  KeyframeReport FinishReblend(int64_t id, const Rigid3d& pose, OrthoPatch patch, double rectify_ms);
  // UpdateKeyframe's threshold test: true when `id` must be re-blended at `pose`; otherwise
  // fills *report (unchanged, unknown id, re-blend disabled).
  bool NeedsReblend(int64_t id, const Rigid3d& pose, KeyframeReport* report);
  // Mosaic (BGRA) under a patch's rectangle, pending tiles first.
  cv::Mat MosaicUnder(const cv::Rect& rect_px) const;
  // Largest move between two footprint sample sets, mosaic px (infinite if coverage differs).
  static double MaxShiftPx(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b);

  std::string session_dir_;
  Camera camera_;
  LocalEnu enu_;
  std::unique_ptr<MapProjection> map_;
  TileGrid grid_;
  Options options_;
  MapPixelGrid pixels_;
  HeightGrid ground_;
  std::unique_ptr<Orthorectifier> ortho_;  // on ground_
  std::unique_ptr<TiledBlender> blender_;
  std::unique_ptr<TileWriter> writer_;
  std::unique_ptr<SourceImageStore> sources_;  // kept source images (enable_reblend)
  std::unordered_map<int64_t, KeptKeyframe> kept_;
  std::map<TileKey, cv::Mat> pending_;  // collapsed since the last write
  std::unordered_map<TileId, int64_t> tile_versions_;
  std::map<int, std::function<void(const TileEvent&)>> listeners_;
  int next_listener_ = 1;
  int64_t added_since_flush_ = 0;
  size_t max_patch_bytes_ = 0;  // largest rectified patch so far (counted in the budget)
  MosaicSessionSummary summary_;
};

// Reads the `blender` YAML section into `options`: num_bands, memory_budget_mb,
// gain_compensation (gain.enabled) and max_view_angle_deg (ortho.max_view_angle_deg);
// absent keys keep their values; an out-of-range value throws InputError naming the key.
void LoadMosaicSessionOptions(const ConfigNode& section, MosaicSession::Options* options);

}  // namespace orthofuse
