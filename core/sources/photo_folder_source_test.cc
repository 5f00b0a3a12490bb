#include "core/sources/photo_folder_source.h"

#include <exiv2/exiv2.hpp>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>

#include "tests/testing.h"

namespace orthofuse {
namespace {

using ::orthofuse::testing::MakeTempDir;
using ::orthofuse::testing::WriteFile;

// A 40x30 JPEG with the given EXIF DateTimeOriginal / SubSecTimeOriginal (none if empty).
void WritePhoto(const std::string& path, const std::string& date_time, const std::string& sub_sec) {
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(30, 40, CV_8UC3, cv::Scalar(90, 120, 150))));
  if (date_time.empty()) return;
  Exiv2::Image::AutoPtr image = Exiv2::ImageFactory::open(path);
  image->readMetadata();
  image->exifData()["Exif.Photo.DateTimeOriginal"] = date_time;
  if (!sub_sec.empty()) image->exifData()["Exif.Photo.SubSecTimeOriginal"] = sub_sec;
  image->writeMetadata();
}

TEST(PhotoFolderSource, ParsesExifDateTimeAsCivilTime) {
  TimestampNs t = 0;
  ASSERT_TRUE(ParseExifDateTime("2016:06:23 16:31:59", "", &t));
  EXPECT_EQ(t, 1466699519 * kNsPerSecond);
  ASSERT_TRUE(ParseExifDateTime("2016:06:23 16:31:59", "042", &t));
  EXPECT_EQ(t, 1466699519 * kNsPerSecond + 42000000);
  ASSERT_TRUE(ParseExifDateTime("2016-06-23 16:31:59 ", "5", &t));
  EXPECT_EQ(t, 1466699519 * kNsPerSecond + 500000000);
  EXPECT_FALSE(ParseExifDateTime("    :  :     :  :  ", "", &t));
  EXPECT_FALSE(ParseExifDateTime("2016:13:23 16:31:59", "", &t));
  EXPECT_FALSE(ParseExifDateTime("2016:06:23", "", &t));
}

TEST(PhotoFolderSource, SortsByExifTimeAndSkipsPhotosWithout) {
  const std::string dir = MakeTempDir("photos");
  WritePhoto(dir + "/a.jpg", "2020:01:01 10:00:02", "");
  WritePhoto(dir + "/b.JPEG", "2020:01:01 10:00:01", "250");
  WritePhoto(dir + "/c.JPG", "", "");  // no EXIF time
  WritePhoto(dir + "/d.jpg", "2020:01:01 10:00:01", "");
  WriteFile(dir + "/notes.txt", "not a photo");
  const auto source = OpenPhotoFolder(dir, FrameSourceOptions());
  EXPECT_EQ(source->Info().kind, FrameSourceKind::kPhotoFolder);
  EXPECT_EQ(source->Info().frame_count, 3);
  EXPECT_EQ(source->Info().width_px, 40);
  EXPECT_EQ(source->Info().height_px, 30);
  const TimestampNs t0 = UtcToUnixNs(2020, 1, 1, 10, 0, 1.0);
  EXPECT_EQ(source->Info().first_t_v_ns, t0);
  EXPECT_EQ(source->Info().last_t_v_ns, t0 + kNsPerSecond);
  Frame frame;
  std::vector<std::string> names;
  std::vector<TimestampNs> times;
  while (source->Next(&frame)) {
    names.push_back(std::filesystem::path(frame.name).filename().string());
    times.push_back(frame.t_v_ns);
  }
  EXPECT_EQ(names, (std::vector<std::string>{"d.jpg", "b.JPEG", "a.jpg"}));
  EXPECT_EQ(times, (std::vector<TimestampNs>{t0, t0 + 250000000, t0 + kNsPerSecond}));
  const InputReport& report = source->Report();
  EXPECT_EQ(report.records_skipped, 1);
  ASSERT_EQ(report.issues.size(), 1u);
  EXPECT_EQ(report.issues[0].ToString(),
            dir + "/c.JPG: no valid EXIF DateTimeOriginal, photo skipped");
}

TEST(PhotoFolderSource, NoUsablePhotoThrowsNamingTheFolder) {
  const std::string dir = MakeTempDir("photos");
  WritePhoto(dir + "/x.jpg", "", "");
  try {
    OpenPhotoFolder(dir, FrameSourceOptions());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(dir + ": no JPEG photo", 0), 0u) << e.what();
  }
}

TEST(PhotoFolderSource, BrightonBeachInExifOrder) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::string folder = data + "/brighton-beach/images";
  const auto source = OpenPhotoFolder(folder, FrameSourceOptions());
  const FrameSourceInfo& info = source->Info();
  EXPECT_EQ(info.frame_count, 18);
  EXPECT_EQ(info.width_px, 2000);
  EXPECT_EQ(info.height_px, 1125);
  // DJI_0018.JPG: DateTimeOriginal "2016:06:23 16:31:59", no SubSecTimeOriginal (read with
  // exiv2); DJI_0035.JPG: "2016:06:23 16:34:03".
  EXPECT_EQ(info.first_t_v_ns, 1466699519 * kNsPerSecond);
  EXPECT_EQ(info.last_t_v_ns, (1466699519 + 124) * kNsPerSecond);
  Frame frame;
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.name, folder + "/DJI_0018.JPG");
  EXPECT_EQ(frame.t_v_ns, 1466699519 * kNsPerSecond);
  EXPECT_EQ(frame.image.cols, 2000);
  EXPECT_EQ(frame.image.rows, 1125);
  TimestampNs previous = frame.t_v_ns;
  int count = 1;
  while (source->Next(&frame)) {
    EXPECT_GT(frame.t_v_ns, previous) << frame.name;
    previous = frame.t_v_ns;
    ++count;
  }
  EXPECT_EQ(count, 18);
  EXPECT_EQ(frame.name, folder + "/DJI_0035.JPG");
  EXPECT_EQ(source->Report().records_skipped, 0) << source->Report().BriefReport();
}

}  // namespace
}  // namespace orthofuse
