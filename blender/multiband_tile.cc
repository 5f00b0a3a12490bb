#include "blender/multiband_tile.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <new>
#include <vector>

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>
#if defined(__linux__)
#include <sys/mman.h>
#include <unistd.h>
#endif
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "blender/internal/collapsed_tile_pool.h"
#include "blender/internal/multiband_kernels.h"
#include "blender/internal/multiband_tile_pyr_up.h"
#include "blender/tile_store.h"

namespace orthofuse {
namespace {

using multiband_internal::AccumulateBandRow;
using multiband_internal::AddScaled;
using multiband_internal::BandPass;
using multiband_internal::FinalRow;
using multiband_internal::Normalise;
using multiband_internal::OwnPyrUp;
using multiband_internal::Premultiply;
using multiband_internal::PyrUp4;
#if defined(__SSE2__)
using multiband_internal::PyrUpPairs;
#endif

// Context margin around a patch, in pixels of the coarsest band (see BuildContributionPyramid).
constexpr int kMarginCoarsePx = 4;

int FloorTo(int v, int q) { return (v >= 0 ? v / q : -((-v + q - 1) / q)) * q; }
int CeilTo(int v, int q) { return -FloorTo(-v, q); }

// Level-0 rect `r` (aligned to 2^b) seen at band b.
cv::Rect AtBand(const cv::Rect& r, int b) {
  return cv::Rect(r.x >> b, r.y >> b, r.width >> b, r.height >> b);
}

// A size x CV_32FC4 view into *storage, reallocated (with slack) only when it must grow:
// fresh multi-megabyte buffers cost more in page faults than the pyramid arithmetic.
cv::Mat View(cv::Mat* storage, cv::Size size) {
  if (storage->rows < size.height || storage->cols < size.width) {
    storage->create(std::max(storage->rows, (size.height + 63) / 64 * 64),
                    std::max(storage->cols, (size.width + 63) / 64 * 64), CV_32FC4);
  }
  return (*storage)(cv::Rect(cv::Point(0, 0), size));
}

// Zeros `base` outside `inner`.
void ZeroOutside(const cv::Rect& inner, cv::Mat* base) {
  const cv::Scalar zero = cv::Scalar::all(0);
  (*base)(cv::Rect(0, 0, base->cols, inner.y)).setTo(zero);
  (*base)(cv::Rect(0, inner.br().y, base->cols, base->rows - inner.br().y)).setTo(zero);
  (*base)(cv::Rect(0, inner.y, inner.x, inner.height)).setTo(zero);
  (*base)(cv::Rect(inner.br().x, inner.y, base->cols - inner.br().x, inner.height)).setTo(zero);
}

bool ValidPatch(const cv::Mat& bgr, const cv::Mat& weight, int num_bands) {
  return !bgr.empty() && (bgr.type() == CV_8UC3 || bgr.type() == CV_32FC3) &&
         weight.type() == CV_32FC1 && weight.size() == bgr.size() && num_bands >= 1 &&
         num_bands <= 8;
}

}  // namespace

void PyrUpExact(const cv::Mat& src, cv::Mat* dst) { PyrUp4(src, dst); }

cv::Rect ContributionRegion(cv::Size size, cv::Point offset_px, int num_bands) {
  // Aligning to q = 2^(B-1) makes every band an exact halving on the global band grid. The
  // margin keeps the coarse weight tails (they spread < 2 coarse px past the patch) plus a
  // ring of >= 2 empty coarse px, so that pyrUp's border reflection here reads the same
  // zeros as Collapse() reads on the open canvas: one contribution then collapses exactly.
  const int q = 1 << (num_bands - 1);
  const int margin = kMarginCoarsePx * q;
  const int x0 = FloorTo(offset_px.x - margin, q), y0 = FloorTo(offset_px.y - margin, q);
  const int x1 = CeilTo(offset_px.x + size.width + margin, q);
  const int y1 = CeilTo(offset_px.y + size.height + margin, q);
  return cv::Rect(x0, y0, x1 - x0, y1 - y0);
}

bool PyramidBuilder::Start(const cv::Mat& bgr, const cv::Mat& weight, cv::Point offset_px,
                           int num_bands) {
  pyramid_.bands.clear();
  bgr_ = weight_ = filled1_ = cv::Mat();
  if (!ValidPatch(bgr, weight, num_bands)) {
    LOG(WARNING) << "BuildContributionPyramid: need CV_8UC3/CV_32FC3 + CV_32FC1 of one size"
                 << " and 1..8 bands; got types " << bgr.type() << ", " << weight.type();
    return false;
  }
  pyramid_.region_px = ContributionRegion(bgr.size(), offset_px, num_bands);
  inner_ = cv::Rect(offset_px - pyramid_.region_px.tl(), bgr.size());
  // Each band is computed in place over its Gaussian level (no longer needed once every
  // coarser level exists), which saves a buffer as large as the pyramid.
  gauss_storage_.resize(num_bands);
  pyramid_.bands.resize(num_bands);
  return true;
}

cv::Mat PyramidBuilder::BandPasses(int last) {
  // Coarse to fine: band b = (N_b - up(N_{b+1})) · G_b(w), N = filled normalised colour.
  const int top = pyramid_.num_bands() - 1;
  cv::Mat coarser;
  for (int b = top; b >= last; --b) {
    cv::Mat& band = pyramid_.bands[b];  // holds the Gaussian level, overwritten in place
    cv::Mat filled = b > 0 ? View(&filled_storage_[b % 2], band.size()) : cv::Mat();
    if (b == top) {
      BandPass(band, nullptr, b > 0 ? &filled : nullptr, &band);
    } else if (OwnPyrUp(coarser) && band.cols == 2 * coarser.cols && band.rows == 2 * coarser.rows) {
      // Each pair of upsampled rows goes through the band pass at once, from the cache: no
      // upsampled level is written whole and read back (band 1's is ~10 MB at 1080p).
      cv::Mat up = View(&up_storage_, cv::Size(band.cols, 2));
#if defined(__SSE2__)
      PyrUpPairs(coarser, [&up](int y) { return up.ptr<float>(y & 1); }, [&](int y) {
        const cv::Range rows(2 * y, 2 * y + 2);
        cv::Mat out = band.rowRange(rows), fill = b > 0 ? filled.rowRange(rows) : cv::Mat();
        BandPass(out, &up, b > 0 ? &fill : nullptr, &out);
      });
#endif
    } else {
      cv::Mat up = View(&up_storage_, band.size());
      PyrUp4(coarser, &up);
      BandPass(band, &up, b > 0 ? &filled : nullptr, &band);
    }
    coarser = filled;
  }
  return coarser;
}

const ContributionPyramid& PyramidBuilder::Build(const cv::Mat& bgr, const cv::Mat& weight,
                                                 cv::Point offset_px, int num_bands) {
  if (!Start(bgr, weight, offset_px, num_bands)) return pyramid_;
  cv::Size size = pyramid_.region_px.size();
  for (int b = 0; b < num_bands; ++b, size = cv::Size(size.width / 2, size.height / 2)) {
    pyramid_.bands[b] = View(&gauss_storage_[b], size);
  }
  std::vector<cv::Mat>& gauss = pyramid_.bands;
  ZeroOutside(inner_, &gauss[0]);
  Premultiply(bgr, weight, inner_, &gauss[0]);
  for (int b = 1; b < num_bands; ++b) cv::pyrDown(gauss[b - 1], gauss[b], gauss[b].size());
  BandPasses(0);
  return pyramid_;
}

// Rows of band 1 per strip of Gauss1ByStrips and rows of band 0 per strip of
// ForEachBand0Strip: a strip of a 1080p region's level 0 is ~0.6 MB, in the L2/L3 cache; the
// recomputed context rows (2 of 32 level-0 rows, 2 of 16 band-1 rows for pyrUp) cost ~12 %.
constexpr int kDownStripRows = 16;
constexpr int kBandStripRows = 16;

void PyramidBuilder::PremultiplyRows(int y0, cv::Mat* out) const {
  const cv::Rect in = inner_ & cv::Rect(0, y0, out->cols, out->rows);
  if (in.empty()) {
    out->setTo(cv::Scalar::all(0));
    return;
  }
  const cv::Rect local = in - cv::Point(0, y0);
  ZeroOutside(local, out);
  const cv::Rect src = in - inner_.tl();
  Premultiply(bgr_(src), weight_(src), local, out);
}

// pyrDown's output row i reads input rows 2i-2..2i+2 (reflected at the borders), so band-1
// rows [a, b) are exact from level-0 rows [2a-2, 2b+2) clamped to the region; the extra
// output rows at an inner strip edge (which reflect) are dropped.
void PyramidBuilder::Gauss1ByStrips(cv::Mat* gauss1) {
  const int h = pyramid_.region_px.height, w = pyramid_.region_px.width;
  for (int a = 0; a < gauss1->rows; a += kDownStripRows) {
    const int b = std::min(a + kDownStripRows, gauss1->rows);
    const int s0 = std::max(0, 2 * a - 2), s1 = std::min(h, 2 * b + 2);  // both even
    cv::Mat level0 = View(&strip_storage_, cv::Size(w, s1 - s0));
    PremultiplyRows(s0, &level0);
    cv::Mat down = View(&down_storage_, cv::Size(w / 2, (s1 - s0) / 2));
    cv::pyrDown(level0, down, down.size());
    down.rowRange(a - s0 / 2, b - s0 / 2).copyTo(gauss1->rowRange(a, b));
  }
}

const ContributionPyramid& PyramidBuilder::BuildCoarse(const cv::Mat& bgr, const cv::Mat& weight,
                                                       cv::Point offset_px, int num_bands) {
  if (num_bands < 2 || !Start(bgr, weight, offset_px, num_bands)) {
    pyramid_.bands.clear();
    return pyramid_;
  }
  bgr_ = bgr;
  weight_ = weight;
  cv::Size size = pyramid_.region_px.size();
  for (int b = 0; b < num_bands; ++b, size = cv::Size(size.width / 2, size.height / 2)) {
    if (b > 0) pyramid_.bands[b] = View(&gauss_storage_[b], size);
  }
  std::vector<cv::Mat>& gauss = pyramid_.bands;
  Gauss1ByStrips(&gauss[1]);
  for (int b = 2; b < num_bands; ++b) cv::pyrDown(gauss[b - 1], gauss[b], gauss[b].size());
  filled1_ = BandPasses(1);
  return pyramid_;
}

// Band 0 = BandPass(level 0, pyrUp(filled colour of band 1)). pyrUp's output rows 2i, 2i+1
// read input rows i-1..i+1, so band-0 rows [y0, y1) are exact from band-1 rows
// [y0/2 - 1, y1/2 + 1) clamped; level 0 is recomputed from the patch (Premultiply is the
// same arithmetic as in Build()).
void PyramidBuilder::ForEachBand0Strip(const std::function<void(const Band0Strip& strip)>& add) {
  if (filled1_.empty()) return;
  const int h = pyramid_.region_px.height, w = pyramid_.region_px.width;
  for (int y0 = 0; y0 < h; y0 += kBandStripRows) {
    const int y1 = std::min(y0 + kBandStripRows, h);  // even: h and the strip height are
    Band0Strip strip;
    strip.y = y0;
    strip.level0 = View(&strip_storage_, cv::Size(w, y1 - y0));
    PremultiplyRows(y0, &strip.level0);
    const int i0 = std::max(0, y0 / 2 - 1), i1 = std::min(filled1_.rows, y1 / 2 + 1);
    cv::Mat up = View(&up_storage_, cv::Size(w, 2 * (i1 - i0)));
    PyrUp4(filled1_.rowRange(i0, i1), &up);
    strip.up = up.rowRange(y0 - 2 * i0, y1 - 2 * i0);
    add(strip);
  }
}

void Band0Strip::Band(cv::Mat* band) const {
  band->create(level0.size(), CV_32FC4);
  BandPass(level0, &up, nullptr, band);
}

namespace {
size_t Bytes(const cv::Mat& m) { return m.total() * m.elemSize(); }
}  // namespace

size_t PyramidBuilder::MemoryBytes() const {
  size_t bytes = Bytes(filled_storage_[0]) + Bytes(filled_storage_[1]) + Bytes(up_storage_) +
                 Bytes(strip_storage_) + Bytes(down_storage_);
  for (const cv::Mat& m : gauss_storage_) bytes += Bytes(m);
  return bytes;
}

size_t MultibandTile::CollapseBuffers::MemoryBytes() const {
  return Bytes(result[0]) + Bytes(result[1]) + Bytes(up) + Bytes(band1);
}

ContributionPyramid BuildContributionPyramid(const cv::Mat& bgr, const cv::Mat& weight,
                                             cv::Point offset_px, int num_bands) {
  PyramidBuilder builder;
  return builder.Build(bgr, weight, offset_px, num_bands);
}

bool MultibandTile::Options::Check(std::string* reason) const {
  auto fail = [reason](const std::string& why) {
    if (reason) *reason = why;
    return false;
  };
  if (num_bands < 1 || num_bands > 8) {
    return fail("num_bands must be in 1..8, got " + std::to_string(num_bands));
  }
  const int q = 1 << (num_bands - 1);
  if (tile_size_px <= 0 || tile_size_px % q != 0) {
    return fail("tile_size_px must be a positive multiple of 2^(num_bands-1) = " +
                std::to_string(q) + ", got " + std::to_string(tile_size_px));
  }
  if (!(alpha_weight_eps > 0.0) || !std::isfinite(alpha_weight_eps)) {
    return fail("alpha_weight_eps must be finite and > 0, got " +
                std::to_string(alpha_weight_eps));
  }
  return true;
}

// What each band stores: exactly what Collapse() reads for the core, no more. Band 0 is
// read only at the core's own pixels (the final pass adds the upsampled colour to it
// pixel by pixel). pyrUp's output pixels 2i and 2i+1 read input pixels i-1..i+1, so a
// band-b region with a margin of m px needs band b+1 with a margin of floor(m/2) + 1 px on
// the low side and ceil(m/2) + 1 on the high side: m = 0 (band 0), 1 (band 1), 2 (every
// coarser band), the same on both sides. pyrUp's border reflection then touches only the
// outermost two finer pixels, which lie outside the finer band's margin. Tiles used to
// store every band with the same 2^B px apron (band 0 320 px square instead of 256): 54 %
// more accumulator per tile, all of it added to and never read.
int MultibandTile::BandMarginPx(int b) { return b == 0 ? 0 : (b == 1 ? 1 : 2); }

// The reach of the coarsest band's margin at band 0: 2 · 2^(B-1) = 2^B px (B >= 2).
int MultibandTile::ApronPx(int num_bands) {
  return BandMarginPx(num_bands - 1) << (num_bands - 1);
}

#if defined(__linux__)
// MAP_POPULATE: the block is written at once (accumulated into or read from a spill file),
// so its pages are faulted in by one call instead of one fault per page (two for a page first
// read, then written). Should the mapping fail (e.g. vm.max_map_count reached with a huge
// budget), the block comes from the heap instead.
MultibandTile::Block::Block(size_t n) {
  const size_t page = static_cast<size_t>(::sysconf(_SC_PAGESIZE));
  bytes = (n + page - 1) / page * page;
  void* p = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE, -1, 0);
  if (p == MAP_FAILED) {
    mapped = false;
    p = std::calloc(bytes, 1);
    if (!p) throw std::bad_alloc();
  }
  data = static_cast<float*>(p);
}
MultibandTile::Block::~Block() {
  if (!data) return;
  if (mapped) {
    ::munmap(data, bytes);
  } else {
    std::free(data);
  }
}
#else
MultibandTile::Block::Block(size_t n) : bytes(n), mapped(false) {
  data = static_cast<float*>(std::calloc(n, 1));
  if (!data) throw std::bad_alloc();
}
MultibandTile::Block::~Block() { std::free(data); }
#endif

MultibandTile::MultibandTile(const Options& options, cv::Point origin_px) : options_(options) {
  std::string reason;
  CHECK(options_.Check(&reason)) << reason;
  const int q = 1 << (options_.num_bands - 1);
  CHECK(origin_px.x % q == 0 && origin_px.y % q == 0)
      << "tile origin " << origin_px << " is not a multiple of " << q;
  const int apron = ApronPx(options_.num_bands);
  extended_px_ = cv::Rect(origin_px.x - apron, origin_px.y - apron,
                          options_.tile_size_px + 2 * apron, options_.tile_size_px + 2 * apron);
  band_px_.resize(options_.num_bands);
  size_t floats = 0;
  for (int b = 0; b < options_.num_bands; ++b) {
    const int m = BandMarginPx(b), n = options_.tile_size_px >> b;
    band_px_[b] = cv::Rect((origin_px.x >> b) - m, (origin_px.y >> b) - m, n + 2 * m, n + 2 * m);
    floats += 4 * static_cast<size_t>(band_px_[b].area());
  }
  block_ = Block(floats * sizeof(float));
  acc_.resize(options_.num_bands);
  float* data = block_.data;
  for (int b = 0; b < options_.num_bands; ++b) {
    acc_[b] = cv::Mat(band_px_[b].size(), CV_32FC4, data);
    data += 4 * static_cast<size_t>(band_px_[b].area());
  }
}

cv::Rect MultibandTile::CoreRegion() const {
  const int apron = ApronPx(options_.num_bands);
  return cv::Rect(extended_px_.x + apron, extended_px_.y + apron, options_.tile_size_px,
                  options_.tile_size_px);
}

bool MultibandTile::AddContribution(const cv::Mat& bgr, const cv::Mat& weight,
                                    cv::Point offset_px, double sign) {
  if (!ValidPatch(bgr, weight, options_.num_bands)) return false;
  if ((cv::Rect(offset_px, bgr.size()) & extended_px_).empty()) return false;
  return AddPyramid(BuildContributionPyramid(bgr, weight, offset_px, options_.num_bands), sign);
}

bool MultibandTile::AddPyramid(const ContributionPyramid& pyramid, double sign) {
  if (pyramid.num_bands() != options_.num_bands) return false;
  if ((pyramid.region_px & extended_px_).empty()) return false;
  for (int b = 0; b < options_.num_bands; ++b) {
    if (pyramid.bands[b].empty()) continue;
    AddToBand(b, pyramid.bands[b], AtBand(pyramid.region_px, b).tl(), sign);
  }
  num_contributions_ += sign > 0 ? 1 : -1;
  return true;
}

void MultibandTile::AddToBand(int b, const cv::Mat& rows, cv::Point tl_px, double sign) {
  const cv::Rect& ext = band_px_[b];
  const cv::Rect src(tl_px, rows.size());
  const cv::Rect common = ext & src;
  if (common.empty()) return;
  cv::Mat acc = acc_[b](common - ext.tl());
  AddScaled(rows(common - src.tl()), sign, &acc);
}

void MultibandTile::AddBand0Strip(const Band0Strip& strip, cv::Point tl_px, double sign) {
  const cv::Rect& core = band_px_[0];
  const cv::Rect src(tl_px, strip.level0.size());
  const cv::Rect common = core & src;
  if (common.empty()) return;
  const int x0 = common.x - src.x;
  for (int y = common.y; y < common.br().y; ++y) {
    AccumulateBandRow(strip.level0.ptr<float>(y - src.y) + 4 * x0, strip.up.ptr<float>(y - src.y) + 4 * x0,
                      acc_[0].ptr<float>(y - core.y) + 4 * (common.x - core.x), common.width, sign);
  }
}

size_t MultibandTile::MemoryBytes() const {
  return sizeof(*this) + block_.bytes + acc_.capacity() * sizeof(cv::Mat);
}

bool MultibandTile::Serialize(const std::string& path, std::string* error,
                              int64_t* bytes) const {
  const cv::Point origin = CoreRegion().tl();
  *bytes = WriteSpillFile(path, {options_.num_bands, options_.tile_size_px, origin.x, origin.y,
                                 num_contributions_},
                          acc_, error);
  return *bytes >= 0;
}

// The bands are read straight into the new tile's block: no second copy of the tile, and
// no buffers of five different sizes to come and go on the heap.
std::unique_ptr<MultibandTile> MultibandTile::Deserialize(const std::string& path,
                                                          const Options& options,
                                                          std::string* error, int64_t* bytes) {
  *bytes = -1;
  std::vector<int64_t> h;
  SpillFileReader reader;
  if (!reader.Open(path, 5, &h, error)) return nullptr;
  const int q = 1 << (options.num_bands - 1);
  if (h[0] != options.num_bands || h[1] != options.tile_size_px || h[2] % q || h[3] % q ||
      reader.num_mats() != options.num_bands) {
    *error = path + ": tile does not match the blender's options (bands " + std::to_string(h[0]) +
             ", size " + std::to_string(h[1]) + ")";
    return nullptr;
  }
  auto tile = std::make_unique<MultibandTile>(
      options, cv::Point(static_cast<int>(h[2]), static_cast<int>(h[3])));
  for (cv::Mat& band : tile->acc_) {
    if (!reader.ReadMat(&band, error)) return nullptr;
  }
  tile->num_contributions_ = static_cast<int>(h[4]);
  *bytes = reader.bytes_read();
  return tile;
}

cv::Mat MultibandTile::Collapse() const {
  CollapseBuffers buffers;
  return Collapse(&buffers);
}

// Each band holds exactly what the core needs (BandMarginPx): pyrUp and Normalise see the
// same inputs as over an unbounded canvas (pyrUp's border reflection falls outside the
// finer band's margin), so the tiles collapse seamlessly, each from its own data.
cv::Mat MultibandTile::Collapse(CollapseBuffers* buffers) const {
  const int n = options_.tile_size_px;
  cv::Mat bgra = NewCollapsedTile(n);
  if (options_.num_bands == 1) {  // one band: the normalised core itself
    const float eps = static_cast<float>(options_.alpha_weight_eps);
    cv::Mat result = View(&buffers->result[0], cv::Size(n, n));
    Normalise(acc_[0], nullptr, &result);
    for (int y = 0; y < n; ++y) {
      const float* c = result.ptr<float>(y);
      const float* w = acc_[0].ptr<float>(y);
      uchar* out = bgra.ptr<uchar>(y);
      for (int x = 0; x < n; ++x) {
        for (int k = 0; k < 3; ++k) out[4 * x + k] = cv::saturate_cast<uchar>(c[4 * x + k]);
        out[4 * x + 3] = w[4 * x + 3] > eps ? 255 : 0;
      }
    }
    return bgra;
  }
  const cv::Mat band1 = CollapseCoarse(buffers, &buffers->band1);
  CollapseRows(band1, 0, n, buffers, &bgra);
  return bgra;
}

namespace {
// Where band b's region starts inside pyrUp of band b+1's region (px, x and y alike).
int UpOffsetPx(int b) { return 2 * MultibandTile::BandMarginPx(b + 1) - MultibandTile::BandMarginPx(b); }
}  // namespace

cv::Mat MultibandTile::CollapseCoarse(CollapseBuffers* buffers, cv::Mat* band1_storage) const {
  const int top = options_.num_bands - 1;
  if (top < 1) return cv::Mat();
  cv::Mat result = View(top == 1 ? band1_storage : &buffers->result[0], acc_[top].size());
  Normalise(acc_[top], nullptr, &result);
  int current = 0;  // buffers->result[current] holds `result` (b > 1)
  for (int b = top - 1; b >= 1; --b) {
    cv::Mat upsampled = View(&buffers->up, cv::Size(2 * result.cols, 2 * result.rows));
    PyrUp4(result, &upsampled);
    const int o = UpOffsetPx(b);
    const cv::Mat up = upsampled(cv::Rect(cv::Point(o, o), acc_[b].size()));
    current = 1 - current;
    result = View(b == 1 ? band1_storage : &buffers->result[current], acc_[b].size());
    Normalise(acc_[b], &up, &result);
  }
  return result;
}

// pyrUp's output rows 2i, 2i+1 read input rows i-1..i+1 (reflected at the borders), so the
// upsampled rows [u0, u1) are exact from band-1 rows [u0/2 - 1, (u1+1)/2 + 1) clamped; all
// columns are computed as in Collapse(). Over all core rows this is Collapse()'s pyrUp.
void MultibandTile::CollapseRows(const cv::Mat& band1, int y0, int y1, CollapseBuffers* buffers,
                                 cv::Mat* bgra) const {
  const int n = options_.tile_size_px;
  const int o = UpOffsetPx(0);
  const int u0 = o + y0, u1 = o + y1;  // rows of the whole pyrUp
  const int i0 = std::max(0, u0 / 2 - 1), i1 = std::min(band1.rows, (u1 + 1) / 2 + 1);
  cv::Mat up = View(&buffers->up, cv::Size(2 * band1.cols, 2 * (i1 - i0)));
  PyrUp4(band1.rowRange(i0, i1), &up);
  const float eps = static_cast<float>(options_.alpha_weight_eps);
  for (int y = y0; y < y1; ++y) {
    const float* s = acc_[0].ptr<float>(y);
    const float* a = up.ptr<float>(u0 + (y - y0) - 2 * i0) + 4 * o;
    FinalRow(s, a, n, eps, bgra->ptr<uchar>(y));
  }
#if defined(__SSE2__)
  _mm_sfence();  // FinalRow's streaming stores
#endif
}

}  // namespace orthofuse
