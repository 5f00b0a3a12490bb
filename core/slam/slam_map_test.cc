#include "core/slam/slam_map.h"

#include <gtest/gtest.h>

#include <cstring>
#include <memory>

namespace orthofuse {
namespace {

// A keyframe whose keypoint k has the descriptor `rows[k]` (32 bytes of that value).
std::unique_ptr<SlamKeyframe> Keyframe(int64_t id, const std::vector<uchar>& rows) {
  auto kf = std::make_unique<SlamKeyframe>();
  kf->id = id;
  kf->cam_from_world.translation = Eigen::Vector3d(static_cast<double>(id), 0, 0);
  kf->features.width = 100;
  kf->features.height = 100;
  kf->features.level_scale = {1.0, 1.2};
  kf->features.descriptors = cv::Mat(static_cast<int>(rows.size()), 32, CV_8U);
  for (size_t k = 0; k < rows.size(); ++k) {
    kf->features.keypoints.emplace_back(cv::Point2f(10, 10), 31.f);
    std::memset(kf->features.descriptors.ptr<uchar>(static_cast<int>(k)), rows[k], 32);
  }
  kf->point_ids.assign(rows.size(), -1);
  return kf;
}

TEST(SlamMap, DescriptorFollowsTheObservationsOnly) {
  SlamMap map;
  // Keyframes 0-4 see the point with descriptors of 2, 0, 1, 3, 4 set bits per byte: the
  // least median distance is 0x03's (0x01 ties, later); keyframe 5 sees it with 0xff.
  const std::vector<uchar> values = {0x03, 0x00, 0x01, 0x07, 0x0f, 0xff};
  for (int64_t id = 0; id < 6; ++id) map.AddKeyframe(Keyframe(id, {values[id]}));
  auto mp = std::make_unique<MapPoint>();
  mp->id = 7;
  mp->p_in_world = Eigen::Vector3d(0, 0, 10);
  map.AddPoint(std::move(mp));
  ASSERT_NE(map.point(7), nullptr);
  EXPECT_EQ(map.point(8), nullptr);
  EXPECT_EQ(map.keyframe(6), nullptr);
  for (int64_t id = 0; id < 5; ++id) map.AddObservation(id, 0, 7);
  map.UpdatePointGeometry(7);
  const cv::Mat handed_out = map.point(7)->descriptor;  // a copy, as the tracker takes one
  EXPECT_EQ(handed_out.at<uchar>(0, 0), 0x03);
  // Geometry only (the point moved): the descriptor stays.
  map.point(7)->p_in_world = Eigen::Vector3d(1, 0, 10);
  map.UpdatePointGeometry(7);
  EXPECT_EQ(map.point(7)->descriptor.at<uchar>(0, 0), 0x03);
  EXPECT_NEAR(map.point(7)->view_direction.norm(), 1.0, 1e-12);
  // A changed observation set (0x00, 0x01, 0x07, 0x0f, 0xff): recomputed, 0x01 (0x07 ties,
  // later), and the copy handed out keeps its bytes.
  map.EraseObservation(0, 7);
  map.AddObservation(5, 0, 7);
  map.UpdatePointGeometry(7);
  EXPECT_EQ(map.point(7)->descriptor.at<uchar>(0, 0), 0x01);
  EXPECT_EQ(handed_out.at<uchar>(0, 0), 0x03);
  // Purged points leave the lookup.
  map.ErasePoint(7);
  map.PurgeBadPoints();
  EXPECT_EQ(map.point(7), nullptr);
}

}  // namespace
}  // namespace orthofuse
