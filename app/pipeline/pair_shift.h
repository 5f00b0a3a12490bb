#pragma once
// --check-alignment: how far one rectified keyframe is shifted against another where they
// overlap (`map` and the photo path of `run`).
#include "blender/orthorectifier.h"

namespace orthofuse {

// Shift of b's rectified image against a's in their overlap, mosaic px (phase correlation
// refined by Lucas-Kanade). False when the overlap is under 64 x 64 px or the correlation
// is too weak to trust.
bool PairShift(const OrthoPatch& a, const OrthoPatch& b, double* shift_px);

}  // namespace orthofuse
