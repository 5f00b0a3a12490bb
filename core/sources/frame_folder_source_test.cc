#include "core/sources/frame_folder_source.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <fstream>

#include "tests/testing.h"

namespace orthofuse {
namespace {

using ::orthofuse::testing::MakeTempDir;
using ::orthofuse::testing::WriteFile;

// Writes a 32x24 JPEG whose blue channel is `value`.
void WriteJpeg(const std::string& path, int value, int width = 32, int height = 24) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(height, width, CV_8UC3, cv::Scalar(value, 0, 0))));
}

bool HasIssue(const InputReport& report, const std::string& where, const std::string& text) {
  for (const InputIssue& issue : report.issues) {
    if (issue.where.ToString() == where && issue.message.find(text) != std::string::npos) {
      return true;
    }
  }
  return false;
}

TEST(FrameFolderSource, GoodAndBadLines) {
  const std::string dir = MakeTempDir("frames");
  for (int i = 0; i < 4; ++i) WriteJpeg(dir + "/frames/" + std::to_string(i) + ".jpg", 50 * i);
  const std::string csv = WriteFile(dir + "/frames.csv",
                                    "file,time\n"                // 1
                                    "frames/0.jpg,0.0\n"         // 2 good
                                    "frames/1.jpg\n"             // 3 missing column
                                    "frames/1.jpg,0.1x\n"        // 4 bad number
                                    "frames/1.jpg,0.1\n"         // 5 good
                                    "frames/2.jpg,0.1\n"         // 6 not increasing
                                    "frames/nope.jpg,0.2\n"      // 7 missing file
                                    "\n"                         // 8 blank: ignored
                                    "frames/3.jpg,0.300000001\n");  // 9 good
  InputReport report;
  const std::vector<ImageEntry> entries = ReadFramesCsv(csv, &report);
  ASSERT_EQ(entries.size(), 3u);
  EXPECT_EQ(entries[0].t_v_ns, 0);
  EXPECT_EQ(entries[1].t_v_ns, 100000000);
  EXPECT_EQ(entries[2].t_v_ns, 300000001);  // exact, not through double
  EXPECT_EQ(entries[2].where.line, 9);
  EXPECT_EQ(report.records_skipped, 4);
  EXPECT_TRUE(HasIssue(report, csv + ":3", "expected the columns")) << report.BriefReport();
  EXPECT_TRUE(HasIssue(report, csv + ":4", "bad time \"0.1x\""));
  EXPECT_TRUE(HasIssue(report, csv + ":6", "not after the previous"));
  EXPECT_TRUE(HasIssue(report, csv + ":7", "no such image file"));
}

TEST(FrameFolderSource, YieldsFramesInOrder) {
  const std::string dir = MakeTempDir("frames");
  std::string csv = "time,file\n";  // columns in any order
  for (int i = 0; i < 5; ++i) {
    WriteJpeg(dir + "/f" + std::to_string(i) + ".jpg", 40 * i);
    csv += std::to_string(i) + ".5,f" + std::to_string(i) + ".jpg\n";
  }
  WriteFile(dir + "/frames.csv", csv);
  FrameSourceOptions options;
  options.stride = 2;
  const auto source = OpenFrameFolder(dir, options);
  EXPECT_STREQ(ToString(source->Info().kind), "frame-folder");
  EXPECT_EQ(source->Info().frame_count, 5);
  EXPECT_EQ(source->Info().width_px, 32);
  EXPECT_EQ(source->Info().height_px, 24);
  EXPECT_EQ(source->Info().first_t_v_ns, 500000000);
  EXPECT_EQ(source->Info().last_t_v_ns, 4500000000);
  EXPECT_DOUBLE_EQ(source->Info().nominal_fps, 1.0);
  Frame frame;
  std::vector<int64_t> indices;
  while (source->Next(&frame)) {
    indices.push_back(frame.index);
    EXPECT_EQ(frame.t_v_ns, frame.index * kNsPerSecond + 500000000);
    EXPECT_EQ(frame.image.type(), CV_8UC3);
    EXPECT_NEAR(frame.image.at<cv::Vec3b>(5, 5)[0], 40 * frame.index, 3);
  }
  EXPECT_EQ(indices, (std::vector<int64_t>{0, 2, 4}));
  EXPECT_EQ(source->Report().records_used, 3);
  EXPECT_EQ(source->Report().records_skipped, 0);
}

TEST(FrameFolderSource, CorruptedJpegIsSkippedAndReported) {
  const std::string dir = MakeTempDir("frames");
  WriteJpeg(dir + "/a.jpg", 10);
  WriteFile(dir + "/b.jpg", std::string("\xff\xd8\xff\xe0 this is not a JPEG", 24));
  WriteJpeg(dir + "/c.jpg", 30, 64, 48);  // a different size: skipped as well
  WriteJpeg(dir + "/d.jpg", 40);
  const std::string csv =
      WriteFile(dir + "/frames.csv", "file,time\na.jpg,1\nb.jpg,2\nc.jpg,3\nd.jpg,4\n");
  const auto source = OpenFrameFolder(csv, FrameSourceOptions());
  Frame frame;
  std::vector<std::string> names;
  while (source->Next(&frame)) names.push_back(frame.name);
  EXPECT_EQ(names, (std::vector<std::string>{dir + "/a.jpg", dir + "/d.jpg"}));
  const InputReport& report = source->Report();
  EXPECT_EQ(report.records_used, 2);
  EXPECT_EQ(report.records_skipped, 2);
  EXPECT_TRUE(HasIssue(report, csv + ":3", "cannot decode image " + dir + "/b.jpg"))
      << report.BriefReport();
  EXPECT_TRUE(HasIssue(report, csv + ":4", "is 64x48, the source's frames are 32x24"));
}

TEST(FrameFolderSource, UnusableCsvThrowsNamingTheFile) {
  const std::string dir = MakeTempDir("frames");
  const std::string csv = WriteFile(dir + "/frames.csv", "file,time\nmissing.jpg,1\n");
  try {
    OpenFrameFolder(csv, FrameSourceOptions());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(csv + ": no usable frame line (1 skipped; first: " +
                                              csv + ":2: no such image file",
                                          0),
              0u)
        << e.what();
  }
  WriteFile(csv, "name,t\na.jpg,1\n");
  try {
    OpenFrameFolder(csv, FrameSourceOptions());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(csv + ":1: header must name the columns", 0), 0u)
        << e.what();
  }
}

}  // namespace
}  // namespace orthofuse
