#include "blender/internal/multiband_kernels.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include <opencv2/imgproc.hpp>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "blender/internal/multiband_tile_pyr_up.h"

namespace orthofuse {
namespace multiband_internal {
namespace {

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


// Level 0 of the pyramid inside `inner`: (I·w for B, G, R; w).
template <typename T>
void PremultiplyT(const cv::Mat& bgr, const cv::Mat& weight, const cv::Rect& inner,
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

}  // namespace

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

void Premultiply(const cv::Mat& bgr, const cv::Mat& weight, const cv::Rect& inner, cv::Mat* base) {
  if (bgr.depth() == CV_8U) {
    PremultiplyT<uchar>(bgr, weight, inner, base);
  } else {
    PremultiplyT<float>(bgr, weight, inner, base);
  }
}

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
}  // namespace orthofuse
