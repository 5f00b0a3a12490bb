#include "blender/region_merge.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <glog/logging.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <system_error>

#include "blender/internal/region_merge_impl.h"
#include "blender/mosaic_export.h"
#include "blender/tile_writer.h"
#include "core/base/input_error.h"
#include "core/base/io_error.h"
#include "core/base/median.h"

namespace orthofuse {
namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace region_merge_internal;  // NOLINT: this module's own helpers

namespace region_merge_internal {

using Clock = std::chrono::steady_clock;

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteTextAtomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw IoError(path, "write failed", errno);
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw IoError(path, "cannot rename " + tmp + " into place: " + ec.message());
}


std::string Num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

json SimToJson(const Similarity2d& s) {
  return json{{"pivot_x_m", s.pivot_x}, {"pivot_y_m", s.pivot_y}, {"a", s.a}, {"b", s.b}, {"tx_m", s.tx},
              {"ty_m", s.ty}, {"scale", s.Scale()}, {"rotation_deg", s.AngleDeg()}};
}

Similarity2d SimFromJson(const json& j) {
  Similarity2d s;
  s.pivot_x = j.at("pivot_x_m").get<double>();
  s.pivot_y = j.at("pivot_y_m").get<double>();
  s.a = j.at("a").get<double>();
  s.b = j.at("b").get<double>();
  s.tx = j.at("tx_m").get<double>();
  s.ty = j.at("ty_m").get<double>();
  return s;
}

json SessionToJson(const RegionSession& s) {
  return json{{"dir", s.dir},
              {"name", s.name},
              {"region_from_session", SimToJson(s.region_from_session)},
              {"gain_bgr", {s.gain[0], s.gain[1], s.gain[2]}},
              {"registered_to", s.registered_to},
              {"windows", s.windows},
              {"windows_used", s.windows_used},
              {"disagreement_before_px", s.before_px},
              {"disagreement_after_px", s.after_px}};
}

RegionSession SessionFromJson(const json& j) {
  RegionSession s;
  s.dir = j.at("dir").get<std::string>();
  s.name = j.at("name").get<std::string>();
  s.region_from_session = SimFromJson(j.at("region_from_session"));
  const json& g = j.at("gain_bgr");
  s.gain = cv::Vec3d(g.at(0).get<double>(), g.at(1).get<double>(), g.at(2).get<double>());
  s.registered_to = j.value("registered_to", "");
  s.windows = j.value("windows", 0);
  s.windows_used = j.value("windows_used", 0);
  s.before_px = j.value("disagreement_before_px", -1.0);
  s.after_px = j.value("disagreement_after_px", -1.0);
  return s;
}

// Multiband helpers on float images.
void PushPullFill(const cv::Mat& colour, const cv::Mat& covered, cv::Mat* filled) {
  std::vector<cv::Mat> p, m;
  cv::Mat m0;
  covered.convertTo(m0, CV_32F, 1.0 / 255);
  cv::Mat p0;
  cv::Mat m3;
  cv::merge(std::vector<cv::Mat>{m0, m0, m0}, m3);
  cv::multiply(colour, m3, p0);
  p.push_back(p0);
  m.push_back(m0);
  while (p.back().cols > 8 && p.back().rows > 8) {
    cv::Mat pd, md;
    cv::pyrDown(p.back(), pd);
    cv::pyrDown(m.back(), md);
    p.push_back(pd);
    m.push_back(md);
  }
  // Coarsest: normalise, the mean colour where nothing is covered.
  const double total_m = cv::sum(m.back())[0];
  const cv::Scalar mean = total_m > 0 ? cv::sum(p.back()) / total_m : cv::Scalar::all(0);
  cv::Mat c(p.back().size(), CV_32FC3, mean);
  for (int l = static_cast<int>(p.size()) - 1; l >= 0; --l) {
    if (l < static_cast<int>(p.size()) - 1) {
      cv::Mat up;
      cv::pyrUp(c, up, p[l].size());
      c = up;
    }
    for (int y = 0; y < c.rows; ++y) {
      const cv::Vec3f* pr = p[l].ptr<cv::Vec3f>(y);
      const float* mr = m[l].ptr<float>(y);
      cv::Vec3f* cr = c.ptr<cv::Vec3f>(y);
      for (int x = 0; x < c.cols; ++x) {
        if (mr[x] > 1e-3f) cr[x] = pr[x] / mr[x];
      }
    }
  }
  // Covered pixels exactly as given.
  *filled = c;
  colour.copyTo(*filled, covered);
}

}  // namespace

bool RegionMergeOptions::Check(std::string* reason) const {
  auto bad = [&](const std::string& r) {
    if (reason != nullptr) *reason = r;
    return false;
  };
  if (num_bands < 1 || num_bands > 7) return bad("num_bands must be in [1, 7]");
  if (memory_budget_mb < 16) return bad("memory_budget_mb must be >= 16");
  if (!(min_gain > 0 && min_gain <= 1 && max_gain >= 1)) return bad("min_gain must be in (0, 1], max_gain >= 1");
  if (!(gain_prior_pixels >= 0)) return bad("gain_prior_pixels must be >= 0");
  return coreg.Check(reason);
}

std::string TileRangeSummary::BriefReport() const {
  char buf[256];
  std::snprintf(buf, sizeof(buf),
                "range %d/%d: %lld tiles, %lld written (%lld blended across flights), %lld already current, "
                "%lld empty, %.1f s, tile cache peak %.1f MiB",
                k, n, static_cast<long long>(tiles), static_cast<long long>(written), static_cast<long long>(blended),
                static_cast<long long>(skipped), static_cast<long long>(empty), seconds, cache_peak_bytes / 1048576.0);
  return buf;
}

std::string AgreementReport::BriefReport() const {
  if (windows == 0) return "no overlap measured";
  char buf[160];
  std::snprintf(buf, sizeof(buf), "median %.2f px, p90 %.2f px over %d windows of %d session pairs", median_px,
                p90_px, windows, pairs);
  return buf;
}

void ParseTileRange(const std::string& text, int* k, int* n) {
  const size_t slash = text.find('/');
  try {
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    size_t used = 0;
    *k = std::stoi(text.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("K");
    *n = std::stoi(text.substr(slash + 1), &used);
    if (used != text.size() - slash - 1) throw std::invalid_argument("N");
  } catch (const std::exception&) {
    throw InputError("--tiles", "expected K/N with integers 0 <= K < N, got \"" + text + "\"");
  }
  if (*n < 1 || *k < 0 || *k >= *n) {
    throw InputError("--tiles", "expected K/N with 0 <= K < N, got \"" + text + "\"");
  }
}


RegionMerger::RegionMerger(const std::string& region_dir, const std::vector<std::string>& session_dirs,
                           const RegionMergeOptions& options, const TileGrid& grid)
    : impl_(std::make_unique<Impl>()), grid_(grid) {
  std::string reason;
  if (!options.Check(&reason)) throw std::invalid_argument("merge options: " + reason);
  std::error_code ec;
  fs::create_directories(region_dir, ec);
  if (!fs::is_directory(region_dir, ec)) throw IoError(region_dir, "cannot create the region folder: " + ec.message());
  region_dir_ = fs::weakly_canonical(fs::absolute(region_dir), ec).string();
  while (region_dir_.size() > 1 && region_dir_.back() == '/') region_dir_.pop_back();
  impl_->options = options;
  impl_->given = session_dirs;
  impl_->cache = std::make_unique<RegionTileCache>(static_cast<size_t>(options.memory_budget_mb) << 19);
}

RegionMerger::~RegionMerger() = default;

namespace region_merge_internal {

std::set<TileId> RegionTilesOf(const SessionMosaic& s, const Similarity2d& sim, const TileGrid& grid, int level) {
  std::set<TileId> out;
  for (const TileId& t : s.tiles()) {
    const TileBoundsM b = grid.TileBounds(t);
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (const Eigen::Vector2d& c : {Eigen::Vector2d(b.x_min_m, b.y_min_m), Eigen::Vector2d(b.x_max_m, b.y_min_m),
                                     Eigen::Vector2d(b.x_min_m, b.y_max_m), Eigen::Vector2d(b.x_max_m, b.y_max_m)}) {
      const Eigen::Vector2d p = sim.Apply(c);
      x0 = std::min(x0, p.x());
      y0 = std::min(y0, p.y());
      x1 = std::max(x1, p.x());
      y1 = std::max(y1, p.y());
    }
    const double eps = 1e-6;
    for (const TileId& r : grid.TilesCovering(level, x0 + eps, y0 + eps, x1 - eps, y1 - eps)) out.insert(r);
  }
  return out;
}

std::vector<TileId> Common(const std::set<TileId>& a, const std::set<TileId>& b) {
  std::vector<TileId> out;
  std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(out));
  return out;
}

}  // namespace

const std::vector<TileId>& RegionMerger::Tiles() {
  Impl& m = *impl_;
  Plan();
  if (m.tiles_done) return m.tiles;
  std::set<TileId> all;
  for (const auto& s : m.region_tiles) all.insert(s.begin(), s.end());
  m.tiles.assign(all.begin(), all.end());
  std::sort(m.tiles.begin(), m.tiles.end(), [](const TileId& a, const TileId& b) {
    return std::tie(b.row, a.col) < std::tie(a.row, b.col);
  });
  m.tiles_done = true;
  return m.tiles;
}

namespace {
std::string KeyPath(const std::string& region, const TileId& t) {
  return region + "/state/L" + std::to_string(t.level) + "/" + std::to_string(t.col) + "_" + std::to_string(t.row) +
         ".key";
}
}  // namespace

namespace {
// Written after a tile's key when nothing covers its core (no tile file is expected).
constexpr const char* kEmptyMark = "empty\n";
}  // namespace

std::string RegionMerger::TileKeyOf(const TileId& tile, std::vector<size_t>* inputs) {
  Impl& m = *impl_;
  const RegionPlan& plan = Plan();
  const cv::Rect win = TileWindowPx(grid_, tile, m.Apron());
  std::string key = "orthofuse merge 1: level " + std::to_string(plan.level) + ", bands " +
                    std::to_string(plan.num_bands) + ", weights " + plan.weights + "\n";
  for (size_t i = 0; i < m.mosaics.size(); ++i) {
    const RegionSession& e = plan.sessions[i];
    const std::vector<TileId> src = SourceTilesOfWindow(*m.mosaics[i], e.region_from_session, grid_, plan.level, win);
    if (src.empty()) continue;
    if (inputs != nullptr) inputs->push_back(i);
    const Similarity2d& s = e.region_from_session;
    key += e.dir + " " + Num(s.a) + " " + Num(s.b) + " " + Num(s.tx) + " " + Num(s.ty) + " gain " + Num(e.gain[0]) +
           " " + Num(e.gain[1]) + " " + Num(e.gain[2]) + ":";
    for (const TileId& t : src) key += " " + t.ToString() + "=" + m.mosaics[i]->TileStamp(t);
    key += "\n";
  }
  return key;
}

cv::Mat RegionMerger::MergeTile(const TileId& tile, std::string* key_out) {
  Impl& m = *impl_;
  const RegionPlan& plan = Plan();
  const int apron = m.Apron();
  const cv::Rect win = TileWindowPx(grid_, tile, apron);
  std::vector<size_t> inputs;
  const std::string key = TileKeyOf(tile, &inputs);
  if (key_out != nullptr) *key_out = key;
  if (inputs.empty()) return cv::Mat();
  const bool session_weights = plan.weights == "session";
  struct Input {
    WarpedWindow w;
    cv::Vec3d gain;
  };
  std::vector<Input> in;
  const cv::Rect core(apron, apron, grid_.tile_px(), grid_.tile_px());
  bool any_core = false;
  for (size_t i : inputs) {
    WarpedWindow w = WarpSessionWindow(*m.mosaics[i], static_cast<int>(i), plan.sessions[i].region_from_session,
                                       grid_, plan.level, win, m.cache.get(), session_weights);
    if (w.covered_px == 0) continue;
    any_core = any_core || cv::countNonZero(w.covered(core)) > 0;
    in.push_back(Input{std::move(w), plan.sessions[i].gain});
  }
  if (!any_core) return cv::Mat();
  if (in.size() == 1) {
    cv::Mat out = in[0].w.bgra(core).clone();
    const cv::Vec3d gn = in[0].gain;
    if (gn != cv::Vec3d(1, 1, 1)) {
      std::vector<cv::Mat> ch;
      cv::split(out, ch);
      for (int c = 0; c < 3; ++c) ch[c].convertTo(ch[c], CV_8U, gn[c]);
      cv::merge(ch, out);
    }
    return out;
  }
  // Normalised multiband blending over the window.
  const int bands = plan.num_bands;
  std::vector<cv::Size> sizes{win.size()};
  for (int b = 1; b < bands; ++b) sizes.push_back(cv::Size((sizes.back().width + 1) / 2, (sizes.back().height + 1) / 2));
  std::vector<cv::Mat> num(bands), den(bands);
  for (int b = 0; b < bands; ++b) {
    num[b] = cv::Mat(sizes[b], CV_32FC3, cv::Scalar::all(0));
    den[b] = cv::Mat(sizes[b], CV_32F, cv::Scalar(0));
  }
  cv::Mat any_covered(win.size(), CV_8U, cv::Scalar(0));
  const double cap = std::max(1, apron * 2 / 3);
  for (Input& input : in) {
    any_covered |= input.w.covered;
    cv::Mat colour;
    cv::cvtColor(input.w.bgra, colour, cv::COLOR_BGRA2BGR);
    colour.convertTo(colour, CV_32FC3);
    cv::multiply(colour, cv::Scalar(input.gain[0], input.gain[1], input.gain[2]), colour);
    cv::Mat filled;
    PushPullFill(colour, input.w.covered, &filled);
    cv::Mat weight;
    if (session_weights && !input.w.weight.empty()) {
      weight = input.w.weight;
    } else {
      cv::distanceTransform(input.w.covered, weight, cv::DIST_L2, 3);
      cv::min(weight, cap, weight);
      weight = (weight + 0.5) / (cap + 0.5);
      cv::Mat masked(weight.size(), CV_32F, cv::Scalar(0));
      weight.copyTo(masked, input.w.covered);
      weight = masked;
    }
    // Gaussian pyramid of the weight, Laplacian of the colour, accumulated per band.
    cv::Mat gw = weight, gc = filled;
    for (int b = 0; b < bands; ++b) {
      cv::Mat lap;
      cv::Mat next_c, next_w;
      if (b + 1 < bands) {
        cv::pyrDown(gc, next_c, sizes[b + 1]);
        cv::pyrDown(gw, next_w, sizes[b + 1]);
        cv::Mat up;
        cv::pyrUp(next_c, up, sizes[b]);
        lap = gc - up;
      } else {
        lap = gc;
      }
      cv::Mat w3;
      cv::merge(std::vector<cv::Mat>{gw, gw, gw}, w3);
      cv::Mat prod;
      cv::multiply(lap, w3, prod);
      num[b] += prod;
      den[b] += gw;
      gc = next_c;
      gw = next_w;
    }
  }
  cv::Mat result;
  for (int b = bands - 1; b >= 0; --b) {
    cv::Mat d = den[b].clone();
    cv::Mat zero = d <= 1e-12;
    d.setTo(1, zero);
    cv::Mat d3;
    cv::merge(std::vector<cv::Mat>{d, d, d}, d3);
    cv::Mat band;
    cv::divide(num[b], d3, band);
    band.setTo(cv::Scalar::all(0), zero);
    if (result.empty()) {
      result = band;
    } else {
      cv::Mat up;
      cv::pyrUp(result, up, sizes[b]);
      result = up + band;
    }
  }
  cv::Mat bgr8;
  result(core).convertTo(bgr8, CV_8UC3);
  cv::Mat out;
  cv::cvtColor(bgr8, out, cv::COLOR_BGR2BGRA);
  const cv::Mat cov = any_covered(core);
  out.setTo(cv::Scalar::all(0), ~cov);
  std::vector<cv::Mat> ch;
  cv::split(out, ch);
  ch[3] = cov.clone();
  cv::merge(ch, out);
  return out;
}

TileRangeSummary RegionMerger::MergeRange(int k, int n) {
  Impl& m = *impl_;
  const auto t0 = Clock::now();
  if (n < 1 || k < 0 || k >= n) throw std::invalid_argument("MergeRange: need 0 <= k < n");
  const RegionPlan& plan = Plan();
  const std::vector<TileId>& tiles = Tiles();
  TileRangeSummary s;
  s.k = k;
  s.n = n;
  const size_t begin = tiles.size() * static_cast<size_t>(k) / n, end = tiles.size() * static_cast<size_t>(k + 1) / n;
  s.tiles = static_cast<int64_t>(end - begin);
  TileWriter writer(region_dir_, plan.epsg, grid_);
  std::error_code ec;
  for (size_t i = begin; i < end; ++i) {
    const TileId& t = tiles[i];
    // The key first (file stamps only): an unchanged tile is not read at all.
    const std::string key = TileKeyOf(t, nullptr);
    const std::string key_path = KeyPath(region_dir_, t);
    const std::string have = fs::exists(key_path, ec) ? ReadText(key_path) : "";
    if ((have == key && fs::exists(writer.TilePath(t), ec)) || have == key + kEmptyMark) {
      ++s.skipped;
      continue;
    }
    std::string made_key;
    const cv::Mat bgra = MergeTile(t, &made_key);
    fs::create_directories(fs::path(key_path).parent_path(), ec);
    if (bgra.empty()) {
      ++s.empty;
      fs::remove(writer.TilePath(t), ec);
      WriteTextAtomic(key_path, made_key + kEmptyMark);
      continue;
    }
    writer.WriteTile(t, bgra);
    WriteTextAtomic(key_path, made_key);
    ++s.written;
    size_t contributors = 0;
    for (char c : made_key) contributors += c == '\n';
    if (contributors > 2) ++s.blended;
  }
  s.cache_peak_bytes = m.cache->peak_bytes();
  s.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return s;
}

std::string RegionMerger::Finish(bool* skipped) {
  const RegionPlan& plan = Plan();
  const std::vector<TileId>& tiles = Tiles();
  std::error_code ec;
  int64_t stale = 0;
  std::string all_keys;
  for (const TileId& t : tiles) {
    const std::string key = TileKeyOf(t, nullptr);
    const std::string key_path = KeyPath(region_dir_, t);
    const std::string have = fs::exists(key_path, ec) ? ReadText(key_path) : "";
    if (have != key && have != key + kEmptyMark) ++stale;
    all_keys += key;
  }
  if (stale > 0) {
    throw InputError(region_dir_, std::to_string(stale) + " of " + std::to_string(tiles.size()) +
                                      " tiles are not merged yet (or their sessions changed): run every "
                                      "`orthofuse merge ... --tiles K/N` range first");
  }
  const std::string finish_key_path = region_dir_ + "/state/finish.key";
  const std::string finish_key = std::to_string(std::hash<std::string>()(all_keys)) + " " +
                                 std::to_string(tiles.size()) + "\n";
  const std::string cog = region_dir_ + "/mosaic.tif";
  if (fs::exists(cog, ec) && fs::exists(region_dir_ + "/mosaic.vrt", ec) && fs::exists(finish_key_path, ec) &&
      ReadText(finish_key_path) == finish_key) {
    if (skipped != nullptr) *skipped = true;
    return cog;
  }
  TileWriter writer(region_dir_, plan.epsg, grid_);
  writer.UpdateVrt();
  ExportCog(region_dir_, cog);
  fs::create_directories(region_dir_ + "/state", ec);
  WriteTextAtomic(finish_key_path, finish_key);
  if (skipped != nullptr) *skipped = false;
  return cog;
}

AgreementReport RegionMerger::MeasureAgreement(bool corrected) {
  Impl& m = *impl_;
  const RegionPlan& plan = Plan();
  AgreementReport r;
  std::vector<double> all;
  for (size_t i = 0; i < m.mosaics.size(); ++i) {
    for (size_t j = i + 1; j < m.mosaics.size(); ++j) {
      const Similarity2d si = corrected ? plan.sessions[i].region_from_session : Similarity2d::Identity(plan.pivot);
      const Similarity2d sj = corrected ? plan.sessions[j].region_from_session : Similarity2d::Identity(plan.pivot);
      const std::vector<TileId> common =
          Common(RegionTilesOf(*m.mosaics[i], si, grid_, plan.level), RegionTilesOf(*m.mosaics[j], sj, grid_, plan.level));
      if (common.empty()) continue;
      const std::vector<OverlapShift> d =
          MeasureOverlapShifts(*m.mosaics[i], static_cast<int>(i), si, *m.mosaics[j], static_cast<int>(j), sj, common,
                               grid_, plan.level, m.cache.get(), m.options.coreg);
      if (d.empty()) continue;
      ++r.pairs;
      for (const OverlapShift& s : d) all.push_back(std::hypot(s.shift_px.x, s.shift_px.y));
    }
  }
  r.windows = static_cast<int>(all.size());
  if (!all.empty()) {
    r.median_px = Median(all);
    std::sort(all.begin(), all.end());
    r.p90_px = all[std::min(all.size() - 1, all.size() * 9 / 10)];
  }
  return r;
}

}  // namespace orthofuse
