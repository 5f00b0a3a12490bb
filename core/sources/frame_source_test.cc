#include "core/sources/frame_source.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <filesystem>

#include "tests/testing.h"

namespace orthofuse {
namespace {

using ::orthofuse::testing::MakeTempDir;
using ::orthofuse::testing::WriteFile;

std::string ErrorOf(const std::string& path) {
  try {
    OpenFrameSource(path, FrameSourceOptions());
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(OpenFrameSource, UnknownPathsGiveClearErrors) {
  const std::string dir = MakeTempDir("open");
  const std::string absent = dir + "/nothing-here";
  const std::string error = ErrorOf(absent);
  EXPECT_EQ(error.rfind(absent + ": no such file or folder; accepted: a video file", 0), 0u)
      << error;
  EXPECT_NE(error.find("NPU Drone-Map dataset folder (config.cfg, trajectory.txt, rgb/)"),
            std::string::npos);
  WriteFile(dir + "/readme.txt", "hello");
  EXPECT_EQ(ErrorOf(dir).rfind(dir + ": folder is not a frame source; accepted:", 0), 0u)
      << ErrorOf(dir);
  EXPECT_EQ(ErrorOf(dir + "/readme.txt").rfind(dir + "/readme.txt: cannot open as a video", 0),
            0u)
      << ErrorOf(dir + "/readme.txt");
}

TEST(OpenFrameSource, ChoosesByLayout) {
  const std::string dir = MakeTempDir("open");
  // Flight folder with frames/ + frames.csv.
  const std::string flight = dir + "/flight";
  std::filesystem::create_directories(flight + "/frames");
  cv::imwrite(flight + "/frames/0.png", cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(7)));
  WriteFile(flight + "/frames.csv", "file,time\nframes/0.png,0\n");
  EXPECT_STREQ(ToString(OpenFrameSource(flight, FrameSourceOptions())->Info().kind), "frame-folder");
  // Flight folder with video.avi.
  const std::string video = dir + "/video-flight";
  std::filesystem::create_directories(video);
  {
    cv::VideoWriter writer(video + "/video.avi", cv::CAP_FFMPEG,
                           cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 5.0, cv::Size(16, 16));
    for (int i = 0; i < 3; ++i) writer.write(cv::Mat(16, 16, CV_8UC3, cv::Scalar::all(i)));
  }
  const auto source = OpenFrameSource(video, FrameSourceOptions());
  EXPECT_STREQ(ToString(source->Info().kind), "video");
  EXPECT_EQ(source->Info().path, video + "/video.avi");
  // Bad options are rejected by name.
  FrameSourceOptions bad;
  bad.stride = 0;
  EXPECT_THROW(OpenFrameSource(video, bad), InputError);
}

TEST(OpenFrameSource, RealDatasets) {
  ORTHOFUSE_REQUIRE_DATA(data);
  EXPECT_STREQ(ToString(OpenFrameSource(data + "/phantom3-village", FrameSourceOptions())->Info().kind),
            "npu-dataset");
  const auto photos = OpenFrameSource(data + "/brighton-beach/images", FrameSourceOptions());
  EXPECT_STREQ(ToString(photos->Info().kind), "photo-folder");
  EXPECT_EQ(photos->Info().frame_count, 18);
}

}  // namespace
}  // namespace orthofuse
