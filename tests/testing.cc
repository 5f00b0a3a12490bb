#include "tests/testing.h"

#include <opencv2/imgproc.hpp>

#include "core/base/random.h"

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <vector>

#include <unistd.h>

namespace orthofuse::testing {

namespace fs = std::filesystem;

std::optional<std::string> DataDir() {
  const char* env = std::getenv("ORTHOFUSE_DATA");
  if (env == nullptr || *env == '\0') return std::nullopt;
  fs::path dir(env);
  if (dir.is_relative()) {
    const char* src = std::getenv("ORTHOFUSE_SOURCE_DIR");
    dir = (src != nullptr ? fs::path(src) : fs::current_path()) / dir;
  }
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return std::nullopt;
  return fs::weakly_canonical(dir).string();
}

namespace {

// Folders made by MakeTempDir in this process, removed when it exits (set
// ORTHOFUSE_KEEP_TEST_DIRS=1 to keep them for a look).
struct TempDirs {
  std::mutex mutex;
  std::vector<fs::path> dirs;
  ~TempDirs() {
    const char* keep = std::getenv("ORTHOFUSE_KEEP_TEST_DIRS");
    if (keep != nullptr && *keep != '\0' && *keep != '0') return;
    std::error_code ec;
    for (const fs::path& dir : dirs) fs::remove_all(dir, ec);
  }
};
TempDirs& Created() {
  static TempDirs created;
  return created;
}

}  // namespace

std::string MakeTempDir(const std::string& prefix) {
  static std::atomic<int> counter{0};
  const fs::path dir = fs::temp_directory_path() /
                       ("orthofuse_" + prefix + "_" + std::to_string(getpid()) + "_" +
                        std::to_string(counter++));
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    std::lock_guard<std::mutex> lock(Created().mutex);
    Created().dirs.push_back(dir);
  }
  return dir.string();
}

std::string WriteFile(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write " + path);
  out << text;
  return path;
}

cv::Mat SyntheticImage(int width, int height, uint64_t seed) {
  Rng rng(seed);
  cv::Mat acc(height, width, CV_32F, cv::Scalar(0));
  for (double sigma : {1.0, 3.0, 9.0, 27.0}) {
    cv::Mat noise(height, width, CV_32F);
    for (int y = 0; y < height; ++y) {
      float* row = noise.ptr<float>(y);
      for (int x = 0; x < width; ++x) row[x] = static_cast<float>(rng.Uniform(-1, 1));
    }
    cv::GaussianBlur(noise, noise, cv::Size(0, 0), sigma);
    cv::normalize(noise, noise, -1, 1, cv::NORM_MINMAX);
    acc += noise * (20.0 + 10.0 * sigma / 9.0);
  }
  cv::Mat image;
  acc.convertTo(image, CV_8U, 1.0, 128.0);
  for (int i = 0; i < 60; ++i) {
    const cv::Point c(rng.Int(0, width - 1), rng.Int(0, height - 1));
    const cv::Scalar value(rng.Int(0, 255));
    if (i % 2 == 0) {
      cv::rectangle(image, cv::Rect(c.x, c.y, rng.Int(8, 60), rng.Int(8, 60)), value, cv::FILLED);
    } else {
      cv::circle(image, c, rng.Int(4, 30), value, cv::FILLED);
    }
  }
  return image;
}

}  // namespace orthofuse::testing
