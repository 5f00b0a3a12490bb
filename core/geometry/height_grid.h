#pragma once

// A coarse height grid: the ground model for relief (issue 4), in a local ENU frame (x east,
// y north, z up, metres), built incrementally from 3-D points (SLAM map points of keyframes,
// or a DEM's samples) with a GroundPlane where it knows nothing.
//
// Cell (i, j) covers x ∈ [i·c, (i+1)·c), y ∈ [j·c, (j+1)·c), c = cell_m; its height is a
// robust statistic of the points that fell into it: the median of a bounded, seeded reservoir
// of their heights (so a minority of bad triangulations cannot pull it, and memory per cell
// is bounded). Cells with fewer than min_points are empty; empty cells next to known ones are
// filled from their neighbours (up to fill_radius_cells rings, mean of the known neighbours);
// the rest fall back to the plane. HeightAt() interpolates bilinearly between cell centres,
// so the surface is continuous.
//
//   HeightGrid grid(HeightGrid::Options{}, fallback_plane);
//   grid.AddPoints(keyframe_points_in_enu);           // mapper thread
//   HeightGrid snapshot = grid.Snapshot();            // hand a copy to the back end
//   double z = snapshot.HeightAt(x_m, y_m);
//   Eigen::AlignedBox2d moved = snapshot.ChangedRegionSince(last_version);
//
// Thread-safety: none inside one object. The writer (the SLAM's mapper thread) owns its grid
// and hands the back end a Snapshot() (a copy without the reservoirs); const methods of a
// grid no thread writes to may be called from any number of threads.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/geometry/ground_plane.h"

namespace orthofuse {

// Options of a HeightGrid (a namespace-scope struct so it can be a default argument).
struct HeightGridOptions {
  double cell_m = 5.0;          // cell edge length, metres, > 0
  int reservoir_size = 31;      // heights kept per cell for the median, [1, 1024]
  int min_points = 3;           // points a cell needs to be known, >= 1
  int fill_radius_cells = 2;    // rings of empty cells filled from known neighbours, [0, 64]
  double change_epsilon_m = 0.01;  // a cell whose height moves less is not reported changed, >= 0
  uint64_t seed = 11;           // reservoir sampling seed: the same points give the same grid
  // Returns false and says why (starting with the field name) when a value is invalid.
  bool Check(std::string* reason) const;
};

class HeightGrid {
 public:
  using Options = HeightGridOptions;

  // A grid without points: HeightAt() is the plane's height everywhere. CHECK-fails on
  // invalid options (validate them with Check() first).
  explicit HeightGrid(const GroundPlane& fallback = GroundPlane(), const Options& options = Options());

  // Adds 3-D points (ENU metres; non-finite ones are ignored) and recomputes the heights of
  // the cells they fell into and of the filled holes around them. Bumps version() when any
  // cell's height changed by more than change_epsilon_m. Returns the number of points used.
  int AddPoints(const std::vector<Eigen::Vector3d>& points_in_enu);

  // Sets cells' heights directly (e.g. from a DEM), as known cells (non-finite ones are
  // skipped); bumps version() when a height changed.
  struct CellValue {
    int i = 0, j = 0;       // cell index: x ∈ [i·cell_m, (i+1)·cell_m), likewise y
    double height_m = 0;    // ENU z, metres
  };
  void SetCellHeights(const std::vector<CellValue>& cells);

  // Height of the ground at ENU (x, y), metres: bilinear between cell centres over known,
  // filled and plane-fallback cells. Continuous everywhere; thread-safe on a grid no one writes.
  double HeightAt(double x_m, double y_m) const;
  // Unit upward surface normal at (x, y) from the height gradient (central differences of
  // HeightAt over half a cell).
  Eigen::Vector3d NormalAt(double x_m, double y_m) const;

  // A copy without the per-cell reservoirs: same HeightAt(), same version and change history,
  // cheap to hand to another thread. AddPoints() on a snapshot starts its cells afresh.
  HeightGrid Snapshot() const;

  // Incremented by every change of any cell's height (known or filled); 0 for a fresh grid.
  int64_t version() const { return version_; }
  // Bounding box (ENU metres) of the cells whose height changed after `version` (inclusive of
  // their bilinear support, i.e. grown by one cell); empty box if nothing changed.
  Eigen::AlignedBox2d ChangedRegionSince(int64_t version) const;
  // Largest |HeightAt difference| between this grid and `other` at the cell centres (and
  // corners) inside `region_enu`, metres. For "did the model change under this footprint?".
  double MaxHeightDifference(const HeightGrid& other, const Eigen::AlignedBox2d& region_enu) const;

  // Number of known cells (>= min_points), of filled cells, and of points added.
  int num_known_cells() const;
  int num_filled_cells() const;
  int64_t num_points() const { return num_points_; }
  // True if no cell is known or filled: the grid is its plane.
  bool empty() const { return heights_.empty(); }
  const GroundPlane& fallback() const { return fallback_; }
  const Options& options() const { return options_; }
  // Points in the reservoir of cell (i, j) (0 for a snapshot or an empty cell).
  int CellCount(int i, int j) const;
  // One line: "height grid: 120 known + 40 filled cells of 5 m, 3512 points, version 7".
  std::string BriefReport() const;

 private:
  struct Cell {
    std::vector<float> reservoir;  // heights, metres (at most reservoir_size)
    int64_t seen = 0;              // points that fell into the cell (reservoir sampling)
  };
  struct CellHeight {
    double height_m = 0;
    bool known = false;  // false: filled from neighbours
    int64_t changed_version = 0;
  };
  static int64_t Key(int i, int j) { return (static_cast<int64_t>(i) << 32) ^ static_cast<uint32_t>(j); }
  // Height of cell (i, j)'s centre: known, filled, or the plane there.
  double CellCentreHeight(int i, int j) const;
  // Recomputes the known heights of `cells`, then the filled ring around them.
  void Recompute(const std::vector<int64_t>& cells);
  void SetHeight(int64_t key, double height_m, bool known, bool* changed);

  Options options_;
  GroundPlane fallback_;
  std::unordered_map<int64_t, Cell> cells_;          // reservoirs (not in a snapshot)
  std::unordered_map<int64_t, CellHeight> heights_;  // known and filled heights
  int64_t version_ = 0;
  int64_t num_points_ = 0;
  uint64_t rng_state_;
};

}  // namespace orthofuse
