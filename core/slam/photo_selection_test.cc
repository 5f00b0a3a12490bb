#include "core/slam/photo_selection.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>

namespace orthofuse {
namespace {

// An aligned photo `height` m above ground z = 10, looking `tilt_deg` from straight down,
// with the points it sees on the ground.
void AddPhoto(PhotoAlignment* a, std::vector<PhotoPrior>* priors, double height, double tilt_deg, double sharpness,
              double mean, bool aligned = true) {
  const int64_t id = static_cast<int64_t>(a->photos.size());
  const Eigen::Vector3d c(5.0 * id, 0, 10 + height);
  Eigen::Matrix3d down;
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // x east, y south, z down
  AlignedPhoto p;
  p.id = id;
  p.aligned = aligned;
  p.world_from_cam = Rigid3d(Eigen::Quaterniond(down) * Eigen::AngleAxisd(tilt_deg * M_PI / 180, Eigen::Vector3d::UnitX()), c);
  p.sharpness = sharpness;
  p.mean_intensity = mean;
  p.observations = aligned ? 500 : 3;
  a->photos.push_back(p);
  a->points.emplace_back();
  if (aligned) {
    for (int k = 0; k < 20; ++k) a->points.back().push_back(Eigen::Vector3d(c.x() + k, k % 5, 10.0 + 0.1 * (k % 3)));
  }
  PhotoPrior prior;
  prior.id = id;
  prior.name = "IMG_" + std::to_string(id) + ".jpg";
  prior.position = c;
  priors->push_back(prior);
}

TEST(PhotoSelection, EachKindOfBadPhotoIsNamedAndCounted) {
  PhotoAlignment a;
  std::vector<PhotoPrior> priors;
  for (int i = 0; i < 8; ++i) AddPhoto(&a, &priors, 120, 3, 400, 120);  // 0-7: good
  AddPhoto(&a, &priors, 30, 2, 400, 120);    // 8: climbing out
  AddPhoto(&a, &priors, 118, 2, 40, 120);    // 9: blurred
  AddPhoto(&a, &priors, 121, 1, 400, 250);   // 10: over-exposed
  AddPhoto(&a, &priors, 119, 35, 400, 120);  // 11: banking
  AddPhoto(&a, &priors, 120, 0, 400, 120, false);  // 12: not tied, no attitude prior
  AddPhoto(&a, &priors, 120, 3, 400, 120);         // 13: photo 0 again, 1 m off
  a.photos[13].world_from_cam = a.photos[0].world_from_cam;
  a.photos[13].world_from_cam.translation.x() += 1.0;
  a.points[13] = a.points[0];
  const PhotoSelection sel = SelectPhotos(a, priors, PhotoSelectionOptions());
  SCOPED_TRACE(sel.BriefReport());
  EXPECT_NEAR(sel.survey_height_m, 120, 2);
  EXPECT_NEAR(sel.ground_z_m, 10, 0.2);
  EXPECT_EQ(sel.blended, 8);
  const char* expected[] = {"low", "blurred", "exposure", "oblique", "not aligned", "duplicate"};
  for (int i = 0; i < 6; ++i) {
    const PhotoChoice& c = sel.choices[8 + i];
    EXPECT_FALSE(c.blend);
    EXPECT_EQ(c.reason_key, expected[i]) << c.reason;
    EXPECT_EQ(sel.left_out.at(expected[i]), 1);
    EXPECT_EQ(c.name, priors[8 + i].name);
  }
  EXPECT_NEAR(sel.choices[11].off_nadir_deg, 35, 0.01);
  EXPECT_NEAR(sel.choices[8].height_m, 30, 0.2);
  EXPECT_NE(sel.choices[13].reason.find("IMG_0.jpg"), std::string::npos) << sel.choices[13].reason;
  EXPECT_NE(sel.BriefReport().find("8 of 14 photos"), std::string::npos) << sel.BriefReport();
}

TEST(PhotoSelection, UnalignedPhotoWithAnAttitudePriorIsBlendedAndOptionsAreChecked) {
  PhotoAlignment a;
  std::vector<PhotoPrior> priors;
  for (int i = 0; i < 4; ++i) AddPhoto(&a, &priors, 40, 1, 300, 100);
  AddPhoto(&a, &priors, 40, 0, 300, 100, false);
  priors.back().world_from_cam_rotation = a.photos.back().world_from_cam.rotation;
  const PhotoSelection sel = SelectPhotos(a, priors, PhotoSelectionOptions());
  EXPECT_EQ(sel.blended, 5);
  PhotoSelectionOptions bad;
  bad.max_oblique_deg = 0;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("max_oblique_deg"), std::string::npos);
  EXPECT_THROW(SelectPhotos(a, priors, bad), std::invalid_argument);
  priors.pop_back();
  EXPECT_THROW(SelectPhotos(a, priors, PhotoSelectionOptions()), std::invalid_argument);
}

}  // namespace
}  // namespace orthofuse
