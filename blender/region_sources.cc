#include "blender/region_sources.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <regex>
#include <system_error>

#include "blender/geotiff_io.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace fs = std::filesystem;

Similarity2d Similarity2d::Identity(const Eigen::Vector2d& pivot) {
  Similarity2d s;
  s.pivot_x = pivot.x();
  s.pivot_y = pivot.y();
  return s;
}

Similarity2d Similarity2d::Translation(const Eigen::Vector2d& pivot, double dx, double dy) {
  Similarity2d s = Identity(pivot);
  s.tx = dx;
  s.ty = dy;
  return s;
}

Eigen::Vector2d Similarity2d::Apply(const Eigen::Vector2d& p) const {
  const double x = p.x() - pivot_x, y = p.y() - pivot_y;
  return {pivot_x + tx + a * x - b * y, pivot_y + ty + b * x + a * y};
}

Eigen::Vector2d Similarity2d::ApplyInverse(const Eigen::Vector2d& q) const {
  const double x = q.x() - pivot_x - tx, y = q.y() - pivot_y - ty;
  const double n = a * a + b * b;
  return {pivot_x + (a * x + b * y) / n, pivot_y + (-b * x + a * y) / n};
}

Similarity2d Similarity2d::After(const Similarity2d& in) const {
  // this(p) = P + t + M (in(p) − P), in(p) = P + t' + M' (p − P)  →  P + (t + M t') + M M' (p − P).
  Similarity2d s = Identity({pivot_x, pivot_y});
  s.a = a * in.a - b * in.b;
  s.b = a * in.b + b * in.a;
  s.tx = tx + a * in.tx - b * in.ty;
  s.ty = ty + b * in.tx + a * in.ty;
  return s;
}

double Similarity2d::Scale() const { return std::hypot(a, b); }
double Similarity2d::AngleDeg() const { return std::atan2(b, a) * 180.0 / M_PI; }

std::string Similarity2d::BriefReport() const {
  char buf[160];
  std::snprintf(buf, sizeof(buf), "shift (%+.3f, %+.3f) m, rotation %+.4f deg, scale %.6f", tx, ty, AngleDeg(),
                Scale());
  return buf;
}

SessionMosaic::SessionMosaic(const std::string& dir, const TileGrid& grid) : grid_(grid) {
  std::error_code ec;
  const fs::path abs = fs::weakly_canonical(fs::absolute(dir), ec);
  dir_ = (ec ? fs::path(dir) : abs).string();
  while (dir_.size() > 1 && dir_.back() == '/') dir_.pop_back();
  name_ = fs::path(dir_).filename().string();
  static const std::regex kLevel("L([0-9]+)");
  static const std::regex kTile("(-?[0-9]+)_(-?[0-9]+)\\.tif");
  std::map<int, std::set<TileId>> by_level;
  for (const auto& level_dir : fs::directory_iterator(dir_ + "/tiles", ec)) {
    std::smatch m;
    const std::string name = level_dir.path().filename().string();
    if (!level_dir.is_directory() || !std::regex_match(name, m, kLevel)) continue;
    const int level = std::stoi(m[1]);
    if (level > grid_.options().max_level) continue;
    for (const auto& file : fs::directory_iterator(level_dir.path(), ec)) {
      const std::string fname = file.path().filename().string();
      if (std::regex_match(fname, m, kTile)) by_level[level].insert(TileId{level, std::stoi(m[1]), std::stoi(m[2])});
    }
  }
  if (by_level.empty()) {
    throw InputError(dir, "not a session folder: no tiles/L<level>/<col>_<row>.tif (run `orthofuse run` or "
                          "`orthofuse map` into it first)");
  }
  level_ = by_level.begin()->first;
  tiles_ = by_level.begin()->second;
  RasterGrid raster;
  ReadGeoRaster(TilePath(*tiles_.begin()), &raster);
  epsg_ = raster.epsg;
  if (epsg_ == 0) throw InputError(TilePath(*tiles_.begin()), "the tile has no EPSG coordinate system");
  has_weights_ = true;
  for (const TileId& t : tiles_) {
    if (!fs::exists(WeightPath(t), ec)) {
      has_weights_ = false;
      break;
    }
  }
}

TileBoundsM SessionMosaic::Bounds() const {
  TileBoundsM out{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                  -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (const TileId& t : tiles_) {
    const TileBoundsM b = grid_.TileBounds(t);
    out.x_min_m = std::min(out.x_min_m, b.x_min_m);
    out.y_min_m = std::min(out.y_min_m, b.y_min_m);
    out.x_max_m = std::max(out.x_max_m, b.x_max_m);
    out.y_max_m = std::max(out.y_max_m, b.y_max_m);
  }
  return out;
}

std::string SessionMosaic::TilePath(const TileId& t) const {
  return dir_ + "/tiles/L" + std::to_string(t.level) + "/" + std::to_string(t.col) + "_" + std::to_string(t.row) +
         ".tif";
}

std::string SessionMosaic::WeightPath(const TileId& t) const {
  return dir_ + "/weights/L" + std::to_string(t.level) + "/" + std::to_string(t.col) + "_" +
         std::to_string(t.row) + ".tif";
}

namespace {
std::string FileStamp(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) return "";
  const auto mtime = fs::last_write_time(path, ec);
  if (ec) return "";
  return std::to_string(size) + ":" + std::to_string(mtime.time_since_epoch().count());
}
}  // namespace

std::string SessionMosaic::TileStamp(const TileId& t) const {
  std::string stamp = FileStamp(TilePath(t));
  if (stamp.empty()) return stamp;
  if (has_weights_) stamp += "+" + FileStamp(WeightPath(t));
  return stamp;
}

cv::Mat RegionTileCache::Get(int session, const SessionMosaic& s, const TileId& t, bool weight) {
  const Key key{session, t.level, t.col, t.row, weight};
  const auto it = entries_.find(key);
  if (it != entries_.end()) {
    lru_.splice(lru_.begin(), lru_, it->second.second);
    return it->second.first;
  }
  cv::Mat image;
  if (s.tiles().count(t)) {
    if (!weight) {
      RasterGrid grid;
      image = ReadGeoRaster(s.TilePath(t), &grid);
      if (image.type() == CV_8UC3) cv::cvtColor(image, image, cv::COLOR_BGR2BGRA);
    } else if (s.has_weights()) {
      FloatRaster raster = ReadFloatRaster(s.WeightPath(t));
      image = raster.values;
      cv::patchNaNs(image, 0.0);
    }
  }
  const size_t bytes = image.total() * image.elemSize() + 64;
  lru_.push_front(key);
  entries_[key] = {image, lru_.begin()};
  bytes_ += bytes;
  while (bytes_ > budget_ && lru_.size() > 1) {
    const Key old = lru_.back();
    lru_.pop_back();
    const auto e = entries_.find(old);
    bytes_ -= e->second.first.total() * e->second.first.elemSize() + 64;
    entries_.erase(e);
  }
  peak_ = std::max(peak_, bytes_);
  return image;
}

cv::Rect TileWindowPx(const TileGrid& grid, const TileId& tile, int apron_px) {
  const int n = grid.tile_px();
  return cv::Rect(tile.col * n - apron_px, (-tile.row - 1) * n - apron_px, n + 2 * apron_px, n + 2 * apron_px);
}

namespace {

// Session global px (centre convention: index i ↔ centre i + 0.5) of region window pixel
// index (u, v): src = A · (u, v) + c.
struct WindowMap {
  cv::Matx22d A;
  cv::Vec2d c;
  cv::Rect src_rect;  // session global px the window reads (bilinear support included)
  bool integer_shift = false;
  cv::Point shift;    // integer_shift: src = (u, v) + shift
};

WindowMap MapWindow(const SessionMosaic& s, const Similarity2d& sim, const TileGrid& grid, int region_level,
                    const cv::Rect& win) {
  const double g = grid.GsdM(region_level), gs = grid.GsdM(s.level());
  auto src_of = [&](double u, double v) {  // continuous coordinates (corner convention)
    const Eigen::Vector2d region_m((win.x + u) * g, -(win.y + v) * g);
    const Eigen::Vector2d q = sim.ApplyInverse(region_m);
    return cv::Vec2d(q.x() / gs, -q.y() / gs);
  };
  const cv::Vec2d o = src_of(0, 0);
  WindowMap m;
  // d(session px)/d(window px), exactly (an identity at the same level gives exactly I).
  const double f = g / (gs * (sim.a * sim.a + sim.b * sim.b));
  m.A = cv::Matx22d(f * sim.a, -f * sim.b, f * sim.b, f * sim.a);
  // Centre convention: src_idx + 0.5 = o + A (u + 0.5, v + 0.5).
  m.c = o + m.A * cv::Vec2d(0.5, 0.5) - cv::Vec2d(0.5, 0.5);
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& [u, v] : {std::pair<double, double>{0, 0}, {win.width, 0}, {0, win.height}, {win.width, win.height}}) {
    const cv::Vec2d p = src_of(u, v);
    x0 = std::min(x0, p[0]);
    y0 = std::min(y0, p[1]);
    x1 = std::max(x1, p[0]);
    y1 = std::max(y1, p[1]);
  }
  const bool same_scale = std::fabs(m.A(0, 0) - 1) < 1e-12 && std::fabs(m.A(1, 1) - 1) < 1e-12 &&
                          std::fabs(m.A(0, 1)) < 1e-12 && std::fabs(m.A(1, 0)) < 1e-12;
  if (same_scale && std::fabs(m.c[0] - std::round(m.c[0])) < 1e-6 && std::fabs(m.c[1] - std::round(m.c[1])) < 1e-6) {
    m.integer_shift = true;
    m.shift = cv::Point(static_cast<int>(std::lround(m.c[0])), static_cast<int>(std::lround(m.c[1])));
    m.src_rect = cv::Rect(m.shift.x, m.shift.y, win.width, win.height);
  } else {
    const int ix0 = static_cast<int>(std::floor(x0)) - 2, iy0 = static_cast<int>(std::floor(y0)) - 2;
    m.src_rect = cv::Rect(ix0, iy0, static_cast<int>(std::ceil(x1)) + 2 - ix0, static_cast<int>(std::ceil(y1)) + 2 - iy0);
  }
  return m;
}

int FloorDiv(int a, int n) { return a >= 0 ? a / n : -((-a + n - 1) / n); }

// Tiles (session level) meeting global px rect r.
std::vector<TileId> TilesOfRect(const SessionMosaic& s, int tile_px, const cv::Rect& r) {
  std::vector<TileId> out;
  if (r.empty()) return out;
  for (int kr = FloorDiv(r.y, tile_px); kr <= FloorDiv(r.y + r.height - 1, tile_px); ++kr) {
    for (int c = FloorDiv(r.x, tile_px); c <= FloorDiv(r.x + r.width - 1, tile_px); ++c) {
      const TileId t{s.level(), c, -kr - 1};
      if (s.tiles().count(t)) out.push_back(t);
    }
  }
  return out;
}

// Session global px rect r assembled from its tiles (zeros where it has none).
cv::Mat Assemble(const SessionMosaic& s, int index, const cv::Rect& r, int tile_px, RegionTileCache* cache,
                 bool weight) {
  cv::Mat out(r.size(), weight ? CV_32F : CV_8UC4, cv::Scalar::all(0));
  for (const TileId& t : TilesOfRect(s, tile_px, r)) {
    const cv::Mat image = cache->Get(index, s, t, weight);
    if (image.empty()) continue;
    const cv::Rect tile_rect(t.col * tile_px, (-t.row - 1) * tile_px, tile_px, tile_px);
    const cv::Rect both = tile_rect & r;
    image(both - tile_rect.tl()).copyTo(out(both - r.tl()));
  }
  return out;
}

}  // namespace

std::vector<TileId> SourceTilesOfWindow(const SessionMosaic& s, const Similarity2d& sim, const TileGrid& grid,
                                        int region_level, const cv::Rect& window_px) {
  return TilesOfRect(s, grid.tile_px(), MapWindow(s, sim, grid, region_level, window_px).src_rect);
}

WarpedWindow WarpSessionWindow(const SessionMosaic& s, int index, const Similarity2d& sim, const TileGrid& grid,
                               int region_level, const cv::Rect& win, RegionTileCache* cache, bool want_weight) {
  const WindowMap m = MapWindow(s, sim, grid, region_level, win);
  WarpedWindow out;
  const bool weight = want_weight && s.has_weights();
  if (TilesOfRect(s, grid.tile_px(), m.src_rect).empty()) {
    out.bgra = cv::Mat(win.size(), CV_8UC4, cv::Scalar::all(0));
    out.covered = cv::Mat(win.size(), CV_8U, cv::Scalar(0));
    if (weight) out.weight = cv::Mat(win.size(), CV_32F, cv::Scalar(0));
    return out;
  }
  const cv::Mat src = Assemble(s, index, m.src_rect, grid.tile_px(), cache, false);
  const cv::Mat src_w = weight ? Assemble(s, index, m.src_rect, grid.tile_px(), cache, true) : cv::Mat();
  if (m.integer_shift) {
    out.bgra = src;
    out.weight = src_w;
  } else {
    // dst(u, v) = src(A (u, v) + c − src_rect.tl()).
    const cv::Matx23d M(m.A(0, 0), m.A(0, 1), m.c[0] - m.src_rect.x, m.A(1, 0), m.A(1, 1), m.c[1] - m.src_rect.y);
    cv::warpAffine(src, out.bgra, cv::Mat(M), win.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_CONSTANT, cv::Scalar::all(0));
    if (weight) {
      cv::warpAffine(src_w, out.weight, cv::Mat(M), win.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                     cv::BORDER_CONSTANT, cv::Scalar::all(0));
    }
  }
  cv::extractChannel(out.bgra, out.covered, 3);
  cv::compare(out.covered, 255, out.covered, cv::CMP_EQ);
  out.covered_px = cv::countNonZero(out.covered);
  if (weight) {
    cv::Mat w;
    out.weight.copyTo(w);
    out.weight = cv::Mat(win.size(), CV_32F, cv::Scalar(0));
    w.copyTo(out.weight, out.covered);
  }
  return out;
}

}  // namespace orthofuse
