// Built with -mavx2 -ffp-contract=off (blender/CMakeLists.txt). See the header: no C++
// header with inline code may be included here.
#include "blender/internal/multiband_kernels_avx2.h"

#include <immintrin.h>

namespace orthofuse {
namespace multiband_avx2 {
namespace {

// All bits set in the colour lanes (0..2 of each pixel), clear in the weight lane.
inline __m256 ColourMask() {
  return _mm256_castsi256_ps(_mm256_set_epi32(0, -1, -1, -1, 0, -1, -1, -1));
}
inline __m256 Select(__m256 mask, __m256 a, __m256 b) {
  return _mm256_or_ps(_mm256_and_ps(mask, a), _mm256_andnot_ps(mask, b));
}
// The weight (lane 3) of each of the two pixels in all four of its lanes.
inline __m256 Weight(__m256 p) { return _mm256_permute_ps(p, 0xFF); }
// a > b, ordered (as _mm_cmpgt_ps).
inline __m256 Greater(__m256 a, __m256 b) { return _mm256_cmp_ps(a, b, _CMP_GT_OS); }

}  // namespace

int PremultiplyBgr8(const uint8_t* bgr, const float* w, int n, float* out) {
  const __m128i take_lo = _mm_setr_epi8(0, 1, 2, -128, 3, 4, 5, -128, 6, 7, 8, -128, 9, 10, 11, -128);
  const __m128i take_hi = _mm_setr_epi8(4, 5, 6, -128, 7, 8, 9, -128, 10, 11, 12, -128, 13, 14, 15, -128);
  const __m256 one3 = _mm256_setr_ps(0, 0, 0, 1, 0, 0, 0, 1);
  const __m256 zero = _mm256_setzero_ps();
  const __m256i i01 = _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1);
  const __m256i i23 = _mm256_setr_epi32(2, 2, 2, 2, 3, 3, 3, 3);
  const __m256i i45 = _mm256_setr_epi32(4, 4, 4, 4, 5, 5, 5, 5);
  const __m256i i67 = _mm256_setr_epi32(6, 6, 6, 6, 7, 7, 7, 7);
  int x = 0;
  for (; x + 8 <= n; x += 8) {  // reads bytes [3x, 3x + 24)
    const uint8_t* p = bgr + 3 * x;
    const __m128i q0 = _mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)), take_lo);
    const __m128i q1 = _mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 8)), take_hi);
    auto pixels = [&](__m128i q) {  // the low two BGR0 pixels of q as (B, G, R, 1) floats
      return _mm256_or_ps(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(q)), one3);
    };
    // max(0, w) as the SSE2 code: (0 > w ? 0 : w), NaN and -0 included.
    const __m256 w8 = _mm256_max_ps(zero, _mm256_loadu_ps(w + x));
    float* o = out + 4 * x;
    _mm256_storeu_ps(o, _mm256_mul_ps(pixels(q0), _mm256_permutevar8x32_ps(w8, i01)));
    _mm256_storeu_ps(o + 8, _mm256_mul_ps(pixels(_mm_srli_si128(q0, 8)), _mm256_permutevar8x32_ps(w8, i23)));
    _mm256_storeu_ps(o + 16, _mm256_mul_ps(pixels(q1), _mm256_permutevar8x32_ps(w8, i45)));
    _mm256_storeu_ps(o + 24, _mm256_mul_ps(pixels(_mm_srli_si128(q1, 8)), _mm256_permutevar8x32_ps(w8, i67)));
  }
  return x;
}

int PyrUpHorizontal(const float* s, int w, float* out) {
  const __m256 six = _mm256_set1_ps(6.0f), four = _mm256_set1_ps(4.0f);
  int x = 1;
  for (; x + 2 <= w - 1; x += 2) {  // source pixels x - 1 .. x + 2
    const __m256 p = _mm256_loadu_ps(s + 4 * (x - 1));
    const __m256 c = _mm256_loadu_ps(s + 4 * x);
    const __m256 q = _mm256_loadu_ps(s + 4 * (x + 1));
    const __m256 even = _mm256_add_ps(_mm256_add_ps(p, _mm256_mul_ps(c, six)), q);
    const __m256 odd = _mm256_mul_ps(_mm256_add_ps(c, q), four);
    _mm256_storeu_ps(out + 8 * x, _mm256_permute2f128_ps(even, odd, 0x20));
    _mm256_storeu_ps(out + 8 * x + 8, _mm256_permute2f128_ps(even, odd, 0x31));
  }
  return x;
}

void PyrUpVertical(const float* a, const float* b, const float* c, int n, float* d0, float* d1) {
  const __m256 six = _mm256_set1_ps(6.0f);
  const __m256 scale = _mm256_set1_ps(1.0f / 64.0f), scale4 = _mm256_set1_ps(1.0f / 16.0f);
  int x = 0;
  for (; x + 8 <= n; x += 8) {
    const __m256 va = _mm256_loadu_ps(a + x), vb = _mm256_loadu_ps(b + x), vc = _mm256_loadu_ps(c + x);
    _mm256_storeu_ps(d1 + x, _mm256_mul_ps(scale4, _mm256_add_ps(vb, vc)));
    _mm256_storeu_ps(d0 + x, _mm256_mul_ps(scale, _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(six, vb), va), vc)));
  }
  if (x < n) {  // n is a multiple of 4
    const __m128 six4 = _mm_set1_ps(6.0f);
    const __m128 va = _mm_loadu_ps(a + x), vb = _mm_loadu_ps(b + x), vc = _mm_loadu_ps(c + x);
    _mm_storeu_ps(d1 + x, _mm_mul_ps(_mm_set1_ps(1.0f / 16.0f), _mm_add_ps(vb, vc)));
    _mm_storeu_ps(d0 + x, _mm_mul_ps(_mm_set1_ps(1.0f / 64.0f),
                                     _mm_add_ps(_mm_add_ps(_mm_mul_ps(six4, vb), va), vc)));
  }
}

namespace {
// One pair of pixels of the band pass: n = w > tiny ? g / w : u; returns the band
// ((n - u)·w, w) and sets *filled = (n, 0).
inline __m256 BandPair(__m256 gv, __m256 uv, __m256 tiny, __m256* filled) {
  const __m256 w = Weight(gv);
  const __m256 inv = _mm256_div_ps(_mm256_set1_ps(1.0f), w);
  const __m256 nv = Select(Greater(w, tiny), _mm256_mul_ps(gv, inv), uv);
  *filled = _mm256_and_ps(nv, ColourMask());
  return Select(ColourMask(), _mm256_mul_ps(_mm256_sub_ps(nv, uv), w), w);
}
}  // namespace

namespace {
// The band pass over pixel pairs [0, n - n % 2): store(x, band, filled) for each.
template <typename Store>
int BandPairs(const float* g, const float* u, int n, float tiny, Store store) {
  const __m256 t = _mm256_set1_ps(tiny);
  int x = 0;
  for (; x + 2 <= n; x += 2) {
    const __m256 uv = u ? _mm256_loadu_ps(u + 4 * x) : _mm256_setzero_ps();
    __m256 filled;
    const __m256 band = BandPair(_mm256_loadu_ps(g + 4 * x), uv, t, &filled);
    store(x, band, filled);
  }
  return x;
}
}  // namespace

int BandPass(const float* g, const float* u, float* f, float* o, int n, float tiny) {
  return BandPairs(g, u, n, tiny, [&](int x, __m256 band, __m256 filled) {
    if (f) _mm256_storeu_ps(f + 4 * x, filled);
    _mm256_storeu_ps(o + 4 * x, band);
  });
}

int BandPassAccumulate(const float* g, const float* u, float* acc, int n, bool subtract,
                       float tiny) {
  return BandPairs(g, u, n, tiny, [&](int x, __m256 band, __m256) {
    const __m256 a = _mm256_loadu_ps(acc + 4 * x);
    _mm256_storeu_ps(acc + 4 * x, subtract ? _mm256_sub_ps(a, band) : _mm256_add_ps(a, band));
  });
}

int Normalise(const float* s, const float* a, int n, float* d, float tiny) {
  const __m256 t = _mm256_set1_ps(tiny), one = _mm256_set1_ps(1.0f);
  int x = 0;
  for (; x + 2 <= n; x += 2) {
    const __m256 sv = _mm256_loadu_ps(s + 4 * x);
    const __m256 w = Weight(sv);
    const __m256 inv = _mm256_and_ps(Greater(w, t), _mm256_div_ps(one, w));
    const __m256 av = a ? _mm256_loadu_ps(a + 4 * x) : _mm256_setzero_ps();
    _mm256_storeu_ps(d + 4 * x, _mm256_and_ps(_mm256_add_ps(_mm256_mul_ps(sv, inv), av), ColourMask()));
  }
  return x;
}

int FinalRow(const float* s, const float* a, int n, float eps, float tiny, uint8_t* out) {
  const bool stream = reinterpret_cast<uintptr_t>(out) % 32 == 0;
  const __m256 t = _mm256_set1_ps(tiny), one = _mm256_set1_ps(1.0f), e = _mm256_set1_ps(eps);
  const __m256i alpha = _mm256_set1_epi32(255);
  const __m256i order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
  // Two pixels' colour as int32 (rounded as _mm_cvtps_epi32) with the weight lane replaced
  // by the alpha (255 where w > eps): after the saturating packs below the same bytes as the
  // SSE2 code's colour bytes | alpha byte.
  auto pair = [&](int x) {
    const __m256 p = _mm256_loadu_ps(s + 4 * x);
    const __m256 w = Weight(p);
    const __m256 inv = _mm256_and_ps(Greater(w, t), _mm256_div_ps(one, w));
    const __m256i c = _mm256_cvtps_epi32(_mm256_add_ps(_mm256_mul_ps(p, inv), _mm256_loadu_ps(a + 4 * x)));
    const __m256i alpha_lane = _mm256_and_si256(_mm256_castps_si256(Greater(w, e)), alpha);
    return _mm256_blend_epi32(c, alpha_lane, 0x88);
  };
  int x = 0;
  for (; x + 8 <= n; x += 8) {
    // packs/packus work within 128-bit halves: pixels come out as 0 2 4 6 | 1 3 5 7.
    const __m256i lo = _mm256_packs_epi32(pair(x), pair(x + 2));
    const __m256i hi = _mm256_packs_epi32(pair(x + 4), pair(x + 6));
    const __m256i px = _mm256_permutevar8x32_epi32(_mm256_packus_epi16(lo, hi), order);
    if (stream) {
      _mm256_stream_si256(reinterpret_cast<__m256i*>(out + 4 * x), px);
    } else {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + 4 * x), px);
    }
  }
  return x;
}

}  // namespace multiband_avx2
}  // namespace orthofuse
