#pragma once

// AVX2 row kernels of the multiband blender (blender/multiband_tile.cc), two CV_32FC4
// pixels per register. Each does exactly the float operations of the SSE2 code it stands in
// for, in the same order (IEEE division, no FMA: the file is built with -mavx2 only and
// -ffp-contract=off), so the results are the same bits; tested through
// multiband_internal::SetAvx2ForTesting() in multiband_tile_test.cc.
//
// Called only when the CPU has AVX2 (multiband_tile.cc checks once). The .cc includes no
// header with inline C++ code (only <immintrin.h>), so that no AVX2 copy of an inline
// function can be picked by the linker for the rest of the program. Each kernel does a
// prefix of the row and returns how many pixels it did; the SSE2 code does the rest.

#include <cstdint>

namespace orthofuse {
namespace multiband_avx2 {

// Premultiply of 8-bit BGR: out[4x..4x+3] = (B, G, R, 1) · max(0, w[x]).
int PremultiplyBgr8(const uint8_t* bgr, const float* w, int n, float* out);

// pyrUp's horizontal pass over source pixels [1, w - 1) of a row `s` of w pixels (w >= 4):
// out[8x..8x+3] = (s[x-1] + 6·s[x]) + s[x+1], out[8x+4..8x+7] = 4·(s[x] + s[x+1]). Returns
// the first x not done.
int PyrUpHorizontal(const float* s, int w, float* out);
// pyrUp's vertical pass over `n` floats (a multiple of 4): d1 = (b + c)/16·, d0 =
// ((6·b + a) + c)/64· (as the SSE2 code: multiplications by 1/16 and 1/64).
void PyrUpVertical(const float* a, const float* b, const float* c, int n, float* d0, float* d1);

// `tiny`: the summed weight at or below which a pixel has no data (kTinyWeight).
// BandPass() of n pixels (`u` may be null: zero; `f` may be null: not written; `o` may be
// `g`). No streaming stores.
int BandPass(const float* g, const float* u, float* f, float* o, int n, float tiny);
// The band of BandPass() (no `f`) added to `acc`, or subtracted from it if `subtract`.
int BandPassAccumulate(const float* g, const float* u, float* acc, int n, bool subtract,
                       float tiny);

// Normalise() of n pixels (`a` may be null: zero).
int Normalise(const float* s, const float* a, int n, float* d, float tiny);

// FinalRow() of n pixels; `out` is written with streaming stores when 32-byte aligned (the
// caller issues the fence).
int FinalRow(const float* s, const float* a, int n, float eps, float tiny, uint8_t* out);

}  // namespace multiband_avx2
}  // namespace orthofuse
