#pragma once

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include <cstdint>
#include <optional>
#include <string>

namespace orthofuse::testing {

// The shared test data folder (../shared/data), from the environment variable
// ORTHOFUSE_DATA; a relative value is taken relative to the source tree. nullopt when the
// variable is unset or the folder is absent.
std::optional<std::string> DataDir();

// A fresh empty folder under the system temp dir, unique per call; removed with everything
// in it when the test process exits (unless ORTHOFUSE_KEEP_TEST_DIRS=1).
std::string MakeTempDir(const std::string& prefix);

// Writes `text` to `path` (creating it); returns path.
std::string WriteFile(const std::string& path, const std::string& text);

// Aerial-like 8-bit gray texture for feature tests: noise blurred at several scales
// (fields, bushes, grain) plus filled rectangles and circles (roofs, roads). Deterministic
// for a seed.
cv::Mat SyntheticImage(int width, int height, uint64_t seed);

}  // namespace orthofuse::testing

// Puts the data folder path in `var`, or skips the test with a message naming the variable.
// Use as the first line of a test: ORTHOFUSE_REQUIRE_DATA(data);
#define ORTHOFUSE_REQUIRE_DATA(var)                                                   \
  const auto var##_opt = ::orthofuse::testing::DataDir();                             \
  if (!var##_opt) {                                                                   \
    GTEST_SKIP() << "ORTHOFUSE_DATA is not set or not a folder: real-data test skipped"; \
  }                                                                                   \
  const std::string var = *var##_opt
