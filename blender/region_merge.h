#pragma once

// Many flights into one regional mosaic (issue 24): `orthofuse merge SESSION... --out REGION`.
//
// The region is itself a session-like folder on the same fixed tile grid:
//   REGION/region.json                the plan: CRS, level, and per session its correction
//                                     (2-D similarity, region ← session, map metres), its
//                                     exposure gain, what it was registered onto and the
//                                     agreement before/after
//   REGION/tiles/L<l>/<c>_<r>.tif      merged tiles (as a session's)
//   REGION/state/L<l>/<c>_<r>.key      what each merged tile was made from (skip if unchanged)
//   REGION/mosaic.vrt, mosaic.tif      written by Finish() (VRT, COG with overviews)
//   SESSION/registration.json          each session's correction and gain, as recorded
//
// Steps, each idempotent (a retry skips finished work):
//   1. Plan(): under an exclusive lock on REGION/.plan.lock, load region.json, add the sessions
//      it does not hold yet: each is co-registered (image matching over its overlap with the
//      sessions already placed; the first one, or the named reference, keeps its GPS
//      georeference, as does a flight that overlaps nothing) and gain-matched against them;
//      sessions already in the plan keep their correction and gain, so adding a flight
//      changes only the tiles it touches.
//   2. MergeRange(k, n): the k-th of n contiguous, disjoint ranges of the region's tiles (north
//      to south, west to east): each tile is blended from every session over a window (the
//      tile plus an apron) with normalised multiband blending — Σ G_b(w_i)·L_b(I_i) / Σ G_b(w_i)
//      per band, w_i each session's own blend weights (weights/ rasters, Σ of its keyframe
//      weights) when every session wrote them, else a weight rising with the distance from
//      the coverage edge — and written unless its key (the inputs' file stamps, corrections,
//      gains) is unchanged. A tile only one session covers is that session's tile (copied
//      bit for bit when its correction is the identity at the same level and its gain 1).
//   3. Finish(): every tile current (else an error saying how many are not), mosaic.vrt, the
//      COG with overviews; skipped when nothing changed since the last Finish().
// Memory: decoded session tiles in an LRU cache of half the budget, plus one window's
// pyramids per session meeting it: bounded whatever the region's size.
// Errors: a session on another CRS (UTM zone) than the region's → InputError naming it.
// Thread-safety: none; parallelism is across processes (tile ranges).

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <memory>
#include <string>
#include <vector>

#include "blender/coregistration.h"
#include "blender/region_sources.h"
#include "blender/tile_grid.h"

namespace orthofuse {

struct RegionMergeOptions {
  int num_bands = 5;              // multiband bands across flights, [1, 7]
  int memory_budget_mb = 256;     // >= 16
  bool coregister = true;         // image matching of new sessions onto the region
  bool gain_matching = true;      // per-session exposure gain against the region
  std::string reference;          // session (folder or name) that keeps its georeference; "" = first
  bool reregister = false;        // recompute every session's correction and gain
  bool use_session_weights = true;  // weights/ rasters when every session has them
  double min_gain = 0.7, max_gain = 1.4;
  double gain_prior_pixels = 5000;  // weight of the gain-1 prior, overlap pixels
  CoregOptions coreg;
  // Ground control points (OpenDroneMap gcp_list.txt, picked in georeferenced session
  // mosaics, see ReadGcpList): one similarity moving the whole co-registered region onto
  // them, applied when the region is planned without one (or with reregister). "" = none.
  std::string gcp_file;
  bool Check(std::string* reason) const;
};

// One session as the region places it.
struct RegionSession {
  std::string dir;   // absolute
  std::string name;
  Similarity2d region_from_session;
  cv::Vec3d gain{1, 1, 1};  // B, G, R
  std::string registered_to;  // "reference", "gps (no overlap)", "gps (coregistration off)", or session names
  int windows = 0;            // overlap windows measured / used
  int windows_used = 0;
  double before_px = -1;      // median disagreement with the sessions it was registered onto (-1: none)
  double after_px = -1;
};

struct RegionPlan {
  int epsg = 0;
  int level = 0;
  int num_bands = 5;
  std::string weights;  // "session" or "coverage"
  Eigen::Vector2d pivot{0, 0};
  std::vector<RegionSession> sessions;
  std::string gcp_file;   // the GCPs the region is pinned to ("" = none)
  int gcp_points = 0;
  double gcp_rms_m = -1;  // RMS residual of the GCPs after the pinning
  Similarity2d gcp_correction;
};

struct TileRangeSummary {
  int k = 0, n = 1;
  int64_t tiles = 0;      // in the range
  int64_t written = 0;    // merged and written
  int64_t skipped = 0;    // already current
  int64_t blended = 0;    // of the written: more than one session
  int64_t empty = 0;      // no covered pixel in the core
  double seconds = 0;
  size_t cache_peak_bytes = 0;
  std::string BriefReport() const;
};

// Median disagreement between sessions over their overlap (region px at the region's GSD).
struct AgreementReport {
  double median_px = -1;  // -1: no overlap measured
  double p90_px = -1;
  int windows = 0;
  int pairs = 0;
  std::string BriefReport() const;
};

class RegionMerger {
 public:
  // Opens (creates) REGION. `session_dirs` may be empty when region.json already names them.
  // Throws InputError on a bad folder, std::invalid_argument on bad options. Every step
  // throws IoError (core/base/io_error.h) when a file of REGION cannot be created, written,
  // renamed or locked.
  RegionMerger(const std::string& region_dir, const std::vector<std::string>& session_dirs,
               const RegionMergeOptions& options, const TileGrid& grid = TileGrid());
  ~RegionMerger();

  // Step 1 (see the file comment); returns the plan (computed once per object).
  const RegionPlan& Plan();
  // The region's tiles, north to south, west to east.
  const std::vector<TileId>& Tiles();
  // Step 2 for range k of n (0 <= k < n).
  TileRangeSummary MergeRange(int k, int n);
  // Step 3: the mosaic.vrt and COG paths; throws InputError when tiles are not merged yet.
  std::string Finish(bool* skipped = nullptr);
  // One region tile as merged (empty Mat when nothing covers its core), and its key.
  cv::Mat MergeTile(const TileId& tile, std::string* key = nullptr);
  // Agreement between every pair of sessions over their overlap, with the plan's corrections
  // (corrected) or with each session's own georeference.
  AgreementReport MeasureAgreement(bool corrected);

  const std::string& region_dir() const { return region_dir_; }
  const TileGrid& grid() const { return grid_; }

 private:
  // What tile `tile` is made from (plan fields, each contributing session's correction, gain
  // and the stamps of the tiles its window reads); *inputs: those sessions' indices.
  std::string TileKeyOf(const TileId& tile, std::vector<size_t>* inputs);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string region_dir_;
  TileGrid grid_;
};

// Parses "K/N" (0 <= K < N); throws InputError naming `what` otherwise.
void ParseTileRange(const std::string& text, int* k, int* n);

}  // namespace orthofuse
