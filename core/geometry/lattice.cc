#include "core/geometry/lattice.h"

#include <opencv2/imgproc.hpp>

namespace orthofuse {

cv::Mat UpsampleLattice(const cv::Mat& lattice, cv::Size size, int step) {
  CV_Assert(lattice.depth() == CV_32F && step >= 1);
  CV_Assert(lattice.cols >= size.width / step + 2 && lattice.rows >= size.height / step + 2);
  cv::Mat at_x(size, CV_32F), at_y(size, CV_32F);
  for (int r = 0; r < size.height; ++r) {
    float* ax = at_x.ptr<float>(r);
    float* ay = at_y.ptr<float>(r);
    for (int c = 0; c < size.width; ++c) {
      ax[c] = static_cast<float>(c) / step;
      ay[c] = static_cast<float>(r) / step;
    }
  }
  cv::Mat out;
  cv::remap(lattice, out, at_x, at_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

}  // namespace orthofuse
