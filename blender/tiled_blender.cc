#include "blender/tiled_blender.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>

#include <unistd.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <Eigen/Dense>
#include <glog/logging.h>

#include "blender/internal/collapsed_tile_pool.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

int FloorDiv(int v, int d) { return v >= 0 ? v / d : -((-v + d - 1) / d); }

void SortUnique(std::vector<TileKey>* keys) {
  std::sort(keys->begin(), keys->end());
  keys->erase(std::unique(keys->begin(), keys->end()), keys->end());
}

// x^p with the common exponents 0, 1 and 2 spared a std::pow.
double Pow(double x, double p) {
  if (p == 0.0) return 1.0;
  if (p == 1.0) return x;
  if (p == 2.0) return x * x;
  return std::pow(x, p);
}

// Separable centre falloff ((1 - u²))^p over n pixel centres, u in (-1, 1).
std::vector<double> CentreFalloff(int n, double p) {
  std::vector<double> f(n);
  for (int i = 0; i < n; ++i) {
    const double u = (i + 0.5) / n * 2.0 - 1.0;
    f[i] = Pow(std::max(0.0, 1.0 - u * u), p);
  }
  return f;
}

}  // namespace

bool TiledBlender::Options::Check(std::string* reason) const {
  auto fail = [reason](const std::string& why) {
    if (reason) *reason = why;
    return false;
  };
  std::string why;
  if (!tile.Check(&why)) return fail("tile." + why);
  if (memory_budget_mb < 1) {
    return fail("memory_budget_mb must be >= 1, got " + std::to_string(memory_budget_mb));
  }
  if (!(keyframe_budget_fraction > 0.0 && keyframe_budget_fraction < 1.0)) {
    return fail("keyframe_budget_fraction must be in (0, 1), got " +
                std::to_string(keyframe_budget_fraction));
  }
  return true;
}

namespace {

// "" → a fresh folder name under the system temporary folder (created on the first spill).
std::string TempSpillDir(const std::string& spill_dir, const void* self) {
  if (!spill_dir.empty()) return "";
  std::error_code ec;
  const fs::path tmp = fs::temp_directory_path(ec);
  return ((ec ? fs::path("/tmp") : tmp) /
          ("orthofuse-spill-" + std::to_string(::getpid()) + "-" +
           std::to_string(reinterpret_cast<uintptr_t>(self))))
      .string();
}

template <typename Store>
typename Store::Options StoreOptions(const TiledBlender::Options& o, const std::string& dir,
                                     double fraction) {
  typename Store::Options so;
  so.budget_bytes = static_cast<size_t>(o.memory_budget_mb * fraction * 1024.0 * 1024.0);
  so.spill_dir = dir;
  return so;
}

}  // namespace

TiledBlender::TiledBlender(const Options& options)
    : options_(options),
      temp_spill_dir_(TempSpillDir(options.spill_dir, this)),
      tiles_(StoreOptions<TileStore>(
                 options, temp_spill_dir_.empty() ? options.spill_dir : temp_spill_dir_,
                 options.keep_keyframes ? 1.0 - options.keyframe_budget_fraction : 1.0),
             TileCodec(options.tile)),
      keyframes_(StoreOptions<KeyframeStore>(
                     options, temp_spill_dir_.empty() ? options.spill_dir : temp_spill_dir_,
                     options.keyframe_budget_fraction),
                 KeyframeCodec()) {
  std::string reason;
  CHECK(options_.Check(&reason)) << reason;
  apron_px_ = MultibandTile::ApronPx(options_.tile.num_bands);
  tile_budget_bytes_ = tiles_.options().budget_bytes;
  keyframe_budget_bytes_ = keyframes_.options().budget_bytes;
  tile_bytes_ = MultibandTile(options_.tile, cv::Point(0, 0)).MemoryBytes();
}

TiledBlender::~TiledBlender() {
  LOG(INFO) << "TiledBlender: " << MemoryReport();
  for (const TileKey& key : tiles_.Keys()) tiles_.Erase(key);
  for (const int64_t id : keyframes_.Keys()) keyframes_.Erase(id);
  std::error_code ec;
  if (!temp_spill_dir_.empty()) {
    fs::remove_all(temp_spill_dir_, ec);
  } else {
    fs::remove(options_.spill_dir, ec);  // only if empty
  }
}

int TiledBlender::TileIndex(int px) const { return FloorDiv(px, options_.tile.tile_size_px); }

void TiledBlender::UpdateTileBudget() {
  // The working buffers (they only grow) and the reserved bytes count against the tiles'
  // share of the budget.
  const size_t other = builder_.MemoryBytes() + collapse_buffers_.MemoryBytes() + reserved_bytes_ +
                       CollapsedBytes(expected_collapsed_) + KeptCollapsedTileBytes();
  const size_t tile_share = tile_budget_bytes_ > other ? tile_budget_bytes_ - other : 0;
  tiles_.SetBudget(tile_share);
  if (!options_.keep_keyframes) return;
  // The keyframe cache's share is a floor, not a wall: it may also hold what the tiles leave
  // of theirs, and gives it back (spills, at its next Put or Get: never under a patch being
  // applied) when the tiles grow into it. Cached patches spill as PNG, far dearer than a raw
  // tile; on phantom3-village the tiles used 235 of their 650 MB while the cache spilled 239
  // patches and restored 162.
  const size_t tiles_used = tiles_.stats().resident_bytes;
  keyframes_.SetBudget(keyframe_budget_bytes_ + (tile_share > tiles_used ? tile_share - tiles_used : 0));
}

void TiledBlender::SetReservedBytes(size_t bytes) {
  reserved_bytes_ = bytes;
  UpdateTileBudget();
  tiles_.Trim();
}

// With two or more bands, band 0 is not built whole: the coarser bands are added tile by
// tile, then band 0 comes in strips of rows (PyramidBuilder::ForEachBand0Strip), each added
// at once to the tiles it overlaps, so that band 0 goes from the patch into the tiles
// through the cache. Every accumulator pixel still gets the same single addition per
// contribution: the tiles are bit-identical to AddPyramid() of the whole pyramid. The strips
// need every touched tile resident at once; when the budget cannot hold them all (a tiny
// budget), the whole pyramid is built and added tile by tile instead, as no tile then has
// to come back from disk more than once.
//
// The fused collapse (`collapse`, strips only): a tile's core rows are final once the strips
// have passed them, and its coarser bands once they are all added, so each tile is collapsed
// kCollapseRows rows at a time right behind the strips (MultibandTile::CollapseCoarse /
// CollapseRows, bit-identical to Collapse()), while its band 0 is still in the cache, instead
// of being read back from memory by a later CollapseTile(). Rows no strip reaches (a tile
// the patch only grazes) are collapsed at the end.
namespace {
constexpr int kCollapseRows = 16;  // core rows per CollapseRows(): one strip, still in L1/L2
}  // namespace

std::vector<TileKey> TiledBlender::Apply(const CachedKeyframe& keyframe, double sign,
                                         bool collapse) {
  const int bands = options_.tile.num_bands;
  // Tile c's extended area is [c·S - a, (c+1)·S + a); it touches [x0, x1) iff
  // floor((x0 - a) / S) <= c <= floor((x1 + a - 1) / S).
  const cv::Rect r = ContributionRegion(keyframe.bgr.size(), keyframe.offset, bands);
  const int c0 = TileIndex(r.x - apron_px_), c1 = TileIndex(r.x + r.width + apron_px_ - 1);
  const int r0 = TileIndex(r.y - apron_px_), r1 = TileIndex(r.y + r.height + apron_px_ - 1);
  const int cols = c1 - c0 + 1;
  const size_t count = static_cast<size_t>(cols) * (r1 - r0 + 1);
  expected_collapsed_ = collapse && bands >= 2 ? count : 0;
  UpdateTileBudget();
  const bool fused = bands >= 2 && count * tile_bytes_ <= tiles_.options().budget_bytes;
  collapse = collapse && fused;
  if (!collapse) expected_collapsed_ = 0;
  const ContributionPyramid& pyramid =
      fused ? builder_.BuildCoarse(keyframe.bgr, keyframe.weight, keyframe.offset, bands)
            : builder_.Build(keyframe.bgr, keyframe.weight, keyframe.offset, bands);
  std::vector<TileKey> touched;
  if (pyramid.num_bands() == 0) {
    expected_collapsed_ = 0;
    return touched;
  }
  UpdateTileBudget();  // the builder's buffers may have grown
  const int s = options_.tile.tile_size_px;
  for (int row = r0; row <= r1; ++row) {
    for (int col = c0; col <= c1; ++col) {
      const TileKey key{col, row};
      collapsed_.erase(key);  // stale from now on
      MultibandTile* tile = tiles_.Get(key);  // restores a spilled tile, may spill others
      if (!tile) {
        if (sign < 0) {
          LOG(ERROR) << "TiledBlender: removing from missing tile " << col << "," << row;
          continue;
        }
        tile = tiles_.Put(
            key, std::make_unique<MultibandTile>(options_.tile, cv::Point(col * s, row * s)));
      }
      tile->AddPyramid(pyramid, sign);
      touched.push_back(key);
    }
  }
  // Fused collapse: core rows of each touched tile collapsed so far (row-major index).
  std::vector<int> done(collapse ? count : 0, 0);
  std::vector<cv::Mat> band1(collapse ? cols : 0);
  if (band1_slots_.size() < band1.size()) band1_slots_.resize(band1.size());
  // Collapses tile (col, row)'s core rows below mosaic row `upto_px` not yet collapsed, if
  // there are kCollapseRows of them or they end the core. Only the strips leave a tile part
  // collapsed, and they begin at most one tile per column at a time (they go down), so band 1
  // of a begun tile is kept per column; a tile collapsed whole in one call needs no slot.
  auto collapse_rows = [&](const MultibandTile* tile, int col, int row, int upto_px) {
    int& first = done[static_cast<size_t>(row - r0) * cols + (col - c0)];
    const int last = std::clamp(upto_px - row * s, 0, s);
    if (last <= first || (last < s && last - first < kCollapseRows)) return;
    cv::Mat& bgra = collapsed_[TileKey{col, row}];
    if (first == 0 && last == s) {
      bgra = tile->Collapse(&collapse_buffers_);
      first = last;
      return;
    }
    if (first == 0) {
      bgra = NewCollapsedTile(s);
      band1[col - c0] = tile->CollapseCoarse(&collapse_buffers_, &band1_slots_[col - c0]);
    }
    tile->CollapseRows(band1[col - c0], first, last, &collapse_buffers_, &bgra);
    first = last;
  };
  if (fused) {
    builder_.ForEachBand0Strip([&](const Band0Strip& strip) {
      const cv::Point tl(r.x, r.y + strip.y);
      const int height = strip.level0.rows;
      // Band 0 covers the cores only (MultibandTile::BandMarginPx(0) = 0).
      const int first = std::max(r0, TileIndex(tl.y));
      const int last = std::min(r1, TileIndex(tl.y + height - 1));
      for (int row = first; row <= last; ++row) {
        for (int col = c0; col <= c1; ++col) {
          // Resident (just used) unless the budget spilled it since: then restored.
          MultibandTile* tile = tiles_.Get(TileKey{col, row});
          if (!tile) continue;
          tile->AddBand0Strip(strip, tl, sign);
          if (collapse) collapse_rows(tile, col, row, tl.y + height);
        }
      }
    });
  }
  if (collapse) {  // what no strip reached (tiles the patch touches only through their
    // coarse bands' margins are collapsed whole here)
    for (const TileKey& key : touched) {
      const MultibandTile* tile = tiles_.Get(key);
      if (tile) collapse_rows(tile, key.col, key.row, (key.row + 1) * s);
    }
  }
  if (sign < 0) {  // tiles left without any contribution are dropped
    for (const TileKey& key : touched) {
      const MultibandTile* tile = tiles_.Get(key);
      if (tile && tile->num_contributions() <= 0) {
        tiles_.Erase(key);
        collapsed_.erase(key);
      }
    }
  }
  expected_collapsed_ = 0;
  dirty_.insert(dirty_.end(), touched.begin(), touched.end());
  return touched;
}

size_t TiledBlender::CollapsedBytes(size_t expected) const {
  const size_t s = static_cast<size_t>(options_.tile.tile_size_px);
  size_t bytes = std::max(collapsed_.size(), expected) * s * s * 4;
  for (const cv::Mat& m : band1_slots_) bytes += m.total() * m.elemSize();
  return bytes;
}

std::vector<TileKey> TiledBlender::Add(int64_t id, const cv::Mat& bgr, const cv::Mat& weight,
                                       cv::Point offset_px) {
  if (HasKeyframe(id)) {
    LOG(WARNING) << "TiledBlender: keyframe " << id << " already blended; use UpdateKeyframe";
    return {};
  }
  if (bgr.empty() || (bgr.type() != CV_8UC3 && bgr.type() != CV_32FC3) ||
      weight.type() != CV_32FC1 || weight.size() != bgr.size()) {
    LOG(WARNING) << "TiledBlender: keyframe " << id
                 << " needs CV_8UC3/CV_32FC3 + CV_32FC1 of one size; skipped";
    return {};
  }
  auto keyframe = std::make_unique<CachedKeyframe>(CachedKeyframe{bgr, weight, offset_px});
  if (options_.keep_keyframes && options_.quantize_keyframe_weights) {
    keyframe->weight = QuantizeWeight(weight, &keyframe->weight_scale);  // blended as cached
  }
  std::vector<TileKey> touched = Apply(*keyframe, +1.0, /*collapse=*/true);
  if (options_.keep_keyframes) {
    UpdateTileBudget();  // the tiles may have grown into the cache's borrowed room
    keyframes_.Put(id, std::move(keyframe));
  } else {
    blended_ids_.insert(id);
  }
  VLOG(1) << "TiledBlender: keyframe " << id << " blended into " << touched.size() << " tiles";
  return touched;
}

std::vector<TileKey> TiledBlender::Remove(int64_t id, bool collapse) {
  if (!options_.keep_keyframes && blended_ids_.count(id)) {
    LOG(WARNING) << "TiledBlender: keyframe " << id
                 << " cannot be removed: keep_keyframes is off (no cached patch)";
    return {};
  }
  const CachedKeyframe* keyframe = keyframes_.Get(id);  // restored if spilled
  if (!keyframe) return {};
  std::vector<TileKey> touched = Apply(*keyframe, -1.0, collapse);
  keyframes_.Erase(id);
  return touched;
}

void TiledBlender::ThrowIfSpillFailed() {
  tiles_.ThrowIfSpillFailed();
  keyframes_.ThrowIfSpillFailed();
}

std::vector<TileKey> TiledBlender::AddKeyframe(int64_t id, const cv::Mat& bgr,
                                               const cv::Mat& weight, cv::Point offset_px) {
  collapsed_.clear();  // what the caller did not take of the last call's collapses
  std::vector<TileKey> touched = Add(id, bgr, weight, offset_px);
  ThrowIfSpillFailed();
  return touched;
}

std::vector<TileKey> TiledBlender::RemoveKeyframe(int64_t id) {
  collapsed_.clear();
  std::vector<TileKey> touched = Remove(id, /*collapse=*/true);
  ThrowIfSpillFailed();
  return touched;
}

std::vector<TileKey> TiledBlender::UpdateKeyframe(int64_t id, const cv::Mat& bgr,
                                                  const cv::Mat& weight, cv::Point offset_px) {
  collapsed_.clear();
  // The removal's collapses would mostly be overwritten by the addition's: only the tiles
  // the new footprint leaves are collapsed later, by CollapseTile().
  std::vector<TileKey> dirty = Remove(id, /*collapse=*/false);
  const std::vector<TileKey> added = Add(id, bgr, weight, offset_px);
  dirty.insert(dirty.end(), added.begin(), added.end());
  SortUnique(&dirty);
  ThrowIfSpillFailed();
  return dirty;
}

const MultibandTile* TiledBlender::FindTile(int col, int row) const {
  return tiles_.Get(TileKey{col, row});
}

cv::Mat TiledBlender::CollapseTile(int col, int row) const {
  const auto fused = collapsed_.find(TileKey{col, row});
  if (fused != collapsed_.end()) {  // collapsed by the last Apply(): handed out once
    cv::Mat bgra = std::move(fused->second);
    collapsed_.erase(fused);
    return bgra;
  }
  const MultibandTile* tile = tiles_.Get(TileKey{col, row});
  if (!tile) {
    const int s = options_.tile.tile_size_px;
    return cv::Mat(s, s, CV_8UC4, cv::Scalar::all(0));
  }
  return tile->Collapse(&collapse_buffers_);  // a failed spill here is thrown by the next Add/Update/Remove
}

std::vector<TileKey> TiledBlender::TakeDirtyTiles() {
  std::vector<TileKey> dirty;
  dirty.swap(dirty_);
  SortUnique(&dirty);
  return dirty;
}

bool TiledBlender::HasTile(int col, int row) const { return tiles_.Contains(TileKey{col, row}); }

std::vector<TileKey> TiledBlender::Tiles() const {
  std::vector<TileKey> keys = tiles_.Keys();
  std::sort(keys.begin(), keys.end());
  return keys;
}

std::string TiledBlender::MemoryReport() const {
  return "tiles: " + tiles_.stats().BriefReport() +
         "; keyframe cache: " + keyframes_.stats().BriefReport();
}

bool KeyframeWeightOptions::Check(std::string* reason) const {
  auto fail = [reason](const std::string& why) {
    if (reason) *reason = why;
    return false;
  };
  auto bad = [](double v) { return !std::isfinite(v) || v < 0.0; };
  if (bad(centre_power)) return fail("centre_power must be finite and >= 0");
  if (bad(incidence_power)) return fail("incidence_power must be finite and >= 0");
  if (bad(gsd_power)) return fail("gsd_power must be finite and >= 0");
  if (!std::isfinite(gsd_ref_m) || gsd_ref_m <= 0.0) return fail("gsd_ref_m must be > 0");
  if (!std::isfinite(max_gsd_gain) || max_gsd_gain < 1.0) {
    return fail("max_gsd_gain must be finite and >= 1");
  }
  return true;
}

cv::Mat KeyframeWeight(cv::Size size, const Eigen::Matrix3d& cam_K,
                       const Eigen::Matrix3d& world_R_cam, double height_m,
                       const KeyframeWeightOptions& options) {
  std::string reason;
  if (!options.Check(&reason)) {
    LOG(WARNING) << "KeyframeWeight: " << reason;
    return cv::Mat();
  }
  const double f = 0.5 * (cam_K(0, 0) + cam_K(1, 1));
  if (size.width <= 0 || size.height <= 0 || !(height_m > 0.0) || !(f > 0.0)) return cv::Mat();
  const std::vector<double> fu = CentreFalloff(size.width, options.centre_power);
  const std::vector<double> fv = CentreFalloff(size.height, options.centre_power);
  // Ray of pixel (x, y) in the world: world_R_cam · K^-1 · (x, y, 1) = r0 + x·dx + y·dy.
  const Eigen::Matrix3d m = world_R_cam * cam_K.inverse();
  const Eigen::Vector3d dx = m.col(0), dy = m.col(1), r0 = m.col(2);
  cv::Mat weight(size, CV_32FC1);
  // The exponents 0, 1, 2 (the defaults) go two pixels at a time through SSE2 doubles, with
  // the very same IEEE operations in the same order as the scalar loop (no FMA, true
  // division and sqrt): identical weights, ~2x faster (3 divisions and a sqrt per pixel).
  auto small = [](double p) { return p == 0.0 || p == 1.0 || p == 2.0; };
  const bool simd = small(options.incidence_power) && small(options.gsd_power);
  for (int y = 0; y < size.height; ++y) {
    float* out = weight.ptr<float>(y);
    const Eigen::Vector3d row_start = r0 + dy * y;
    int x = 0;
#if defined(__SSE2__)
    if (simd) {
      const __m128d sx = _mm_set1_pd(row_start.x()), sy = _mm_set1_pd(row_start.y());
      const __m128d sz = _mm_set1_pd(row_start.z());
      const __m128d ddx = _mm_set1_pd(dx.x()), ddy = _mm_set1_pd(dx.y()), ddz = _mm_set1_pd(dx.z());
      const __m128d min_cos = _mm_set1_pd(1e-6), fv_y = _mm_set1_pd(fv[y]);
      const __m128d f2 = _mm_set1_pd(f), h2 = _mm_set1_pd(height_m);
      const __m128d ref = _mm_set1_pd(options.gsd_ref_m), max_gain = _mm_set1_pd(options.max_gsd_gain);
      auto pow012 = [](__m128d v, double p) {
        return p == 0.0 ? _mm_set1_pd(1.0) : p == 1.0 ? v : _mm_mul_pd(v, v);
      };
      for (; x + 2 <= size.width; x += 2) {
        const __m128d xd = _mm_set_pd(x + 1, x);
        const __m128d rx = _mm_add_pd(sx, _mm_mul_pd(ddx, xd));
        const __m128d ry = _mm_add_pd(sy, _mm_mul_pd(ddy, xd));
        const __m128d rz = _mm_add_pd(sz, _mm_mul_pd(ddz, xd));
        const __m128d sq = _mm_add_pd(_mm_add_pd(_mm_mul_pd(rx, rx), _mm_mul_pd(ry, ry)), _mm_mul_pd(rz, rz));
        const __m128d c = _mm_div_pd(_mm_xor_pd(rz, _mm_set1_pd(-0.0)), _mm_sqrt_pd(sq));  // -z / |r|
        const __m128d ok = _mm_cmpnle_pd(c, min_cos);  // !(cos <= 1e-6), as the scalar test
        const __m128d gsd = _mm_div_pd(h2, _mm_mul_pd(_mm_mul_pd(f2, c), c));
        const __m128d gain = _mm_min_pd(max_gain, _mm_div_pd(ref, gsd));  // std::min(ratio, max)
        const __m128d wd = _mm_mul_pd(_mm_mul_pd(_mm_mul_pd(_mm_loadu_pd(&fu[x]), fv_y),
                                                 pow012(c, options.incidence_power)),
                                      pow012(gain, options.gsd_power));
        const __m128 w = _mm_cvtpd_ps(_mm_and_pd(ok, wd));
        _mm_storel_pi(reinterpret_cast<__m64*>(out + x), w);
      }
    }
#endif
    for (; x < size.width; ++x) {
      const Eigen::Vector3d ray = row_start + dx * x;
      const double cos_inc = -ray.z() / ray.norm();  // ground normal = +z (up)
      if (cos_inc <= 1e-6) {
        out[x] = 0.0f;
        continue;
      }
      const double gsd_m = height_m / (f * cos_inc * cos_inc);
      const double gain = std::min(options.gsd_ref_m / gsd_m, options.max_gsd_gain);
      out[x] = static_cast<float>(fu[x] * fv[y] * Pow(cos_inc, options.incidence_power) *
                                  Pow(gain, options.gsd_power));
    }
  }
  return weight;
}

}  // namespace orthofuse
