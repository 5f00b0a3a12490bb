#pragma once

// The incremental multiband blender on a fixed grid of square tiles (issue 4).
//
// Keyframe patches arrive already warped into mosaic px (one mosaic level); each is turned
// into a band pyramid once (BuildContributionPyramid) and accumulated into every tile whose
// apron-extended area it touches. A tile's core therefore collapses to exactly what an
// untiled canvas would show. Keyframes are cached at mosaic resolution so that a re-posed
// keyframe is re-blended by removing its old contribution exactly and adding the new one.
//
// Tile (col, row) covers mosaic px [col·S, (col+1)·S) × [row·S, (row+1)·S), S = tile_size_px;
// the caller maps (col, row) to the map-CRS tile grid (blender/tile_grid.h).
//
// Usage:
//   TiledBlender blender(TiledBlender::Options{});
//   auto dirty = blender.AddKeyframe(7, warped_bgr, warped_weight, offset_px);
//   for (const TileKey& key : dirty) store.Put(key, blender.CollapseTile(key.col, key.row));
//   dirty = blender.UpdateKeyframe(7, rewarped_bgr, rewarped_weight, new_offset_px);
//
// Memory: tiles and cached keyframes live in two SpillStores (blender/tile_store.h) under
// Options::memory_budget_mb; a failed spill (disk full) keeps the data in memory and makes
// the next AddKeyframe/UpdateKeyframe/RemoveKeyframe throw InputError naming the spill folder
// once its update is complete (the keyframe is then blended and cached: nothing is lost).
//
// Thread-safety: none; a TiledBlender is used from the blender thread only.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "blender/multiband_tile.h"
#include "blender/tile_store.h"

namespace orthofuse {

class TiledBlender {
 public:
  struct Options {
    // Band count and tile size of every tile (see MultibandTile::Options).
    MultibandTile::Options tile;
    // Memory for tile accumulators plus cached keyframes plus the blender's own working
    // buffers (the pyramid of the keyframe being blended, ~100 MB for 1080p at native GSD),
    // MiB, >= 1; the least-recently used are spilled to spill_dir beyond it. Resident bytes
    // stay <= budget + one tile.
    int memory_budget_mb = 1024;
    // Share of memory_budget_mb for the keyframe cache (kept only for re-blend), in (0, 1).
    double keyframe_budget_fraction = 0.25;
    // Keep each keyframe's patch for exact removal (RemoveKeyframe / UpdateKeyframe). false:
    // nothing is cached (no keyframe spill files), the tiles get the whole budget, and
    // Remove/Update of a blended id log a WARNING and change nothing.
    bool keep_keyframes = true;
    // Round cached weights to 16 bits (QuantizeWeight, relative error <= 1/131070 of each
    // patch's maximum) before blending, so that a spilled patch is a compact PNG pair and
    // still removes bit-exactly. false: weights are used and spilled as float32.
    bool quantize_keyframe_weights = false;
    // Folder of the spill files (the session's spill/); "" = a fresh temporary folder.
    std::string spill_dir;
    // Returns false and says why (starting with the field name) when a value is invalid.
    bool Check(std::string* reason) const;
  };

  // CHECK-fails on invalid options (validate them with Check() first).
  explicit TiledBlender(const Options& options);
  // Removes the spill files (and the temporary spill folder, if it made one).
  ~TiledBlender();

  // Blends keyframe `id`: `bgr` CV_8UC3 or CV_32FC3, `weight` CV_32FC1 of the same size (0
  // outside the keyframe), both in mosaic px with their top-left pixel at `offset_px`. Keeps
  // both in the keyframe cache by reference (cv::Mat sharing, no copy): the caller must not
  // write into them afterwards (pipeline messages are immutable), or the exact removal breaks. Returns the tiles whose collapse changed (sorted), or
  // nothing if the inputs are invalid or `id` is already blended (a WARNING is logged).
  std::vector<TileKey> AddKeyframe(int64_t id, const cv::Mat& bgr, const cv::Mat& weight,
                                   cv::Point offset_px);

  // Removes keyframe `id`'s contribution exactly (from the cache); tiles left without any
  // contribution are dropped. Returns the changed tiles (sorted); nothing if `id` is unknown.
  std::vector<TileKey> RemoveKeyframe(int64_t id);

  // RemoveKeyframe(id) then AddKeyframe(id, ...): the re-blend after a pose change. Returns
  // the union of both dirty sets (sorted). An unknown `id` is simply added.
  std::vector<TileKey> UpdateKeyframe(int64_t id, const cv::Mat& bgr, const cv::Mat& weight,
                                      cv::Point offset_px);

  // Blended core of tile (col, row): CV_8UC4 BGRA, tile_size_px square; fully transparent
  // black if the tile has no contribution. Restores the tile if it was spilled (the stores'
  // LRU state is mutable), so it is const but not thread-safe. The first call for a tile that
  // the last Add/Remove/UpdateKeyframe touched returns the collapse made during that call
  // (the same bytes, computed while the tile was in the cache); later calls collapse anew.
  cv::Mat CollapseTile(int col, int row) const;

  // Bytes held outside the blender that count against its budget (MosaicSession: the
  // collapsed tiles waiting to be written); the tiles' share shrinks by them, and tiles over
  // the new share are spilled at once.
  void SetReservedBytes(size_t bytes);

  // Every tile changed since the last call (sorted), then forgets them.
  std::vector<TileKey> TakeDirtyTiles();

  // True if tile (col, row) holds at least one contribution.
  bool HasTile(int col, int row) const;
  // Every tile holding a contribution (sorted).
  std::vector<TileKey> Tiles() const;
  // Number of tiles / of cached keyframes.
  size_t num_tiles() const { return tiles_.size(); }
  size_t num_keyframes() const { return keep_keyframes() ? keyframes_.size() : blended_ids_.size(); }
  // True if keyframe `id` is blended (cached or not).
  bool HasKeyframe(int64_t id) const { return keyframes_.Contains(id) || blended_ids_.count(id) > 0; }
  bool keep_keyframes() const { return options_.keep_keyframes; }
  // Memory and spill counters of the tile accumulators / of the keyframe cache.
  const SpillStats& tile_stats() const { return tiles_.stats(); }
  const SpillStats& keyframe_stats() const { return keyframes_.stats(); }
  // One line: both stores' BriefReport().
  std::string MemoryReport() const;
  // Tile (col, row)'s accumulators, restored if spilled; nullptr if absent. Valid until the
  // next call on this blender. For tests and tools (e.g. Serialize() to compare bit-exactly).
  const MultibandTile* FindTile(int col, int row) const;
  // Tile index of a mosaic pixel coordinate (floor division by tile_size_px).
  int TileIndex(int px) const;

 private:
  // Sets the tiles' budget: their share minus the working buffers and the reserved bytes.
  void UpdateTileBudget();
  // Accumulates sign × the keyframe's pyramid into all touched tiles; returns them sorted.
  // `collapse`: also collapse every touched tile on the way (the fused collapse, see the
  // .cc), kept in collapsed_ for CollapseTile().
  std::vector<TileKey> Apply(const CachedKeyframe& keyframe, double sign, bool collapse);
  // AddKeyframe / RemoveKeyframe without the final ThrowIfSpillFailed().
  std::vector<TileKey> Add(int64_t id, const cv::Mat& bgr, const cv::Mat& weight,
                           cv::Point offset_px);
  std::vector<TileKey> Remove(int64_t id, bool collapse);
  // Bytes of the fused collapses kept (or about to be made: `expected` tiles) and their
  // scratch buffers, counted against the tiles' budget.
  size_t CollapsedBytes(size_t expected = 0) const;

  // Throws the first failed spill of either store (after the update is complete).
  void ThrowIfSpillFailed();

  Options options_;
  int apron_px_ = 0;
  size_t tile_budget_bytes_ = 0;  // tiles' share of the budget, before the working buffers
  size_t keyframe_budget_bytes_ = 0;  // the keyframe cache's share (it may borrow the tiles' unused room)
  size_t reserved_bytes_ = 0;     // SetReservedBytes()
  size_t tile_bytes_ = 0;         // MemoryBytes() of one tile
  std::string temp_spill_dir_;  // created when options_.spill_dir is "", removed at the end
  // Mutable: restoring a spilled tile in the const CollapseTile() changes only the LRU.
  mutable TileStore tiles_;
  mutable KeyframeStore keyframes_;
  std::vector<TileKey> dirty_;
  std::unordered_set<int64_t> blended_ids_;  // without keep_keyframes: ids blended so far
  PyramidBuilder builder_;
  mutable MultibandTile::CollapseBuffers collapse_buffers_;  // scratch of CollapseTile()
  // The fused collapse: tiles collapsed during the last public Add/Remove/Update, each handed
  // out (moved out) by the first CollapseTile() of it; the rest are dropped by the next call.
  mutable std::unordered_map<TileKey, cv::Mat, TileKeyHash> collapsed_;
  size_t expected_collapsed_ = 0;      // tiles the running Apply() is to collapse
  std::vector<cv::Mat> band1_slots_;  // per tile column: MultibandTile::CollapseCoarse()'s band 1
};

// Adaptive per-pixel blending weight of a keyframe (Map2DFusion / RT-Map), in the
// keyframe's image frame, to be warped with the image:
//   w = w_centre · cos(incidence)^k · min(gsd_ref / gsd, max_gsd_gain)^m,
//   w_centre = ((1 - u²)(1 - v²))^p, u, v in [-1, 1] across the image,
// incidence = angle between the pixel's view ray and the vertical (flat ground), and
// gsd = height / (f · cos²(incidence)) the pixel's ground footprint along the tilt.
struct KeyframeWeightOptions {
  // Exponent p of the centre falloff, >= 0 (0: no falloff; 1: separable parabola, 0 at borders).
  double centre_power = 1.0;
  // Exponent k of cos(incidence), >= 0 (0 ignores obliqueness).
  double incidence_power = 2.0;
  // Exponent m of the resolution gain gsd_ref / gsd, >= 0 (0 ignores height).
  double gsd_power = 1.0;
  // Reference ground sample distance (m/px), > 0: the session GSD, where the gain is 1.
  double gsd_ref_m = 0.05;
  // Upper bound of gsd_ref / gsd, >= 1, so that a very low pass cannot dominate everything.
  double max_gsd_gain = 4.0;
  // Returns false and says why (starting with the field name) when a value is invalid.
  bool Check(std::string* reason) const;
};

// Weight image CV_32FC1 of `size` for a pinhole camera with intrinsics `cam_K` (px), attitude
// `world_R_cam` (camera axes OpenCV, world z up: ENU) at `height_m` above flat ground.
// Pixels whose ray does not meet the ground get 0. Empty Mat if options or inputs are invalid.
cv::Mat KeyframeWeight(cv::Size size, const Eigen::Matrix3d& cam_K,
                       const Eigen::Matrix3d& world_R_cam, double height_m,
                       const KeyframeWeightOptions& options);

}  // namespace orthofuse
