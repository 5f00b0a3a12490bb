#include "app/pipeline/footprint_coverage.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace orthofuse {

FootprintCoverage::FootprintCoverage(double cell_m) : cell_m_(cell_m) {
  if (!(cell_m > 0 && std::isfinite(cell_m))) throw std::invalid_argument("FootprintCoverage: cell_m must be > 0");
}

template <typename Visit>
void FootprintCoverage::ForEachCell(const std::vector<cv::Point2f>& polygon, Visit visit) const {
  if (polygon.size() < 3) return;
  double y_lo = polygon[0].y, y_hi = polygon[0].y;
  for (const cv::Point2f& p : polygon) {
    y_lo = std::min<double>(y_lo, p.y);
    y_hi = std::max<double>(y_hi, p.y);
  }
  // Row j holds cell centres at y = (j + 0.5) * cell; the convex polygon cuts that line in
  // one interval, from its edges crossing it.
  const int64_t j0 = static_cast<int64_t>(std::ceil(y_lo / cell_m_ - 0.5));
  const int64_t j1 = static_cast<int64_t>(std::floor(y_hi / cell_m_ - 0.5));
  for (int64_t j = j0; j <= j1; ++j) {
    const double y = (static_cast<double>(j) + 0.5) * cell_m_;
    double x_lo = INFINITY, x_hi = -INFINITY;
    for (size_t k = 0; k < polygon.size(); ++k) {
      const cv::Point2f& a = polygon[k];
      const cv::Point2f& b = polygon[(k + 1) % polygon.size()];
      if ((a.y <= y && y <= b.y) || (b.y <= y && y <= a.y)) {
        const double x = a.y == b.y ? a.x : a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y);
        x_lo = std::min(x_lo, a.y == b.y ? std::min<double>(a.x, b.x) : x);
        x_hi = std::max(x_hi, a.y == b.y ? std::max<double>(a.x, b.x) : x);
      }
    }
    if (!(x_lo <= x_hi)) continue;
    const int64_t i0 = static_cast<int64_t>(std::ceil(x_lo / cell_m_ - 0.5));
    const int64_t i1 = static_cast<int64_t>(std::floor(x_hi / cell_m_ - 0.5));
    for (int64_t i = i0; i <= i1; ++i) visit(i, j);
  }
}

void FootprintCoverage::Add(const std::vector<cv::Point2f>& footprint) {
  ForEachCell(footprint, [this](int64_t i, int64_t j) {
    Block& block = blocks_[BlockKey(i >> kBlockBits, j >> kBlockBits)];
    if (block.empty()) block.assign(64, 0);
    block[static_cast<size_t>(j & 63)] |= uint64_t{1} << (i & 63);
  });
}

double FootprintCoverage::CoveredFraction(const std::vector<cv::Point2f>& footprint) const {
  int64_t inside = 0, covered = 0;
  ForEachCell(footprint, [&](int64_t i, int64_t j) {
    ++inside;
    const auto it = blocks_.find(BlockKey(i >> kBlockBits, j >> kBlockBits));
    if (it != blocks_.end() && (it->second[static_cast<size_t>(j & 63)] >> (i & 63) & 1)) ++covered;
  });
  return inside > 0 ? static_cast<double>(covered) / static_cast<double>(inside) : 0.0;
}

}  // namespace orthofuse
