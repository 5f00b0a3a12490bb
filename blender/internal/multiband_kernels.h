#pragma once

// The per-pixel row kernels of the multiband blender (blender/multiband_tile.cc). They treat
// one CV_32FC4 pixel (B, G, R, w) as one SSE2 register (x86-64 baseline), or two pixels per
// AVX2 register where the CPU has it (blender/multiband_kernels_avx2.h), and select instead
// of branching, with the very same float operations as the scalar fallback (IEEE division,
// no reciprocal estimate, no FMA): all paths give identical bits. Internal to the blender;
// tested through multiband_tile_test.cc.

#include <opencv2/core.hpp>

namespace orthofuse {
namespace multiband_internal {

// Summed weights at or below this are "no data" (normalised colour 0). Far below any
// weight the blender produces, far above float denormals.
constexpr float kTinyWeight = 1e-8f;

// True when the AVX2 row kernels are in use (the CPU has AVX2, unless a test said otherwise).
bool Avx2();
// Tests only: turns the AVX2 row kernels on or off (they are on where the CPU has AVX2).
// Returns false, changing nothing, if they cannot be turned on here. Not thread-safe.
bool SetAvx2ForTesting(bool on);

// True if PyrUp4() takes its own SSE2/AVX2 path for `src` (else cv::pyrUp).
bool OwnPyrUp(const cv::Mat& src);
// cv::pyrUp(src, *dst, dst->size()) for dst twice the size of src, bit for bit.
void PyrUp4(const cv::Mat& src, cv::Mat* dst);

// Level 0 of the pyramid inside `inner` of *base: (I·w for B, G, R; w), from a CV_8UC3 or
// CV_32FC3 `bgr` and CV_32FC1 `weight` (clamped at 0) of inner's size.
void Premultiply(const cv::Mat& bgr, const cv::Mat& weight, const cv::Rect& inner, cv::Mat* base);

// One pass per band, over Gaussian (I·w, w) `gauss` and the upsampled coarser colour `up`
// (nullptr: zero): n = w > tiny ? I·w / w : up (push-pull fill, the colour the collapse will
// reconstruct where this band has no weight, so one contribution collapses to itself);
// filled = n (skipped if nullptr); band = ((n - up)·w, w). `band` may be `gauss` itself.
void BandPass(const cv::Mat& gauss, const cv::Mat* up, cv::Mat* filled, cv::Mat* band);
// One row of BandPass() (n pixels; `u`, `f` may be null; `o` may be `g`); `stream`: `o` is
// 16-byte aligned and written with streaming stores (the caller fences).
void BandPassRow(const float* g, const float* u, float* f, float* o, int n, bool stream);
// *acc += sign × in (exact for sign ±1: cv::add / cv::subtract).
void AddScaled(const cv::Mat& in, double sign, cv::Mat* acc);
// acc += sign × the band of BandPassRow() over n pixels, bit for bit as computing the band
// and adding it with AddScaled().
void AccumulateBandRow(const float* g, const float* u, float* acc, int n, double sign);
// dst = (src.bgr / src.w, 0) where src.w > kTinyWeight, else 0; plus `add` if given (all
// three the same size).
void Normalise(const cv::Mat& src, const cv::Mat* add, cv::Mat* dst);
// The final pass of one core row: normalise band 0 (`s`, n pixels), add the upsampled
// coarser colour `a`, round to 8 bits and set alpha where the weight sum > eps. `out` is
// written with streaming stores if it is 16-byte aligned (the caller then issues an
// _mm_sfence() before the row is read).
void FinalRow(const float* s, const float* a, int n, float eps, uchar* out);

}  // namespace multiband_internal
}  // namespace orthofuse
