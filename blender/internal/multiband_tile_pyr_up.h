#pragma once

// PyrUpPairs(): cv::pyrUp of CV_32FC4 in SSE2, bit for bit, whose output rows a caller can
// consume two at a time. Internal to the blender (tested through PyrUpExact()).

#include <algorithm>
#include <vector>

#include <opencv2/core.hpp>

#include "blender/internal/multiband_kernels.h"
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#if defined(ORTHOFUSE_AVX2_KERNELS)
#include "blender/internal/multiband_kernels_avx2.h"
#endif

namespace orthofuse {
namespace multiband_internal {

// cv::pyrUp of a CV_32FC4 image (w, h >= 2) into one exactly twice its size, bit for bit:
// the same float operations in the same order as OpenCV 4's pyrUp_ (horizontal pass
// (s[x-1] + 6·s[x]) + s[x+1] and 4·(s[x] + s[x+1]), its left border reflected, its right one
// and the bottom replicated; vertical ((r0 + 6·r1) + r2)/64 and (r1 + r2)/16), one pixel per
// SSE2 register (two per AVX2 register where the CPU has it), no index table: ~2.5x faster
// than cv::pyrUp on cache-sized images.
// Output rows 2y and 2y+1 are written to row(2y), row(2y+1) (2w pixels each), then done(y) is
// called, so that a caller can consume them while they are in the cache.
#if defined(__SSE2__)
constexpr bool kOwnPyrUp = true;
template <typename Row, typename Done>
void PyrUpPairs(const cv::Mat& src, Row row, Done done) {
  const int w = src.cols, h = src.rows;
  thread_local std::vector<float> ring;  // the horizontal pass of three source rows
  const size_t row_floats = static_cast<size_t>(8) * w;
  if (ring.size() < 3 * row_floats) ring.resize(3 * row_floats);
  float* rows[3] = {ring.data(), ring.data() + row_floats, ring.data() + 2 * row_floats};
  const __m128 six = _mm_set1_ps(6.0f), four = _mm_set1_ps(4.0f), two = _mm_set1_ps(2.0f);
  const __m128 seven = _mm_set1_ps(7.0f), eight = _mm_set1_ps(8.0f);
  auto horizontal = [&](int sy, float* out) {
    const float* s = src.ptr<float>(sy);
    {
      const __m128 p0 = _mm_loadu_ps(s), c0 = _mm_loadu_ps(s + 4);
      _mm_storeu_ps(out, _mm_add_ps(_mm_mul_ps(p0, six), _mm_mul_ps(c0, two)));
      _mm_storeu_ps(out + 4, _mm_mul_ps(_mm_add_ps(p0, c0), four));
    }
    int x = 1;
#if defined(ORTHOFUSE_AVX2_KERNELS)
    if (Avx2()) x = multiband_avx2::PyrUpHorizontal(s, w, out);
#endif
    __m128 p = _mm_loadu_ps(s + 4 * (x - 1)), c = _mm_loadu_ps(s + 4 * x);
    for (; x < w - 1; ++x) {
      const __m128 q = _mm_loadu_ps(s + 4 * (x + 1));
      _mm_storeu_ps(out + 8 * x, _mm_add_ps(_mm_add_ps(p, _mm_mul_ps(c, six)), q));
      _mm_storeu_ps(out + 8 * x + 4, _mm_mul_ps(_mm_add_ps(c, q), four));
      p = c;
      c = q;
    }
    _mm_storeu_ps(out + 8 * (w - 1), _mm_add_ps(p, _mm_mul_ps(c, seven)));
    _mm_storeu_ps(out + 8 * (w - 1) + 4, _mm_mul_ps(c, eight));
  };
  // Source row sy (-1 .. h) as pyrUp_ reads it: -1 reflects to 1, h replicates h - 1; its
  // horizontal pass goes to rows[(sy + 1) % 3].
  horizontal(1, rows[0]);
  horizontal(0, rows[1]);
  const __m128 scale = _mm_set1_ps(1.0f / 64.0f), scale4 = _mm_set1_ps(1.0f / 16.0f);
  const int n = 8 * w;
  for (int y = 0; y < h; ++y) {
    horizontal(std::min(y + 1, h - 1), rows[(y + 2) % 3]);
    const float* r0 = rows[y % 3];
    const float* r1 = rows[(y + 1) % 3];
    const float* r2 = rows[(y + 2) % 3];
    float* d0 = row(2 * y);
    float* d1 = row(2 * y + 1);
    int x = 0;
#if defined(ORTHOFUSE_AVX2_KERNELS)
    if (Avx2()) {
      multiband_avx2::PyrUpVertical(r0, r1, r2, n, d0, d1);
      x = n;
    }
#endif
    for (; x < n; x += 4) {
      const __m128 a = _mm_loadu_ps(r0 + x), b = _mm_loadu_ps(r1 + x), c = _mm_loadu_ps(r2 + x);
      _mm_storeu_ps(d1 + x, _mm_mul_ps(scale4, _mm_add_ps(b, c)));
      _mm_storeu_ps(d0 + x, _mm_mul_ps(scale, _mm_add_ps(_mm_add_ps(_mm_mul_ps(six, b), a), c)));
    }
    done(y);
  }
}
#else
constexpr bool kOwnPyrUp = false;
#endif

}  // namespace multiband_internal
}  // namespace orthofuse
