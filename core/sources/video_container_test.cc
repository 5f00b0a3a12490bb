#include "core/sources/video_container.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <vector>

#include "core/sources/video_source.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

using ::orthofuse::testing::MakeTempDir;
using ::orthofuse::testing::WriteFile;

// The videos are made by the ffmpeg program (scripts/install-deps.sh installs it), each a
// few KiB: 64x48 MPEG-4 Part 2, which every FFmpeg build can encode.
bool HaveFfmpeg() { return std::system("command -v ffmpeg >/dev/null 2>&1") == 0; }

#define REQUIRE_FFMPEG() \
  if (!HaveFfmpeg()) GTEST_SKIP() << "the ffmpeg program is absent (scripts/install-deps.sh installs it)"

void Ffmpeg(const std::string& args) {
  const std::string cmd = "ffmpeg -nostdin -hide_banner -v error -y " + args;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

std::vector<TimestampNs> DecodeTimes(const std::string& path, InputReport* report,
                                     std::vector<cv::Mat>* images = nullptr) {
  VideoSource video(path, FrameSourceOptions());
  std::vector<TimestampNs> times;
  Frame frame;
  while (video.Next(&frame)) {
    times.push_back(frame.t_v_ns);
    if (images) images->push_back(frame.image);
  }
  *report = video.Report();
  return times;
}

std::string Issues(const InputReport& r) {
  std::string s;
  for (const InputIssue& i : r.issues) s += i.ToString() + "\n";
  return s;
}

TEST(VideoContainer, CreationTimeStartRateAndCount) {
  REQUIRE_FFMPEG();
  const std::string dir = MakeTempDir("container");
  const std::string path = dir + "/clip.mp4";
  Ffmpeg("-f lavfi -i testsrc=s=64x48:r=10:d=2 -c:v mpeg4 -metadata "
         "creation_time=2021-07-04T09:15:30Z " + path);
  const VideoContainerInfo c = ProbeVideoContainer(path);
  EXPECT_EQ(c.codec, "mpeg4");
  EXPECT_EQ(c.width_px, 64);
  EXPECT_EQ(c.height_px, 48);
  EXPECT_EQ(c.creation_time_text, "2021-07-04T09:15:30.000000Z");  // MP4 keeps whole seconds
  ASSERT_TRUE(c.creation_time_ns.has_value());
  EXPECT_EQ(*c.creation_time_ns, UtcToUnixNs(2021, 7, 4, 9, 15, 30.0));
  EXPECT_EQ(c.UtcAtVideoStart(), c.creation_time_ns);
  EXPECT_DOUBLE_EQ(c.start_time_s, 0.0);
  EXPECT_NEAR(c.duration_s, 2.0, 1e-9);
  EXPECT_DOUBLE_EQ(c.avg_fps, 10.0);
  EXPECT_DOUBLE_EQ(c.r_fps, 10.0);
  EXPECT_EQ(c.frame_count, 20);
  EXPECT_EQ(c.rotation_deg, 0);
  EXPECT_FALSE(c.interlaced());
  EXPECT_EQ(c.subtitle_streams, 0);
  EXPECT_NE(c.BriefReport().find("created 2021-07-04T09:15:30.000000Z"), std::string::npos)
      << c.BriefReport();

  const VideoFrameTimes t = ReadVideoFrameTimes(path);
  ASSERT_EQ(t.t_v_ns.size(), 20u);
  for (size_t k = 0; k < 20; ++k) EXPECT_EQ(t.t_v_ns[k], static_cast<int64_t>(k) * 100000000);
  EXPECT_FALSE(t.variable_rate);
  EXPECT_EQ(t.backward_steps, 0);
  EXPECT_TRUE(t.Notes().empty());
  InputReport report;
  EXPECT_EQ(DecodeTimes(path, &report), t.t_v_ns);  // what OpenCV decodes is the packet clock
  EXPECT_TRUE(report.issues.empty()) << Issues(report);
}

TEST(VideoContainer, NoCreationTimeAndErrors) {
  REQUIRE_FFMPEG();
  const std::string dir = MakeTempDir("container");
  const std::string path = dir + "/clip.mkv";
  Ffmpeg("-f lavfi -i testsrc=s=64x48:r=10:d=1 -c:v mpeg4 -fflags +bitexact " + path);
  const VideoContainerInfo c = ProbeVideoContainer(path);
  EXPECT_FALSE(c.creation_time_ns.has_value());
  EXPECT_NE(c.BriefReport().find("no creation_time"), std::string::npos);

  const std::string audio = dir + "/tone.m4a";
  Ffmpeg("-f lavfi -i sine=d=0.5 -c:a aac " + audio);
  try {
    ProbeVideoContainer(audio);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), audio + ": the container has no video stream");
  }
  const std::string junk = WriteFile(dir + "/junk.mp4", "not a video");
  try {
    ReadVideoFrameTimes(junk);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(junk + ": cannot open as a video container: ", 0), 0u)
        << e.what();
  }
}

// PTS 0, 100, ..., 900 ms, then 50 ms steps: 1000, 1050, ..., 1450 ms.
TEST(VideoContainer, VariableFrameRateKeepsEachFramesTime) {
  REQUIRE_FFMPEG();
  const std::string dir = MakeTempDir("container");
  const std::string path = dir + "/vfr.mp4";
  Ffmpeg("-f lavfi -i testsrc=s=64x48:r=10:d=2 -vf \"settb=1/1000,setpts='if(lt(N\\,10)\\,N*100\\,"
         "1000+(N-10)*50)'\" -fps_mode passthrough -enc_time_base 1/1000 -c:v mpeg4 " + path);
  std::vector<TimestampNs> expected;
  for (int k = 0; k < 20; ++k) expected.push_back(int64_t{1000000} * (k < 10 ? 100 * k : 1000 + 50 * (k - 10)));
  const VideoFrameTimes t = ReadVideoFrameTimes(path);
  EXPECT_EQ(t.t_v_ns, expected);
  EXPECT_TRUE(t.variable_rate);
  EXPECT_NEAR(t.min_interval_s, 0.05, 1e-9);
  EXPECT_NEAR(t.max_interval_s, 0.1, 1e-9);
  ASSERT_EQ(t.Notes().size(), 1u);
  // 10 steps of 100 ms (0 .. 1000), 9 of 50 ms: the upper median is 100 ms.
  EXPECT_EQ(t.Notes()[0], "variable frame rate: frame intervals 50.000 ms .. 100.000 ms (median "
                          "100.000 ms); frames are timed by their own PTS");
  InputReport report;
  EXPECT_EQ(DecodeTimes(path, &report), expected);
  ASSERT_EQ(report.issues.size(), 1u) << Issues(report);
  EXPECT_EQ(report.issues[0].message.rfind("variable frame rate: mean 12.903 fps, base rate 20.000 fps", 0), 0u)
      << report.issues[0].message;
}

// H.264 with B-frames: packets come in decode order, presentation order differs; both the
// packet scan and the decoder give every frame at k / fps from the first frame.
TEST(VideoContainer, BFramesAreReorderedIntoPresentationOrder) {
  REQUIRE_FFMPEG();
  if (std::system("ffmpeg -hide_banner -encoders 2>/dev/null | grep -q libx264") != 0) {
    GTEST_SKIP() << "this FFmpeg has no libx264 encoder";
  }
  const std::string dir = MakeTempDir("container");
  for (const std::string name : {"/b.mp4", "/b.ts"}) {
    const std::string path = dir + name;
    Ffmpeg("-f lavfi -i testsrc=s=64x48:r=10:d=3 -c:v libx264 -bf 3 -g 12 -pix_fmt yuv420p " + path);
    const VideoFrameTimes t = ReadVideoFrameTimes(path);
    ASSERT_EQ(t.t_v_ns.size(), 30u) << path;
    for (size_t k = 0; k < 30; ++k) EXPECT_EQ(t.t_v_ns[k], static_cast<int64_t>(k) * 100000000) << path << " " << k;
    EXPECT_EQ(t.backward_steps, 0) << path;
    EXPECT_FALSE(t.variable_rate) << path;
    // OpenCV 4.6 gives PTS 0 for the frames it drains from the decoder at the end (the
    // B-frame delay: here the last 2): the "last frame with PTS 0" of recorded videos. They
    // are timed 1 / fps apart, which is their true time, and reported once.
    InputReport report;
    EXPECT_EQ(DecodeTimes(path, &report), t.t_v_ns) << path;
    ASSERT_EQ(report.issues.size(), 1u) << Issues(report);
    EXPECT_EQ(report.issues[0].message.rfind("frame 28: presentation timestamp 0.000000 ms is not valid or not "
                                             "after the previous frame's; 2 such frame(s) so far", 0), 0u)
        << report.issues[0].message;
  }
}

// Two recordings concatenated as MPEG-TS (as `cat` joins them): the PTS restart at frame 10.
TEST(VideoContainer, PtsRestartIsRebasedAndReportedOnce) {
  REQUIRE_FFMPEG();
  const std::string dir = MakeTempDir("container");
  Ffmpeg("-f lavfi -i testsrc=s=64x48:r=10:d=1 -c:v mpeg4 " + dir + "/a.ts");
  Ffmpeg("-f lavfi -i testsrc=s=64x48:r=10:d=1 -c:v mpeg4 " + dir + "/b.ts");
  const std::string path = dir + "/joined.ts";
  ASSERT_EQ(std::system(("cat " + dir + "/a.ts " + dir + "/b.ts > " + path).c_str()), 0);
  const VideoFrameTimes t = ReadVideoFrameTimes(path);
  ASSERT_EQ(t.t_v_ns.size(), 20u);
  EXPECT_EQ(t.backward_steps, 1);
  EXPECT_EQ(t.first_backward, 10);
  EXPECT_EQ(t.t_v_ns[10], 0);
  InputReport report;
  const std::vector<TimestampNs> times = DecodeTimes(path, &report);
  ASSERT_EQ(times.size(), 20u);
  for (size_t k = 0; k < 20; ++k) EXPECT_EQ(times[k], static_cast<int64_t>(k) * 100000000) << k;
  ASSERT_EQ(report.issues.size(), 1u) << Issues(report);
  EXPECT_EQ(report.issues[0].ToString(),
            path + ": frame 10: presentation timestamp 0.000000 ms is not valid or not after the "
                   "previous frame's; 1 such frame(s) so far (1 going back, repeated or "
                   "restarted), each timed 1 / fps (10.000000 fps) after the last well-timed "
                   "frame, later frames keeping their own steps");
}

// A white 8x8 block in the top-left corner; the container asks players to turn the picture.
TEST(VideoContainer, RotationMetadataTurnsTheFrames) {
  REQUIRE_FFMPEG();
  const std::string dir = MakeTempDir("container");
  Ffmpeg("-f lavfi -i \"color=c=black:s=64x48:r=10:d=1,drawbox=x=0:y=0:w=8:h=8:c=white:t=fill\" "
         "-c:v mpeg4 -q:v 2 " + dir + "/mark.mp4");
  const std::string path = dir + "/turned.mp4";
  Ffmpeg("-i " + dir + "/mark.mp4 -c copy -metadata:s:v:0 rotate=90 " + path);
  const VideoContainerInfo c = ProbeVideoContainer(path);
  // FFmpeg 5.1 stores that tag as a display matrix of 90 degrees counter-clockwise, which
  // its players and `ffmpeg -i` apply: the corner ends at the bottom left (OpenCV 4.6 alone
  // would turn it the other way, to the top right).
  EXPECT_EQ(c.rotation_deg, 270);
  EXPECT_EQ(c.width_px, 64);
  VideoSource video(path, FrameSourceOptions());
  EXPECT_EQ(video.Info().width_px, 48);
  EXPECT_EQ(video.Info().height_px, 64);
  Frame frame;
  ASSERT_TRUE(video.Next(&frame));
  ASSERT_EQ(frame.image.cols, 48);
  ASSERT_EQ(frame.image.rows, 64);
  EXPECT_GT(frame.image.at<cv::Vec3b>(60, 3)[1], 200);  // bottom left: the block
  EXPECT_LT(frame.image.at<cv::Vec3b>(3, 3)[1], 50);
  ASSERT_EQ(video.Report().issues.size(), 1u) << Issues(video.Report());
  EXPECT_EQ(video.Report().issues[0].message,
            "rotation metadata 270 degrees: frames are decoded turned to display orientation "
            "(48x64); camera.yaml must describe frames of that size");
}

// Even rows black, odd rows white, coded as interlaced MPEG-2 (top field first): the
// deinterlaced frames keep the top (even, black) field.
TEST(VideoContainer, InterlacedSourceIsDeinterlaced) {
  REQUIRE_FFMPEG();
  const std::string dir = MakeTempDir("container");
  const std::string path = dir + "/interlaced.mkv";
  Ffmpeg("-f lavfi -i \"color=c=black:s=64x48:r=25:d=0.4,format=gray,geq=lum='if(mod(Y\\,2)\\,235\\,16)'\" "
         "-c:v mpeg2video -q:v 1 -flags +ilme+ildct -top 1 -pix_fmt yuv420p " + path);
  const VideoContainerInfo c = ProbeVideoContainer(path);
  EXPECT_EQ(c.field_order, "tt");
  EXPECT_TRUE(c.interlaced());
  InputReport report;
  std::vector<cv::Mat> images;
  DecodeTimes(path, &report, &images);
  ASSERT_EQ(images.size(), 10u);
  for (const cv::Mat& im : images) {
    cv::Mat gray;
    cv::extractChannel(im, gray, 1);
    EXPECT_LT(cv::mean(gray.row(21))[0], 40.0);  // an odd row, interpolated from the top field
    EXPECT_LT(cv::mean(gray.row(20))[0], 40.0);
  }
  ASSERT_EQ(report.issues.size(), 1u) << Issues(report);
  EXPECT_EQ(report.issues[0].message,
            "interlaced source (top field first): each frame keeps that field and interpolates "
            "the other field's rows");
}

TEST(FrameClock, GlitchLastZeroNanAndRepeats) {
  FrameClock clock(10.0);
  const double kNan = std::nan("");
  // 0, 100, 200, [50: a lone glitch], 400, 500, [NaN], 700, [700 again], 800, [0: last]
  const std::vector<double> pts = {0, 100, 200, 50, 400, 500, kNan, 700, 700, 900, 0};
  const std::vector<int64_t> want_ms = {0, 100, 200, 300, 400, 500, 600, 700, 800, 900, 1000};
  for (size_t k = 0; k < pts.size(); ++k) {
    EXPECT_EQ(clock.Stamp(static_cast<int64_t>(k), pts[k]), want_ms[k] * 1000000) << "frame " << k;
  }
  EXPECT_EQ(clock.bad_frames(), 4);
  EXPECT_EQ(clock.rebases(), 3);
  EXPECT_EQ(clock.first_bad_index(), 3);
  EXPECT_DOUBLE_EQ(clock.first_bad_pts_ms(), 50.0);
  EXPECT_EQ(clock.irregular_steps(), 0);
}

TEST(FrameClock, RestartKeepsLaterSteps) {
  FrameClock clock(0.0);  // no rate known: 30 fps assumed
  EXPECT_TRUE(clock.fps_assumed());
  EXPECT_EQ(clock.Stamp(0, 5000), 5000000000);
  EXPECT_EQ(clock.Stamp(1, 5040), 5040000000);
  EXPECT_EQ(clock.Stamp(2, 0), 5040000000 + 33333333);  // restart: 1 / 30 s later
  EXPECT_EQ(clock.Stamp(3, 40), 5040000000 + 33333333 + 40000000);
  EXPECT_EQ(clock.rebases(), 1);
}

TEST(ParseIsoDateTime, FormsAndOffsets) {
  TimestampNs t = 0;
  ASSERT_TRUE(ParseIsoDateTime("2020-04-02T15:19:58.250000Z", &t));
  EXPECT_EQ(t, UtcToUnixNs(2020, 4, 2, 15, 19, 58.0) + 250000000);
  ASSERT_TRUE(ParseIsoDateTime("2021-12-31 23:59:59", &t));
  EXPECT_EQ(t, UtcToUnixNs(2021, 12, 31, 23, 59, 59.0));
  ASSERT_TRUE(ParseIsoDateTime("2021-12-31T23:59:59+02:00", &t));
  EXPECT_EQ(t, UtcToUnixNs(2021, 12, 31, 21, 59, 59.0));
  ASSERT_TRUE(ParseIsoDateTime("2021-12-31T20:59:59-0300", &t));
  EXPECT_EQ(t, UtcToUnixNs(2021, 12, 31, 23, 59, 59.0));
  EXPECT_FALSE(ParseIsoDateTime("2020-13-02T15:19:58Z", &t));
  EXPECT_FALSE(ParseIsoDateTime("2020-04-02T15:19:58.Z", &t));
  EXPECT_FALSE(ParseIsoDateTime("2020-04-02T15:19:58 junk", &t));
  EXPECT_FALSE(ParseIsoDateTime("yesterday", &t));
  EXPECT_FALSE(ParseIsoDateTime("", &t));
}

}  // namespace
}  // namespace orthofuse
