#pragma once

// One tile's accumulators of the incremental multiband blender (issue 4).
//
// The blend follows Map2DFusion / RT-Map (Burt–Adelson multiband blending with adaptive
// weights, the normalised form of cv::detail::MultiBandBlender), made incremental: each
// keyframe patch contributes, per band b, the Laplacian band L_b of its image times the
// Gaussian band G_b of its weight, plus G_b of the weight itself. Both sums are linear in the
// contributions, so a contribution added with sign +1 is removed exactly (up to float
// rounding) by adding it again with sign -1; the colour is only formed at Collapse().
//
// Pixel frame: integer pixels of one mosaic level ("mosaic px"), x right, y down; band b
// holds pixel (x, y) of that frame at (x / 2^b, y / 2^b). All band grids are aligned to the
// global grid (origins are multiples of 2^(B-1)), so the band pyramid of a patch does not
// depend on which tile it is accumulated into: a tiled mosaic equals the untiled one.
//
// Usage:
//   MultibandTile tile(MultibandTile::Options(), cv::Point(256 * col, 256 * row));
//   tile.AddContribution(bgr, weight, offset_px);        // or AddPyramid(pyramid)
//   cv::Mat bgra = tile.Collapse();                      // 256x256 CV_8UC4
//
// Thread-safety: none; a tile is used from one thread (the blender thread).

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace orthofuse {

// Band pyramid of one contribution, in mosaic px, computed once and accumulated into every
// tile it touches. Immutable after BuildContributionPyramid().
struct ContributionPyramid {
  // Level-0 region covered (mosaic px); x, y, width, height are multiples of 2^(B-1).
  cv::Rect region_px;
  // bands[b]: CV_32FC4, size region_px.size() / 2^b; channels (L_b·G_b(w) for B, G, R;
  // G_b(w)). The last band holds the Gaussian residual instead of a Laplacian. bands[0] is
  // empty after PyramidBuilder::BuildCoarse() (band 0 then comes in strips).
  std::vector<cv::Mat> bands;
  // Number of bands B.
  int num_bands() const { return static_cast<int>(bands.size()); }
};

// Builds the band pyramid of a warped keyframe patch. `bgr`: CV_8UC3 or CV_32FC3 (0..255),
// mosaic px, top-left at `offset_px`; `weight`: CV_32FC1 of the same size, >= 0, 0 outside
// the keyframe. The patch is padded with zero weight to an aligned region with a context
// margin of 4·2^(B-1) px. Colours are normalised-convolution Gaussians (G_b(I·w) / G_b(w)),
// push-pull filled where a band has no weight, so the black outside the keyframe never
// bleeds into the blend and one contribution alone collapses to its own image. Returns an empty pyramid
// (no bands) when the inputs do not match. Cost: O(patch area), float32.
ContributionPyramid BuildContributionPyramid(const cv::Mat& bgr, const cv::Mat& weight,
                                             cv::Point offset_px, int num_bands);

// Level-0 region (mosaic px) of the pyramid of a patch of `size` at `offset_px` with
// `num_bands` (1..8) bands: the patch plus the context margin, aligned to 2^(B-1).
cv::Rect ContributionRegion(cv::Size size, cv::Point offset_px, int num_bands);

// cv::pyrUp(src, *dst, dst->size()) bit for bit, where *dst is already allocated at twice
// the size of `src`; CV_32FC4 images of at least 2x2 take a faster SSE2 path (~2.5x on
// cache-sized images), everything else goes to cv::pyrUp. Exposed for its test.
void PyrUpExact(const cv::Mat& src, cv::Mat* dst);

// Rows of band 0 as PyramidBuilder::ForEachBand0Strip() hands them out: the level-0 rows
// and the upsampled colour of band 1 they are formed from (views, valid during the call),
// so that each band-0 pixel is formed where it is added (MultibandTile::AddBand0Strip).
struct Band0Strip {
  cv::Mat level0;  // CV_32FC4 (I·w, w), region_px's full width
  cv::Mat up;      // CV_32FC4, the same rows of pyrUp(filled colour of band 1)
  int y = 0;       // first row, relative to region_px.y
  // Band 0 of these rows, ((N - up)·w, w) as Build() has it, into *band.
  void Band(cv::Mat* band) const;
};

// Builds contribution pyramids into buffers it keeps and reuses, so that a stream of
// keyframe patches does not allocate (and page-fault) fresh buffers each time. The returned
// pyramid is valid until the next Build(); copy it (clone its bands) to keep it.
// Thread-safety: none; one builder per thread.
class PyramidBuilder {
 public:
  // As BuildContributionPyramid(), into this builder's buffers.
  const ContributionPyramid& Build(const cv::Mat& bgr, const cv::Mat& weight,
                                   cv::Point offset_px, int num_bands);
  // As Build(), without band 0: bands[0] is left empty, and band 0 is produced afterwards,
  // a few rows at a time, by ForEachBand0Strip(), so that neither band 0 nor the Gaussian
  // level and the upsampled colour it comes from are ever held whole (the three largest
  // buffers of Build(), ~40 MB each for a 1080p keyframe): each band-0 pixel goes from the
  // 8-bit patch into the tiles while it is in the cache. Bit-identical to Build(). Needs
  // num_bands >= 2 (returns an empty pyramid otherwise); `bgr` and `weight` are referenced
  // until the next Build*() and must not change in between.
  const ContributionPyramid& BuildCoarse(const cv::Mat& bgr, const cv::Mat& weight,
                                         cv::Point offset_px, int num_bands);
  // After BuildCoarse(): calls add(strip) for band 0 strip by strip, top to bottom: rows
  // [strip.y, strip.y + strip.level0.rows) of region_px, whose band (strip.Band(), or
  // formed in place by MultibandTile::AddBand0Strip) equals Build()'s bit for bit.
  void ForEachBand0Strip(const std::function<void(const Band0Strip& strip)>& add);
  // Bytes of the buffers kept (they grow to the largest patch seen: ~100 MB for a 1080p
  // keyframe at native GSD with 5 bands through Build(), ~17 MB through BuildCoarse()).
  size_t MemoryBytes() const;

 private:
  // Checks the inputs and sets the region; false (empty pyramid) if they are invalid.
  bool Start(const cv::Mat& bgr, const cv::Mat& weight, cv::Point offset_px, int num_bands);
  // Band passes from the coarsest band down to band `last` over the Gaussian levels in
  // pyramid_.bands[last..]; returns the filled colour of band `last` (empty for band 0).
  cv::Mat BandPasses(int last);
  // Level 0 (I·w, w) of region rows [y0, y0 + out->rows) into *out (full region width).
  void PremultiplyRows(int y0, cv::Mat* out) const;
  // Gaussian level 1 into *gauss1, from level 0 computed a strip at a time.
  void Gauss1ByStrips(cv::Mat* gauss1);

  ContributionPyramid pyramid_;
  std::vector<cv::Mat> gauss_storage_;  // Gaussian levels, overwritten by the bands
  cv::Mat filled_storage_[2], up_storage_;
  cv::Mat strip_storage_, down_storage_;  // BuildCoarse's strips of level 0 / level 1
  cv::Mat bgr_, weight_;                  // BuildCoarse's inputs (shared, not copied)
  cv::Rect inner_;                        // the patch inside region_px (region px)
  cv::Mat filled1_;                       // BuildCoarse: the filled colour of band 1
};

// Accumulators of one tile: a tile_size_px square core at `origin_px`, each band with the
// margin its collapse reads (BandMarginPx).
class MultibandTile {
 public:
  struct Options {
    // Number of pyramid bands B, 1..8; band B-1 is 2^(B-1) times coarser than the mosaic.
    int num_bands = 5;
    // Core edge length (mosaic px), a positive multiple of 2^(B-1); 256 on the tile grid.
    int tile_size_px = 256;
    // Finest summed weight above which a core pixel is opaque (alpha 255), > 0.
    double alpha_weight_eps = 1e-5;
    // Returns false and says why (starting with the field name) when a value is invalid.
    bool Check(std::string* reason) const;
  };

  // Margin (band-b px, each side) that band b stores around the core: 0 for band 0, 1 for
  // band 1, 2 for the coarser bands, what Collapse() reads (see the .cc for the derivation).
  static int BandMarginPx(int b);
  // Reach of the margins at band 0 (mosaic px, each side): 2^B for B >= 2, 0 for B = 1. A
  // contribution touches the tile iff it overlaps the core grown by it (ExtendedRegion()).
  static int ApronPx(int num_bands);

  // An empty tile whose core's top-left pixel is `origin_px` (mosaic px, a multiple of
  // 2^(B-1)). CHECK-fails on invalid options (validate them with Check() first).
  MultibandTile(const Options& options, cv::Point origin_px);

  // Adds sign × (the contribution of a patch, see BuildContributionPyramid) to this tile.
  // sign = -1 with the same inputs removes an earlier contribution. The pyramid is built
  // for the whole patch, so the result equals AddPyramid() of the same patch. Returns false
  // (and changes nothing) when the inputs are invalid or miss the extended region.
  bool AddContribution(const cv::Mat& bgr, const cv::Mat& weight, cv::Point offset_px,
                       double sign = +1.0);

  // Adds sign × the part of `pyramid` that overlaps this tile's extended region. Returns
  // false (and changes nothing) if it has a different band count or does not overlap. An
  // empty band (BuildCoarse's band 0) is skipped: add it with AddToBand().
  bool AddPyramid(const ContributionPyramid& pyramid, double sign = +1.0);
  // Adds sign × `rows` (CV_32FC4, part of band `b` of a contribution whose top-left pixel is
  // band-b px `tl_px`) where it overlaps band b of the accumulators. Does not count a
  // contribution (AddPyramid of the same contribution does).
  void AddToBand(int b, const cv::Mat& rows, cv::Point tl_px, double sign);
  // Adds sign × band 0 of `strip` (whose top-left pixel is mosaic px `tl_px`) where it
  // overlaps the core: AddToBand(0, band, tl_px, sign) of strip.Band() bit for bit, with
  // each band pixel formed right where it is added (no band rows written and read back).
  void AddBand0Strip(const Band0Strip& strip, cv::Point tl_px, double sign);

  // The blended core: CV_8UC4 BGRA, tile_size_px square; colour = collapse of the
  // per-band normalised sums, alpha = 255 where the finest weight sum > alpha_weight_eps.
  cv::Mat Collapse() const;
  // Σ of the contributions' weights at each core pixel (band 0's weight sum): CV_32F,
  // tile_size_px square. What a regional merge weighs this flight's pixels with (issue 24).
  cv::Mat WeightSum() const;
  // Scratch buffers of Collapse(), kept by a caller that collapses many tiles so that each
  // call does not allocate (and page-fault) fresh multi-megabyte buffers.
  struct CollapseBuffers {
    cv::Mat result[2], up, band1;
    size_t MemoryBytes() const;
  };
  // As Collapse(), with *buffers as scratch (not shared between threads).
  cv::Mat Collapse(CollapseBuffers* buffers) const;
  // Collapse() in two steps, for a caller that completes band 0 a few rows at a time and
  // collapses those rows while they are still in the cache (TiledBlender's fused collapse).
  // CollapseCoarse() normalises bands B-1..1 and returns band 1's normalised colour (a view
  // into *band1_storage, which it grows as needed; B >= 2, else empty); CollapseRows() then
  // writes core rows [y0, y1) (0 <= y0 < y1 <= tile_size_px) of the collapse into *bgra
  // (CV_8UC4, tile_size_px square), reading only those rows of band 0 and `band1` (which
  // must still match bands 1.. of the tile). All rows of CollapseRows() together are bit
  // for bit Collapse().
  cv::Mat CollapseCoarse(CollapseBuffers* buffers, cv::Mat* band1_storage) const;
  void CollapseRows(const cv::Mat& band1, int y0, int y1, CollapseBuffers* buffers,
                    cv::Mat* bgra) const;

  // Level-0 region that the accumulators of some band cover: the core plus ApronPx() (mosaic
  // px).
  cv::Rect ExtendedRegion() const { return extended_px_; }
  // Region of band b's accumulators (band-b px): the core at band b plus BandMarginPx(b).
  cv::Rect BandRegion(int b) const { return band_px_[b]; }
  // Level-0 region of the core (mosaic px).
  cv::Rect CoreRegion() const;
  // Contributions added minus contributions removed.
  int num_contributions() const { return num_contributions_; }
  // The options the tile was made with.
  const Options& options() const { return options_; }
  // Bytes of the accumulators' block (whole pages) plus the object (~1.42 MB for 5 bands,
  // 256 px tiles).
  size_t MemoryBytes() const;

  // Writes the accumulators (raw float32) with a header (band count, sizes, origin,
  // contribution count) to `path` atomically (via `path`.tmp, see blender/tile_store.h).
  // Returns false with *error naming the file; *bytes = bytes written.
  bool Serialize(const std::string& path, std::string* error, int64_t* bytes) const;
  // Reads a tile written by Serialize() back bit-exactly; nullptr with *error naming the
  // file if it cannot be read or does not match `options` (num_bands, tile_size_px).
  static std::unique_ptr<MultibandTile> Deserialize(const std::string& path,
                                                    const Options& options,
                                                    std::string* error, int64_t* bytes);

 private:
  // All bands of one tile in one zero-initialised block of whole pages, mapped straight
  // from the system (mmap) rather than from the malloc heap: a spilled tile's memory goes
  // back to the system at once, and the heap is not fragmented by tiles coming and going
  // (docs/benchmarks.md, "Survey memory").
  struct Block {
    Block() = default;
    explicit Block(size_t bytes);
    ~Block();
    Block(const Block&) = delete;
    Block& operator=(Block&& other) noexcept {
      std::swap(data, other.data);
      std::swap(bytes, other.bytes);
      std::swap(mapped, other.mapped);
      return *this;
    }
    float* data = nullptr;
    size_t bytes = 0;    // bytes of the block (whole pages)
    bool mapped = true;  // from mmap (else from the heap: the mapping failed)
  };

  Options options_;
  cv::Rect extended_px_;
  std::vector<cv::Rect> band_px_;  // BandRegion(b)
  Block block_;
  // acc_[b]: CV_32FC4 (Σ w·L_b for B, G, R; Σ G_b(w)) over band_px_[b]; views into block_.
  std::vector<cv::Mat> acc_;
  int num_contributions_ = 0;
};

}  // namespace orthofuse
