#include "core/sources/video_source.h"

#include <gtest/gtest.h>
#include <opencv2/videoio.hpp>

#include <cmath>
#include <vector>

#include "tests/testing.h"

namespace orthofuse {
namespace {

using ::orthofuse::testing::MakeTempDir;
using ::orthofuse::testing::WriteFile;

constexpr int kFrames = 12;
constexpr double kFps = 10.0;

// Writes kFrames 64x48 frames whose blue level is 20 * k; returns the path.
std::string WriteVideo(const std::string& path, const char* fourcc) {
  cv::VideoWriter writer(path, cv::CAP_FFMPEG,
                         cv::VideoWriter::fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3]),
                         kFps, cv::Size(64, 48));
  EXPECT_TRUE(writer.isOpened()) << path;
  for (int k = 0; k < kFrames; ++k) writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(20 * k, 0, 0)));
  return path;
}

void ExpectFramesAtKOverFps(const std::string& path, const std::string& codec) {
  VideoSource video(path, FrameSourceOptions());
  const FrameSourceInfo& info = video.Info();
  EXPECT_EQ(info.kind, FrameSourceKind::kVideo);
  EXPECT_EQ(info.codec, codec);
  EXPECT_EQ(info.frame_count, kFrames);
  EXPECT_FALSE(info.frame_count_exact);
  EXPECT_DOUBLE_EQ(info.nominal_fps, kFps);
  EXPECT_EQ(info.width_px, 64);
  EXPECT_EQ(info.height_px, 48);
  EXPECT_EQ(info.first_t_v_ns, 0);
  EXPECT_EQ(info.last_t_v_ns, 1100000000);
  Frame frame;
  int64_t k = 0;
  for (; video.Next(&frame); ++k) {
    EXPECT_EQ(frame.index, k);
    EXPECT_EQ(frame.t_v_ns, k * 100000000) << "frame " << k;  // k / fps, to the ns
    EXPECT_EQ(frame.name, "frame " + std::to_string(k));
    ASSERT_EQ(frame.image.type(), CV_8UC3);
    EXPECT_NEAR(frame.image.at<cv::Vec3b>(24, 32)[0], 20 * k, 6) << "frame " << k;
  }
  EXPECT_EQ(k, kFrames);
  EXPECT_EQ(video.Report().records_used, kFrames);
  EXPECT_TRUE(video.Report().issues.empty()) << video.Report().BriefReport();
}

TEST(VideoSource, MjpegAviTimestampsAreKOverFps) {
  const std::string dir = MakeTempDir("video");
  ExpectFramesAtKOverFps(WriteVideo(dir + "/clip.avi", "MJPG"), "MJPG");
}

TEST(VideoSource, Mpeg4Mp4TimestampsAreKOverFps) {
  const std::string dir = MakeTempDir("video");
  ExpectFramesAtKOverFps(WriteVideo(dir + "/clip.mp4", "mp4v"), "mp4v");
}

TEST(VideoSource, OptionsSelectBeforeDecoding) {
  const std::string dir = MakeTempDir("video");
  FrameSourceOptions options;
  options.start_s = 0.3;
  options.end_s = 1.0;
  options.stride = 2;
  options.max_frames = 3;
  VideoSource video(WriteVideo(dir + "/clip.avi", "MJPG"), options);
  Frame frame;
  std::vector<int64_t> indices;
  while (video.Next(&frame)) {
    indices.push_back(frame.index);
    EXPECT_EQ(frame.t_v_ns, frame.index * 100000000);
  }
  EXPECT_EQ(indices, (std::vector<int64_t>{3, 5, 7}));
  EXPECT_FALSE(video.Next(&frame));  // stays at the end
}

// Times of all frames of `path`, and the source's report.
std::vector<TimestampNs> ReadTimes(const std::string& path, InputReport* report) {
  VideoSource video(path, FrameSourceOptions());
  std::vector<TimestampNs> times;
  Frame frame;
  while (video.Next(&frame)) times.push_back(frame.t_v_ns);
  *report = video.Report();
  return times;
}

// A raw H.264 stream has no container timestamps: OpenCV's CAP_PROP_POS_MSEC stays 0, so
// every frame after the first is timed as index / fps, reported once.
TEST(VideoSource, ZeroTimestampsFallBackToIndexOverFps) {
  const std::string dir = MakeTempDir("video");
  const std::string path = dir + "/raw.h264";
  {
    cv::VideoWriter writer(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('a', 'v', 'c', '1'),
                           kFps, cv::Size(64, 48));
    if (!writer.isOpened()) GTEST_SKIP() << "no H.264 encoder in this FFmpeg";
    for (int k = 0; k < 8; ++k) writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(20 * k, 0, 0)));
  }
  InputReport report;
  const std::vector<TimestampNs> times = ReadTimes(path, &report);
  ASSERT_EQ(times.size(), 8u);
  for (size_t k = 0; k < times.size(); ++k) EXPECT_EQ(times[k], static_cast<int64_t>(k) * 100000000);
  ASSERT_EQ(report.issues.size(), 1u);
  EXPECT_EQ(report.issues[0].ToString().rfind(path + ": frame 1: presentation timestamp 0", 0), 0u)
      << report.issues[0].ToString();
  EXPECT_EQ(report.records_skipped, 0);
}

// A raw MJPEG stream: OpenCV gives a garbage (negative) timestamp and fps (1.2e6), so frames
// are timed at an assumed 30 fps from frame 0 on.
TEST(VideoSource, GarbageTimestampsAndFpsFallBackTo30Fps) {
  const std::string dir = MakeTempDir("video");
  const std::string path = WriteVideo(dir + "/raw.mjpeg", "MJPG");
  InputReport report;
  const std::vector<TimestampNs> times = ReadTimes(path, &report);
  ASSERT_EQ(times.size(), static_cast<size_t>(kFrames));
  for (size_t k = 0; k < times.size(); ++k) {
    EXPECT_EQ(times[k], std::llround(static_cast<double>(k) * 1e9 / 30.0));
  }
  ASSERT_EQ(report.issues.size(), 1u);
  EXPECT_NE(report.issues[0].message.find("30.000000 fps, assumed"), std::string::npos)
      << report.issues[0].message;
  VideoSource video(path, FrameSourceOptions());
  EXPECT_EQ(video.Info().frame_count, -1);
  EXPECT_EQ(video.Info().nominal_fps, 0.0);
}

TEST(VideoSource, UnopenableFileNamesIt) {
  const std::string dir = MakeTempDir("video");
  const std::string bad = WriteFile(dir + "/broken.mp4", "not a video at all");
  try {
    VideoSource video(bad, FrameSourceOptions());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(bad + ": ", 0), 0u) << e.what();
  }
  EXPECT_THROW(VideoSource(dir + "/absent.mp4", FrameSourceOptions()), InputError);
}

}  // namespace
}  // namespace orthofuse
