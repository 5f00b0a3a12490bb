#pragma once

#include <opencv2/core.hpp>

namespace orthofuse {

// A dense per-pixel map from one computed exactly on a lattice: node (i, j) of `lattice`
// (CV_32F, any number of channels) is the value at pixel (i·step, j·step), and every pixel of
// the `size` output is interpolated bilinearly between its four nodes. The lattice must have
// at least size/step + 2 nodes per axis. For smooth mappings (ortho-rectification, map
// projections) that are too costly to evaluate at every pixel; stack several quantities as
// channels to interpolate them in one pass.
cv::Mat UpsampleLattice(const cv::Mat& lattice, cv::Size size, int step);

}  // namespace orthofuse
