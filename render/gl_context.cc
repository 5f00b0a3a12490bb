#include "render/gl_context.h"

#include <opencv2/imgproc.hpp>

namespace orthofuse {

cv::Mat GlContext::ReadPixels() const {
  const GlFunctions& g = gl();
  cv::Mat rgba(height(), width(), CV_8UC4);
  g.PixelStorei(GL_PACK_ALIGNMENT, 1);
  g.ReadPixels(0, 0, width(), height(), GL_RGBA, GL_UNSIGNED_BYTE, rgba.data);
  CheckGl(g, "glReadPixels");
  // GL's row 0 is the bottom row; BGRA with the top row first, as OpenCV writes it.
  cv::Mat bgra;
  cv::flip(rgba, rgba, 0);
  cv::cvtColor(rgba, bgra, cv::COLOR_RGBA2BGRA);
  return bgra;
}

}  // namespace orthofuse
