#include "blender/multiband_tile.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <mutex>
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

#include "blender/multiband_tile_pyr_up.h"
#include "blender/tile_store.h"

namespace orthofuse {
namespace {

// Summed weights at or below this are "no data" (normalised colour 0). Far below any
// weight the blender produces, far above float denormals.
constexpr float kTinyWeight = 1e-8f;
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

// The per-pixel loops below treat one CV_32FC4 pixel (B, G, R, w) as one SSE2 register
// (x86-64 baseline) and select instead of branching, with the very same float operations as
// the scalar fallback (IEEE division, no reciprocal estimate, no FMA): both give identical
// bits.
#if defined(__SSE2__)
inline __m128 Select(__m128 mask, __m128 a, __m128 b) {
  return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b));
}
// All bits set in lanes 0..2 (colour), clear in lane 3 (weight).
inline __m128 ColourMask() { return _mm_castsi128_ps(_mm_set_epi32(0, -1, -1, -1)); }
inline __m128 Broadcast3(__m128 v) { return _mm_shuffle_ps(v, v, _MM_SHUFFLE(3, 3, 3, 3)); }
// Lane 3 (the weight) of four pixels p0..p3, in lanes 0..3.
inline __m128 Weights4(__m128 p0, __m128 p1, __m128 p2, __m128 p3) {
  return _mm_movehl_ps(_mm_unpackhi_ps(p2, p3), _mm_unpackhi_ps(p0, p1));
}
// Lane k of v in all four lanes.
template <int k>
inline __m128 Lane(__m128 v) {
  return _mm_shuffle_ps(v, v, _MM_SHUFFLE(k, k, k, k));
}
// A store that bypasses the cache (no read-for-ownership of the destination line) when
// `stream`; `p` must then be 16-byte aligned.
inline void Store(float* p, __m128 v, bool stream) {
  if (stream) {
    _mm_stream_ps(p, v);
  } else {
    _mm_storeu_ps(p, v);
  }
}
#endif

// Buffers of at least this many bytes are written with streaming stores: they are larger
// than the caches, so a normal store would first read every destination line from memory.
constexpr size_t kStreamBytes = size_t{8} << 20;

bool Streamable(const cv::Mat& m) {
  return m.total() * m.elemSize() >= kStreamBytes && m.step[0] % 16 == 0 &&
         reinterpret_cast<uintptr_t>(m.data) % 16 == 0;
}

#if defined(__SSE2__)
// One 8-bit BGR pixel as floats (B, G, R, 1) from the 4 bytes at `p` (the 4th, the next
// pixel's B, is replaced by 1; the caller makes sure it is readable).
inline __m128 LoadBgr1(const uchar* p) {
  int32_t bytes;
  std::memcpy(&bytes, p, 4);
  const __m128i zero = _mm_setzero_si128();
  const __m128i v = _mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(bytes), zero), zero);
  return Select(ColourMask(), _mm_cvtepi32_ps(v), _mm_set1_ps(1.0f));
}
#endif

#if defined(ORTHOFUSE_AVX2_KERNELS)
// __builtin_cpu_init(): this runs in a static initialiser, maybe before libgcc's own.
bool CpuHasAvx2() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2");
}
bool use_avx2 = CpuHasAvx2();
#else
constexpr bool use_avx2 = false;
#endif

using multiband_internal::Avx2;
using multiband_internal::kOwnPyrUp;
#if defined(__SSE2__)
using multiband_internal::PyrUpPairs;
#endif

// True if PyrUpPairs() takes `src`.
bool OwnPyrUp(const cv::Mat& src) {
  return kOwnPyrUp && src.type() == CV_32FC4 && src.cols >= 2 && src.rows >= 2;
}

// cv::pyrUp(src, *dst, dst->size()) for dst twice the size of src, bit for bit.
void PyrUp4(const cv::Mat& src, cv::Mat* dst) {
#if defined(__SSE2__)
  if (OwnPyrUp(src) && dst->type() == CV_32FC4 && dst->cols == 2 * src.cols &&
      dst->rows == 2 * src.rows) {
    PyrUpPairs(src, [dst](int y) { return dst->ptr<float>(y); }, [](int) {});
    return;
  }
#endif
  cv::pyrUp(src, *dst, dst->size());
}

// Level 0 of the pyramid inside `inner`: (I·w for B, G, R; w).
template <typename T>
void Premultiply(const cv::Mat& bgr, const cv::Mat& weight, const cv::Rect& inner,
                 cv::Mat* base) {
  const bool stream = Streamable(*base);
  for (int y = 0; y < bgr.rows; ++y) {
    const T* in = bgr.ptr<T>(y);
    const float* w = weight.ptr<float>(y);
    float* out = base->ptr<float>(y + inner.y) + 4 * inner.x;
    int x = 0;
#if defined(__SSE2__)
    if (sizeof(T) == 1) {  // 8-bit: four pixels from one 16-byte load, while it stays in the row
      const uchar* bytes = reinterpret_cast<const uchar*>(in);
      const __m128i zero = _mm_setzero_si128();
      const __m128 colour = ColourMask(), one3 = _mm_set_ps(1.0f, 0.0f, 0.0f, 0.0f);
      const __m128 zero_ps = _mm_setzero_ps();
#if defined(ORTHOFUSE_AVX2_KERNELS)
      if (!stream && Avx2()) x = multiband_avx2::PremultiplyBgr8(bytes, w, bgr.cols, out);
#endif
      for (; x + 6 <= bgr.cols; x += 4) {
        const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(bytes + 3 * x));
        const __m128i lo = _mm_unpacklo_epi8(v, zero), hi = _mm_unpackhi_epi8(v, zero);
        const __m128 a = _mm_cvtepi32_ps(_mm_unpacklo_epi16(lo, zero));  // B0 G0 R0 B1
        const __m128 b = _mm_cvtepi32_ps(_mm_unpackhi_epi16(lo, zero));  // G1 R1 B2 G2
        const __m128 c = _mm_cvtepi32_ps(_mm_unpacklo_epi16(hi, zero));  // R2 B3 G3 R3
        const __m128 t = _mm_shuffle_ps(a, b, _MM_SHUFFLE(1, 0, 3, 3));   // B1 B1 G1 R1
        const __m128 p0 = _mm_or_ps(_mm_and_ps(a, colour), one3);
        const __m128 p1 = _mm_or_ps(_mm_and_ps(_mm_shuffle_ps(t, t, _MM_SHUFFLE(3, 3, 2, 0)), colour), one3);
        const __m128 p2 = _mm_or_ps(_mm_and_ps(_mm_shuffle_ps(b, c, _MM_SHUFFLE(0, 0, 3, 2)), colour), one3);
        const __m128 p3 = _mm_or_ps(_mm_and_ps(_mm_shuffle_ps(c, c, _MM_SHUFFLE(3, 3, 2, 1)), colour), one3);
        // max(0, w) = (0 > w ? 0 : w) is std::max(w, 0.0f) bit for bit (NaN and -0 included).
        const __m128 w4 = _mm_max_ps(zero_ps, _mm_loadu_ps(w + x));
        Store(out + 4 * x, _mm_mul_ps(p0, Lane<0>(w4)), stream);  // lane 3: 1·w = w
        Store(out + 4 * x + 4, _mm_mul_ps(p1, Lane<1>(w4)), stream);
        Store(out + 4 * x + 8, _mm_mul_ps(p2, Lane<2>(w4)), stream);
        Store(out + 4 * x + 12, _mm_mul_ps(p3, Lane<3>(w4)), stream);
      }
    }
#endif
    for (; x < bgr.cols; ++x) {
      const float wx = std::max(w[x], 0.0f);
#if defined(__SSE2__)
      // 8-bit: four bytes at once (not for the row's last pixel, whose 4th byte may lie
      // past the image); the same exact integer-to-float values as the scalar path.
      const __m128 pixel =
          sizeof(T) == 1 && x + 1 < bgr.cols
              ? LoadBgr1(reinterpret_cast<const uchar*>(in + 3 * x))
              : _mm_set_ps(1.0f, static_cast<float>(in[3 * x + 2]),
                           static_cast<float>(in[3 * x + 1]), static_cast<float>(in[3 * x + 0]));
      Store(out + 4 * x, _mm_mul_ps(pixel, _mm_set1_ps(wx)), stream);  // lane 3: 1·w = w
#else
      out[4 * x + 0] = in[3 * x + 0] * wx;
      out[4 * x + 1] = in[3 * x + 1] * wx;
      out[4 * x + 2] = in[3 * x + 2] * wx;
      out[4 * x + 3] = wx;
#endif
    }
  }
#if defined(__SSE2__)
  if (stream) _mm_sfence();
#endif
}

// One pass per band, over Gaussian (I·w, w) `gauss` and the upsampled coarser colour `up`
// (nullptr: zero): n = w > tiny ? I·w / w : up (push-pull fill, the colour Collapse() will
// reconstruct where this band has no weight, so one contribution collapses to itself);
// filled = n (skipped if nullptr); band = ((n - up)·w, w). `band` may be `gauss` itself
// (each pixel is read before it is written).
// One row of BandPass() (n pixels; `u`, `f` may be null; `o` may be `g`); `stream`: `o` is
// 16-byte aligned and written with streaming stores (the caller fences).
void BandPassRow(const float* g, const float* u, float* f, float* o, int n, bool stream) {
#if defined(__SSE2__)
  const __m128 tiny = _mm_set1_ps(kTinyWeight), one = _mm_set1_ps(1.0f);
  const __m128 colour = ColourMask();
  // One pixel; `inv` = 1 / its weight in every lane.
  auto pixel = [&](int x, __m128 gv, __m128 inv) {
    const __m128 w = Broadcast3(gv);
    const __m128 has = _mm_cmpgt_ps(w, tiny);
    const __m128 uv = u ? _mm_loadu_ps(u + 4 * x) : _mm_setzero_ps();
    const __m128 nv = Select(has, _mm_mul_ps(gv, inv), uv);
    if (f) _mm_storeu_ps(f + 4 * x, _mm_and_ps(nv, colour));
    Store(o + 4 * x, Select(colour, _mm_mul_ps(_mm_sub_ps(nv, uv), w), w), stream);
  };
  int x = 0;
#if defined(ORTHOFUSE_AVX2_KERNELS)
  if (!stream && Avx2()) x = multiband_avx2::BandPass(g, u, f, o, n, kTinyWeight);
#endif
  // Four pixels per division (the same quotient per lane as one division per pixel). All
  // four are loaded before any is stored: `o` may be `g`.
  for (; x + 4 <= n; x += 4) {
    const __m128 p0 = _mm_loadu_ps(g + 4 * x), p1 = _mm_loadu_ps(g + 4 * x + 4);
    const __m128 p2 = _mm_loadu_ps(g + 4 * x + 8), p3 = _mm_loadu_ps(g + 4 * x + 12);
    const __m128 inv = _mm_div_ps(one, Weights4(p0, p1, p2, p3));
    pixel(x, p0, Lane<0>(inv));
    pixel(x + 1, p1, Lane<1>(inv));
    pixel(x + 2, p2, Lane<2>(inv));
    pixel(x + 3, p3, Lane<3>(inv));
  }
  for (; x < n; ++x) {
    const __m128 gv = _mm_loadu_ps(g + 4 * x);
    pixel(x, gv, _mm_div_ps(one, Broadcast3(gv)));
  }
#else
  (void)stream;
  for (int x = 0; x < n; ++x) {
    const float w = g[4 * x + 3];
    const float inv = w > kTinyWeight ? 1.0f / w : 0.0f;
    for (int c = 0; c < 3; ++c) {
      const float uc = u ? u[4 * x + c] : 0.0f;
      const float nv = w > kTinyWeight ? g[4 * x + c] * inv : uc;
      if (f) f[4 * x + c] = nv;
      o[4 * x + c] = (nv - uc) * w;
    }
    if (f) f[4 * x + 3] = 0.0f;
    o[4 * x + 3] = w;
  }
#endif
}

// One pass per band, over Gaussian (I·w, w) `gauss` and the upsampled coarser colour `up`
// (nullptr: zero): n = w > tiny ? I·w / w : up (push-pull fill, the colour Collapse() will
// reconstruct where this band has no weight, so one contribution collapses to itself);
// filled = n (skipped if nullptr); band = ((n - up)·w, w). `band` may be `gauss` itself
// (each pixel is read before it is written).
void BandPass(const cv::Mat& gauss, const cv::Mat* up, cv::Mat* filled, cv::Mat* band) {
  // A separate band is read back only when it is added to the tiles, much later: stream it
  // when large (in place, its lines are in the cache already). `filled` is read at once by
  // the next pyrUp: keep it cached.
  const bool stream = band->data != gauss.data && Streamable(*band);
  for (int y = 0; y < gauss.rows; ++y) {
    BandPassRow(gauss.ptr<float>(y), up ? up->ptr<float>(y) : nullptr,
                filled ? filled->ptr<float>(y) : nullptr, band->ptr<float>(y), gauss.cols, stream);
  }
#if defined(__SSE2__)
  if (stream) _mm_sfence();
#endif
}

// *acc += sign × in (exact for sign ±1: cv::add / cv::subtract).
void AddScaled(const cv::Mat& in, double sign, cv::Mat* acc) {
  if (sign == 1.0) {
    cv::add(*acc, in, *acc);
  } else if (sign == -1.0) {
    cv::subtract(*acc, in, *acc);
  } else {
    cv::scaleAdd(in, sign, *acc, *acc);
  }
}

// acc += sign × the band of BandPassRow() over n pixels, bit for bit as computing the band
// and adding it with AddScaled().
void AccumulateBandRow(const float* g, const float* u, float* acc, int n, double sign) {
  int x = 0;
#if defined(ORTHOFUSE_AVX2_KERNELS)
  if (Avx2() && (sign == 1.0 || sign == -1.0)) {
    x = multiband_avx2::BandPassAccumulate(g, u, acc, n, sign < 0, kTinyWeight);
  }
#endif
  if (x == n) return;
  thread_local std::vector<float> band;
  band.resize(4 * static_cast<size_t>(n - x));
  BandPassRow(g + 4 * x, u ? u + 4 * x : nullptr, nullptr, band.data(), n - x, false);
  cv::Mat a(1, n - x, CV_32FC4, acc + 4 * x);
  AddScaled(cv::Mat(1, n - x, CV_32FC4, band.data()), sign, &a);
}

// dst = (src.bgr / src.w, 0) where src.w > kTinyWeight, else 0; plus `add` if given (all
// three the same size).
void Normalise(const cv::Mat& src, const cv::Mat* add, cv::Mat* dst) {
  for (int y = 0; y < src.rows; ++y) {
    const float* s = src.ptr<float>(y);
    const float* a = add ? add->ptr<float>(y) : nullptr;
    float* d = dst->ptr<float>(y);
#if defined(__SSE2__)
    const __m128 tiny = _mm_set1_ps(kTinyWeight), one = _mm_set1_ps(1.0f);
    const __m128 colour = ColourMask();
    int x = 0;
#if defined(ORTHOFUSE_AVX2_KERNELS)
    if (Avx2()) x = multiband_avx2::Normalise(s, a, src.cols, d, kTinyWeight);
#endif
    for (; x < src.cols; ++x) {
      const __m128 sv = _mm_loadu_ps(s + 4 * x);
      const __m128 w = Broadcast3(sv);
      const __m128 inv = _mm_and_ps(_mm_cmpgt_ps(w, tiny), _mm_div_ps(one, w));
      const __m128 av = a ? _mm_loadu_ps(a + 4 * x) : _mm_setzero_ps();
      _mm_storeu_ps(d + 4 * x, _mm_and_ps(_mm_add_ps(_mm_mul_ps(sv, inv), av), colour));
    }
#else
    for (int x = 0; x < src.cols; ++x) {
      const float w = s[4 * x + 3];
      const float inv = w > kTinyWeight ? 1.0f / w : 0.0f;
      for (int c = 0; c < 3; ++c) {
        d[4 * x + c] = s[4 * x + c] * inv + (a ? a[4 * x + c] : 0.0f);
      }
      d[4 * x + 3] = 0.0f;
    }
#endif
  }
}

bool ValidPatch(const cv::Mat& bgr, const cv::Mat& weight, int num_bands) {
  return !bgr.empty() && (bgr.type() == CV_8UC3 || bgr.type() == CV_32FC3) &&
         weight.type() == CV_32FC1 && weight.size() == bgr.size() && num_bands >= 1 &&
         num_bands <= 8;
}

// cv::Mat's allocator hook (as OpenCV's own StdMatAllocator), with a free list of buffers of
// one size (the tile size of the first request; other sizes go to the heap). Never
// destroyed: a Mat may outlive every blender.
class RecyclingAllocator : public cv::MatAllocator {
 public:
  static constexpr size_t kMaxKeptBytes = size_t{64} << 20;

  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data, size_t* step,
                         cv::AccessFlag, cv::UMatUsageFlags) const override {
    size_t total = CV_ELEM_SIZE(type);
    for (int i = dims - 1; i >= 0; --i) {
      if (step) {
        if (data && step[i] != cv::Mat::AUTO_STEP) {
          CV_Assert(total <= step[i]);
          total = step[i];
        } else {
          step[i] = total;
        }
      }
      total *= sizes[i];
    }
    uchar* buffer = static_cast<uchar*>(data);
    if (!buffer) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (size_ == 0) size_ = total;
      if (total == size_ && !free_.empty()) {
        buffer = free_.back();
        free_.pop_back();
      }
    }
    cv::UMatData* u = new cv::UMatData(this);
    u->data = u->origdata = buffer ? buffer : static_cast<uchar*>(cv::fastMalloc(total));
    u->size = total;
    if (data) u->flags |= cv::UMatData::USER_ALLOCATED;
    return u;
  }
  bool allocate(cv::UMatData* u, cv::AccessFlag, cv::UMatUsageFlags) const override { return u; }
  void deallocate(cv::UMatData* u) const override {
    if (!u) return;
    CV_Assert(u->urefcount == 0 && u->refcount == 0);
    if (!(u->flags & cv::UMatData::USER_ALLOCATED)) {
      bool kept = false;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (u->size == size_ && (free_.size() + 1) * size_ <= kMaxKeptBytes) {
          free_.push_back(u->origdata);
          kept = true;
        }
      }
      if (!kept) cv::fastFree(u->origdata);
      u->origdata = nullptr;
    }
    delete u;
  }
  size_t KeptBytes() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return free_.size() * size_;
  }

 private:
  mutable std::mutex mutex_;
  mutable size_t size_ = 0;
  mutable std::vector<uchar*> free_;
};

RecyclingAllocator* CollapsedTileAllocator() {
  static RecyclingAllocator* const allocator = new RecyclingAllocator();
  return allocator;
}

}  // namespace

cv::Mat NewCollapsedTile(int size) {
  cv::Mat bgra;
  bgra.allocator = CollapsedTileAllocator();
  bgra.create(size, size, CV_8UC4);
  return bgra;
}

size_t KeptCollapsedTileBytes() { return CollapsedTileAllocator()->KeptBytes(); }

void PyrUpExact(const cv::Mat& src, cv::Mat* dst) { PyrUp4(src, dst); }

namespace multiband_internal {
bool Avx2() { return use_avx2; }
bool SetAvx2ForTesting(bool on) {
#if defined(ORTHOFUSE_AVX2_KERNELS)
  if (on && !CpuHasAvx2()) return false;
  use_avx2 = on;
  return true;
#else
  return !on;
#endif
}
}  // namespace multiband_internal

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
  if (bgr.depth() == CV_8U) {
    Premultiply<uchar>(bgr, weight, inner_, &gauss[0]);
  } else {
    Premultiply<float>(bgr, weight, inner_, &gauss[0]);
  }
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
  if (bgr_.depth() == CV_8U) {
    Premultiply<uchar>(bgr_(src), weight_(src), local, out);
  } else {
    Premultiply<float>(bgr_(src), weight_(src), local, out);
  }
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

namespace {

// The final pass of one core row: normalise band 0 (`s`, n pixels), add the upsampled
// coarser colour `a`, round to 8 bits and set alpha where the weight sum > eps.
// `out` is written with streaming stores if it is 16-byte aligned (the caller then issues
// an _mm_sfence() before the row is read).
void FinalRow(const float* s, const float* a, int n, float eps, uchar* out) {
#if defined(__SSE2__)
  const bool stream = reinterpret_cast<uintptr_t>(out) % 16 == 0;
  const __m128 tiny = _mm_set1_ps(kTinyWeight), one = _mm_set1_ps(1.0f);
  int x = 0;
  // Four pixels at a time: one division for their four weights (the same IEEE quotient per
  // lane as one division per pixel), 16 bytes stored at once.
  const __m128 eps4 = _mm_set1_ps(eps);
  const __m128i colour_bytes = _mm_set1_epi32(0x00ffffff);
  const __m128i alpha_byte = _mm_set1_epi32(static_cast<int>(0xff000000u));
#if defined(ORTHOFUSE_AVX2_KERNELS)
  if (Avx2()) x = multiband_avx2::FinalRow(s, a, n, eps, kTinyWeight, out);
#endif
  for (; x + 4 <= n; x += 4) {
    const __m128 p0 = _mm_loadu_ps(s + 4 * x), p1 = _mm_loadu_ps(s + 4 * x + 4);
    const __m128 p2 = _mm_loadu_ps(s + 4 * x + 8), p3 = _mm_loadu_ps(s + 4 * x + 12);
    const __m128 w = Weights4(p0, p1, p2, p3);
    const __m128 inv = _mm_and_ps(_mm_cmpgt_ps(w, tiny), _mm_div_ps(one, w));
    const __m128i c0 = _mm_cvtps_epi32(_mm_add_ps(_mm_mul_ps(p0, Lane<0>(inv)), _mm_loadu_ps(a + 4 * x)));
    const __m128i c1 = _mm_cvtps_epi32(_mm_add_ps(_mm_mul_ps(p1, Lane<1>(inv)), _mm_loadu_ps(a + 4 * x + 4)));
    const __m128i c2 = _mm_cvtps_epi32(_mm_add_ps(_mm_mul_ps(p2, Lane<2>(inv)), _mm_loadu_ps(a + 4 * x + 8)));
    const __m128i c3 = _mm_cvtps_epi32(_mm_add_ps(_mm_mul_ps(p3, Lane<3>(inv)), _mm_loadu_ps(a + 4 * x + 12)));
    __m128i px = _mm_packus_epi16(_mm_packs_epi32(c0, c1), _mm_packs_epi32(c2, c3));
    px = _mm_or_si128(_mm_and_si128(px, colour_bytes),
                      _mm_and_si128(_mm_castps_si128(_mm_cmpgt_ps(w, eps4)), alpha_byte));
    // Streamed: the collapsed tile is fresh memory, written once here and read much later
    // (by the tile writer), so a normal store would first read every line from memory.
    if (stream) {
      _mm_stream_si128(reinterpret_cast<__m128i*>(out + 4 * x), px);
    } else {
      _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 4 * x), px);
    }
  }
  for (; x < n; ++x) {
    const __m128 sv = _mm_loadu_ps(s + 4 * x);
    const __m128 w = Broadcast3(sv);
    const __m128 inv = _mm_and_ps(_mm_cmpgt_ps(w, tiny), _mm_div_ps(one, w));
    const __m128i c = _mm_cvtps_epi32(_mm_add_ps(_mm_mul_ps(sv, inv), _mm_loadu_ps(a + 4 * x)));
    const __m128i c8 = _mm_packus_epi16(_mm_packs_epi32(c, c), _mm_setzero_si128());
    uint32_t pixel = static_cast<uint32_t>(_mm_cvtsi128_si32(c8)) & 0x00ffffffu;
    if (s[4 * x + 3] > eps) pixel |= 0xff000000u;
    std::memcpy(out + 4 * x, &pixel, 4);
  }
#else
  for (int x = 0; x < n; ++x) {
    const float w = s[4 * x + 3];
    const float inv = w > kTinyWeight ? 1.0f / w : 0.0f;
    for (int k = 0; k < 3; ++k) {
      out[4 * x + k] = cv::saturate_cast<uchar>(s[4 * x + k] * inv + a[4 * x + k]);
    }
    out[4 * x + 3] = w > eps ? 255 : 0;
  }
#endif
}

}  // namespace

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
