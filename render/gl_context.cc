#include "render/gl_context.h"

#include <opencv2/imgproc.hpp>

namespace orthofuse {

cv::Mat GlContext::ReadPixels() const {
  const GlFunctions& g = gl();
  cv::Mat bottom_up(height(), width(), CV_8UC4);
  g.PixelStorei(GL_PACK_ALIGNMENT, 4);
  g.ReadPixels(0, 0, width(), height(), GL_BGRA, GL_UNSIGNED_BYTE, bottom_up.data);
  CheckGl(g, "glReadPixels");
  // GL's row 0 is the bottom row; the top row first, as OpenCV writes it.
  cv::Mat bgra;
  cv::flip(bottom_up, bgra, 0);
  return bgra;
}

}  // namespace orthofuse
