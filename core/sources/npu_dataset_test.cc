#include "core/sources/npu_dataset.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>

#include "tests/testing.h"

namespace orthofuse {
namespace {

using ::orthofuse::testing::MakeTempDir;
using ::orthofuse::testing::WriteFile;

bool HasIssue(const InputReport& report, const std::string& where, const std::string& text) {
  for (const InputIssue& issue : report.issues) {
    if (issue.where.ToString() == where && issue.message.find(text) != std::string::npos) {
      return true;
    }
  }
  return false;
}

TEST(NpuDataset, ConfigLinesReportedByNumber) {
  const std::string dir = MakeTempDir("npu");
  const std::string cfg = WriteFile(dir + "/config.cfg",
                                    "# comment\n"
                                    "GPS.Origin=10.5 20.25 3\n"
                                    "Camera.Paraments=[640,480,500,501,320,240]\n"
                                    "Plane=1 2 3 0 0 0 2\n"           // far from unit: dropped
                                    "Bogus.Key=1\n"
                                    "no equals sign\n"
                                    "TrajectoryFile=$(Svar.ParsingPath)/poses.txt\n");
  InputReport report;
  const NpuConfig config = ReadNpuConfig(cfg, &report);
  EXPECT_EQ(config.width, 640);
  EXPECT_EQ(config.height, 480);
  EXPECT_EQ(config.fy, 501.0);
  EXPECT_EQ(config.origin_lat_deg, 20.25);
  EXPECT_FALSE(config.has_plane);
  EXPECT_EQ(config.trajectory_file, dir + "/poses.txt");
  EXPECT_TRUE(HasIssue(report, cfg + ":4", "quaternion norm 2.000000 is far from 1"));
  EXPECT_TRUE(HasIssue(report, cfg + ":5", "unknown key Bogus.Key"));
  EXPECT_TRUE(HasIssue(report, cfg + ":6", "expected Key=Value"));
  WriteFile(cfg, "GPS.Origin=10.5 20.25 3\nCamera.Paraments=[640,480]\n");
  try {
    ReadNpuConfig(cfg, &report);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), cfg + ": no valid Camera.Paraments=[w,h,fx,fy,cx,cy] line");
  }
}

TEST(NpuDataset, TrajectoryBadLinesSkipped) {
  const std::string dir = MakeTempDir("npu");
  const std::string path = WriteFile(dir + "/trajectory.txt",
                                     "10.0 1 2 3 0 0 0 1\n"
                                     "10.5 1 2 3 0 0 0\n"               // 7 numbers
                                     "11.0 1 2 3 0 0 0 1.001\n"         // normalised, reported
                                     "11.0 1 2 3 0 0 0 1\n"             // not increasing
                                     "12.0 1 2 x 0 0 0 1\n"             // bad number
                                     "13.0 1 2 3 0.5 0.5 0.5 0.1\n"     // far from unit
                                     "14.0 4 5 6 0.7071068 0 0 0.7071068\n");
  InputReport report;
  const std::vector<TimedPose> poses = ReadNpuTrajectory(path, &report);
  ASSERT_EQ(poses.size(), 3u);
  EXPECT_EQ(poses[1].t_ns, 11 * kNsPerSecond);
  EXPECT_NEAR(poses[1].world_from_cam.rotation.norm(), 1.0, 1e-12);
  EXPECT_EQ(poses[2].world_from_cam.translation, Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(report.records_skipped, 4);
  EXPECT_TRUE(HasIssue(report, path + ":2", "expected 8 numbers"));
  EXPECT_TRUE(HasIssue(report, path + ":3", "normalised"));
  EXPECT_TRUE(HasIssue(report, path + ":4", "not after the previous"));
  EXPECT_TRUE(HasIssue(report, path + ":5", "expected 8 numbers"));
  EXPECT_TRUE(HasIssue(report, path + ":6", "far from 1"));
}

TEST(NpuDataset, MissingImagesAreSkippedAndCounted) {
  const std::string dir = MakeTempDir("npu");
  WriteFile(dir + "/config.cfg", "GPS.Origin=1 2 3\nCamera.Paraments=[32,24,30,30,16,12]\n");
  WriteFile(dir + "/trajectory.txt", "5.0 0 0 0 0 0 0 1\n5.5 0 0 0 0 0 0 1\n6 0 0 0 0 0 0 1\n");
  std::filesystem::create_directories(dir + "/rgb");
  cv::imwrite(dir + "/rgb/5.000000.jpg", cv::Mat(24, 32, CV_8UC3, cv::Scalar(1, 2, 3)));
  cv::imwrite(dir + "/rgb/6.000000.jpg", cv::Mat(24, 32, CV_8UC3, cv::Scalar(1, 2, 3)));
  const auto source = OpenNpuDataset(dir, FrameSourceOptions());
  EXPECT_EQ(source->Info().frame_count, 2);
  Frame frame;
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.t_v_ns, 5 * kNsPerSecond);
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.t_v_ns, 6 * kNsPerSecond);
  EXPECT_EQ(frame.index, 1);
  EXPECT_FALSE(source->Next(&frame));
  EXPECT_EQ(source->Report().records_skipped, 1);
  EXPECT_TRUE(HasIssue(source->Report(), dir + "/trajectory.txt:2", "no image rgb/5.500000000"))
      << source->Report().BriefReport();
}

TEST(NpuDataset, Phantom3VillageConfigAndTrajectory) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::string dir = data + "/phantom3-village";
  InputReport report;
  const NpuConfig config = ReadNpuConfig(dir + "/config.cfg", &report);
  EXPECT_TRUE(report.issues.empty()) << report.BriefReport();
  EXPECT_EQ(config.width, 960);
  EXPECT_EQ(config.height, 540);
  EXPECT_EQ(config.fx, 610.0);
  EXPECT_EQ(config.fy, 610.0);
  EXPECT_EQ(config.cx, 480.0);
  EXPECT_EQ(config.cy, 270.0);
  EXPECT_EQ(config.camera_type, "PinHole");
  EXPECT_EQ(config.origin_lon_deg, 112.780393);
  EXPECT_EQ(config.origin_lat_deg, 27.082665);
  EXPECT_EQ(config.origin_alt_m, 0.0);
  ASSERT_TRUE(config.has_plane);
  EXPECT_EQ(config.plane.translation, Eigen::Vector3d(-17.449168, -13.788961, -25.491535));
  const Eigen::Quaterniond q = config.plane.rotation;
  EXPECT_NEAR(q.x(), -0.003595, 1e-6);
  EXPECT_NEAR(q.y(), 0.012647, 1e-6);
  EXPECT_NEAR(q.z(), -0.000045, 1e-6);
  EXPECT_NEAR(q.w(), 0.999914, 1e-6);
  EXPECT_EQ(config.trajectory_file, dir + "/trajectory.txt");

  InputReport trajectory_report;
  const std::vector<TimedPose> poses = ReadNpuTrajectory(config.trajectory_file, &trajectory_report);
  ASSERT_EQ(poses.size(), 406u);
  EXPECT_TRUE(trajectory_report.issues.empty()) << trajectory_report.BriefReport();
  // First line: 1455008966.000000 -2.640657 280.747978 165.994209 0.996423 -0.082690
  // -0.012433 0.012170 (norm 1 - 3e-7: normalised, coefficients within 1e-6).
  EXPECT_EQ(poses[0].t_ns, 1455008966 * kNsPerSecond);
  EXPECT_EQ(poses[0].world_from_cam.translation,
            Eigen::Vector3d(-2.640657, 280.747978, 165.994209));
  const Eigen::Quaterniond r = poses[0].world_from_cam.rotation;
  EXPECT_NEAR(r.x(), 0.996423, 1e-6);
  EXPECT_NEAR(r.y(), -0.082690, 1e-6);
  EXPECT_NEAR(r.z(), -0.012433, 1e-6);
  EXPECT_NEAR(r.w(), 0.012170, 1e-6);
  EXPECT_NEAR(r.norm(), 1.0, 1e-12);
  EXPECT_EQ(poses.back().t_ns, 1455009631 * kNsPerSecond + 680000000);
}

TEST(NpuDataset, Phantom3VillageFrames) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::string dir = data + "/phantom3-village";
  const auto source = OpenNpuDataset(dir, FrameSourceOptions());
  const FrameSourceInfo& info = source->Info();
  EXPECT_STREQ(ToString(info.kind), "npu-dataset");
  EXPECT_EQ(info.frame_count, 406);
  EXPECT_EQ(info.width_px, 960);
  EXPECT_EQ(info.height_px, 540);
  EXPECT_EQ(info.first_t_v_ns, 1455008966 * kNsPerSecond);
  EXPECT_EQ(info.last_t_v_ns, 1455009631 * kNsPerSecond + 680000000);  // trajectory's last
  const TimestampNs expected[3] = {1455008966000000000, 1455008967200000000,
                                   1455008967600000000};
  Frame frame;
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(source->Next(&frame));
    EXPECT_EQ(frame.index, k);
    EXPECT_EQ(frame.t_v_ns, expected[k]);
    EXPECT_EQ(frame.name, dir + "/rgb/" + FormatSeconds(expected[k]).substr(0, 17) + ".jpg");
    EXPECT_EQ(frame.image.cols, 960);
    EXPECT_EQ(frame.image.rows, 540);
    EXPECT_EQ(frame.image.type(), CV_8UC3);
  }
  EXPECT_TRUE(source->Report().issues.empty()) << source->Report().BriefReport();
}

}  // namespace
}  // namespace orthofuse
