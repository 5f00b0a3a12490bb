#pragma once

#include <algorithm>
#include <vector>

namespace orthofuse {

// The upper median of `v` (the element at index size/2 once sorted; for an even count the
// larger of the two middle values), 0 for an empty vector. Takes a copy: O(n) with
// nth_element. For error statistics with the two-middle mean, see ErrorStats
// (core/trajectory_eval.h).
inline double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace orthofuse
