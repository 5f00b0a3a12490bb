#include "core/geometry/height_grid.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <unordered_set>

namespace orthofuse {
namespace {

int CellI(int64_t key) { return static_cast<int>(key >> 32); }
int CellJ(int64_t key) { return static_cast<int>(static_cast<int32_t>(key & 0xffffffffLL)); }

// splitmix64 step: a small deterministic generator for the reservoir, one per grid.
uint64_t NextRandom(uint64_t* state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double Median(std::vector<float> v) {
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + mid));
  return m;
}

}  // namespace

bool HeightGrid::Options::Check(std::string* reason) const {
  auto fail = [reason](const std::string& why) {
    if (reason) *reason = why;
    return false;
  };
  if (!(std::isfinite(cell_m) && cell_m > 0)) return fail("cell_m must be > 0 metres");
  if (reservoir_size < 1 || reservoir_size > 1024) return fail("reservoir_size must be in [1, 1024]");
  if (min_points < 1) return fail("min_points must be >= 1");
  if (min_points > reservoir_size) return fail("min_points must be <= reservoir_size");
  if (fill_radius_cells < 0 || fill_radius_cells > 64) return fail("fill_radius_cells must be in [0, 64]");
  if (!(change_epsilon_m >= 0)) return fail("change_epsilon_m must be >= 0 metres");
  return true;
}

HeightGrid::HeightGrid(const GroundPlane& fallback, const Options& options)
    : options_(options), fallback_(fallback), rng_state_(options.seed) {
  std::string reason;
  CHECK(options_.Check(&reason)) << "HeightGrid: " << reason;
  CHECK_GT(fallback_.normal_in_enu.z(), 0.0) << "HeightGrid: the fallback plane must not be vertical";
}

int HeightGrid::AddPoints(const std::vector<Eigen::Vector3d>& points_in_enu) {
  std::unordered_set<int64_t> touched;
  int used = 0;
  const double c = options_.cell_m;
  for (const Eigen::Vector3d& p : points_in_enu) {
    if (!p.allFinite() || std::fabs(p.x()) > 1e8 || std::fabs(p.y()) > 1e8) continue;
    const int64_t key = Key(static_cast<int>(std::floor(p.x() / c)), static_cast<int>(std::floor(p.y() / c)));
    Cell& cell = cells_[key];
    ++cell.seen;
    const float z = static_cast<float>(p.z());
    if (static_cast<int>(cell.reservoir.size()) < options_.reservoir_size) {
      cell.reservoir.push_back(z);
    } else {  // reservoir sampling: every point seen has the same chance to be kept
      const uint64_t slot = NextRandom(&rng_state_) % static_cast<uint64_t>(cell.seen);
      if (slot < static_cast<uint64_t>(options_.reservoir_size)) cell.reservoir[slot] = z;
    }
    touched.insert(key);
    ++used;
  }
  num_points_ += used;
  if (!touched.empty()) Recompute(std::vector<int64_t>(touched.begin(), touched.end()));
  return used;
}

void HeightGrid::SetCellHeights(const std::vector<CellValue>& cells) {
  std::vector<int64_t> keys;
  for (const CellValue& v : cells) {
    if (!std::isfinite(v.height_m)) continue;
    const int64_t key = Key(v.i, v.j);
    Cell& cell = cells_[key];
    cell.reservoir.assign(static_cast<size_t>(options_.min_points), static_cast<float>(v.height_m));
    cell.seen = options_.min_points;
    keys.push_back(key);
  }
  if (!keys.empty()) Recompute(keys);
}

void HeightGrid::SetHeight(int64_t key, double height_m, bool known, bool* changed) {
  auto it = heights_.find(key);
  if (it == heights_.end()) {
    heights_[key] = CellHeight{height_m, known, version_};
    *changed = true;
    return;
  }
  CellHeight& h = it->second;
  if (std::fabs(h.height_m - height_m) > options_.change_epsilon_m) {
    h.height_m = height_m;
    h.changed_version = version_;
    *changed = true;
  } else if (h.known != known) {
    h.height_m = height_m;
  }
  h.known = known;
}

void HeightGrid::Recompute(const std::vector<int64_t>& cells) {
  const int64_t next = version_ + 1;
  version_ = next;  // cells changed now carry this version
  bool changed = false;
  for (const int64_t key : cells) {
    const Cell& cell = cells_.at(key);
    if (static_cast<int>(cell.reservoir.size()) >= options_.min_points) {
      SetHeight(key, Median(cell.reservoir), true, &changed);
    }
  }
  // Hole filling: rings of empty cells around the known ones, each the mean of its known or
  // already filled 8-neighbours. Recomputed over the whole grid (it is coarse: a few
  // thousand cells for a survey) so that it never depends on the order points came in.
  std::unordered_map<int64_t, double> layer;  // heights of the current ring and inside
  for (const auto& [key, h] : heights_) {
    if (h.known) layer[key] = h.height_m;
  }
  std::unordered_set<int64_t> filled_now;
  for (int ring = 0; ring < options_.fill_radius_cells; ++ring) {
    std::unordered_map<int64_t, double> next_ring;
    for (const auto& [key, h] : layer) {
      (void)h;
      for (int dj = -1; dj <= 1; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          const int64_t n = Key(CellI(key) + di, CellJ(key) + dj);
          if (layer.count(n) || next_ring.count(n)) continue;
          double sum = 0;
          int count = 0;
          for (int b = -1; b <= 1; ++b) {
            for (int a = -1; a <= 1; ++a) {
              const auto it = layer.find(Key(CellI(n) + a, CellJ(n) + b));
              if (it != layer.end()) sum += it->second, ++count;
            }
          }
          next_ring[n] = sum / count;
        }
      }
    }
    if (next_ring.empty()) break;
    for (const auto& [key, h] : next_ring) {
      layer[key] = h;
      filled_now.insert(key);
    }
  }
  for (const int64_t key : filled_now) SetHeight(key, layer.at(key), false, &changed);
  // Filled cells that are no longer within reach of a known cell go back to the plane.
  for (auto it = heights_.begin(); it != heights_.end();) {
    if (!it->second.known && !filled_now.count(it->first)) {
      it = heights_.erase(it);
      changed = true;
    } else {
      ++it;
    }
  }
  if (!changed) version_ = next - 1;
}

double HeightGrid::CellCentreHeight(int i, int j) const {
  const auto it = heights_.find(Key(i, j));
  if (it != heights_.end()) return it->second.height_m;
  const double c = options_.cell_m;
  return fallback_.HeightAt((i + 0.5) * c, (j + 0.5) * c);
}

double HeightGrid::HeightAt(double x_m, double y_m) const {
  if (heights_.empty()) return fallback_.HeightAt(x_m, y_m);
  const double c = options_.cell_m;
  const double u = x_m / c - 0.5, v = y_m / c - 0.5;  // cell-centre coordinates
  const double fu = std::floor(u), fv = std::floor(v);
  const int i = static_cast<int>(fu), j = static_cast<int>(fv);
  const double a = u - fu, b = v - fv;
  const double h00 = CellCentreHeight(i, j), h10 = CellCentreHeight(i + 1, j);
  const double h01 = CellCentreHeight(i, j + 1), h11 = CellCentreHeight(i + 1, j + 1);
  // Where all four are plane fallbacks, the plane itself (exact, not its bilinear sample).
  if (!heights_.count(Key(i, j)) && !heights_.count(Key(i + 1, j)) && !heights_.count(Key(i, j + 1)) &&
      !heights_.count(Key(i + 1, j + 1))) {
    return fallback_.HeightAt(x_m, y_m);
  }
  return (1 - b) * ((1 - a) * h00 + a * h10) + b * ((1 - a) * h01 + a * h11);
}

Eigen::Vector3d HeightGrid::NormalAt(double x_m, double y_m) const {
  if (heights_.empty()) return fallback_.normal_in_enu;
  const double d = 0.5 * options_.cell_m;
  const double gx = (HeightAt(x_m + d, y_m) - HeightAt(x_m - d, y_m)) / (2 * d);
  const double gy = (HeightAt(x_m, y_m + d) - HeightAt(x_m, y_m - d)) / (2 * d);
  return Eigen::Vector3d(-gx, -gy, 1.0).normalized();
}

HeightGrid HeightGrid::Snapshot() const {
  HeightGrid copy(fallback_, options_);
  copy.heights_ = heights_;
  copy.version_ = version_;
  copy.num_points_ = num_points_;
  copy.rng_state_ = rng_state_;
  return copy;
}

Eigen::AlignedBox2d HeightGrid::ChangedRegionSince(int64_t version) const {
  Eigen::AlignedBox2d box;  // empty
  const double c = options_.cell_m;
  for (const auto& [key, h] : heights_) {
    if (h.changed_version <= version) continue;
    // The cell centre's bilinear support: one cell around it.
    box.extend(Eigen::Vector2d((CellI(key) - 0.5) * c, (CellJ(key) - 0.5) * c));
    box.extend(Eigen::Vector2d((CellI(key) + 1.5) * c, (CellJ(key) + 1.5) * c));
  }
  return box;
}

double HeightGrid::MaxHeightDifference(const HeightGrid& other, const Eigen::AlignedBox2d& region) const {
  if (region.isEmpty()) return 0;
  const double c = std::min(options_.cell_m, other.options_.cell_m) * 0.5;
  const Eigen::Vector2d size = region.sizes();
  const int nx = std::min(2000, static_cast<int>(std::ceil(size.x() / c)) + 1);
  const int ny = std::min(2000, static_cast<int>(std::ceil(size.y() / c)) + 1);
  double worst = 0;
  for (int b = 0; b < ny; ++b) {
    for (int a = 0; a < nx; ++a) {
      const double x = region.min().x() + size.x() * (nx > 1 ? a / (nx - 1.0) : 0.5);
      const double y = region.min().y() + size.y() * (ny > 1 ? b / (ny - 1.0) : 0.5);
      worst = std::max(worst, std::fabs(HeightAt(x, y) - other.HeightAt(x, y)));
    }
  }
  return worst;
}

int HeightGrid::num_known_cells() const {
  int n = 0;
  for (const auto& [key, h] : heights_) n += h.known ? 1 : 0;
  return n;
}

int HeightGrid::num_filled_cells() const { return static_cast<int>(heights_.size()) - num_known_cells(); }

int HeightGrid::CellCount(int i, int j) const {
  const auto it = cells_.find(Key(i, j));
  return it == cells_.end() ? 0 : static_cast<int>(it->second.reservoir.size());
}

std::string HeightGrid::BriefReport() const {
  char buf[160];
  std::snprintf(buf, sizeof(buf), "height grid: %d known + %d filled cells of %g m, %lld points, version %lld",
                num_known_cells(), num_filled_cells(), options_.cell_m, static_cast<long long>(num_points_),
                static_cast<long long>(version_));
  return buf;
}

}  // namespace orthofuse
