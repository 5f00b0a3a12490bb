#include "core/sources/exif_camera.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

ImageMetadata Tags(int w, int h, std::initializer_list<std::pair<const char*, const char*>> tags) {
  ImageMetadata md;
  md.file = "synthetic.jpg";
  md.width_px = w;
  md.height_px = h;
  for (const auto& [key, text] : tags) {
    MetadataValue v;
    v.text = text;
    md.tags[key] = v;
  }
  return md;
}

TEST(ExifCamera, FocalPlaneResolutionGivesPixelsPerMillimetre) {
  // 4.3 mm x 8000 px per inch / 25.4 mm = 1354.33 px; sensor 4000 px / 314.96 px/mm = 12.7 mm.
  const ExifCamera c = CameraFromExif(Tags(4000, 3000, {{"Exif.Image.Make", "Acme"},
                                                        {"Exif.Image.Model", "Cam 1"},
                                                        {"Exif.Photo.FocalLength", "4.3"},
                                                        {"Exif.Photo.FocalPlaneXResolution", "8000"},
                                                        {"Exif.Photo.FocalPlaneResolutionUnit", "2"},
                                                        {"Exif.Photo.FocalLengthIn35mmFilm", "99"}}));
  EXPECT_NEAR(c.camera.fx(), 4.3 * 8000 / 25.4, 1e-9);
  EXPECT_EQ(c.camera.fx(), c.camera.fy());
  EXPECT_EQ(c.camera.cx(), 1999.5);
  EXPECT_EQ(c.camera.cy(), 1499.5);
  EXPECT_NE(c.rule.find("FocalPlaneXResolution"), std::string::npos) << c.rule;
  EXPECT_EQ(c.camera_key, "Acme|Cam 1|4.30 mm");
  // Unit 3 = centimetres: 3150 px/cm = 315 px/mm.
  const ExifCamera cm = CameraFromExif(Tags(4000, 3000, {{"Exif.Photo.FocalLength", "4.3"},
                                                         {"Exif.Photo.FocalPlaneXResolution", "3150"},
                                                         {"Exif.Photo.FocalPlaneResolutionUnit", "3"}}));
  EXPECT_NEAR(cm.camera.fx(), 4.3 * 315, 1e-9);
}

TEST(ExifCamera, ResolutionOfAResizedFileIsScaledToItsWidth) {
  // The tags are for 4000 px (PixelXDimension); the file is 1000 px wide: a quarter.
  const ExifCamera c = CameraFromExif(Tags(1000, 750, {{"Exif.Photo.FocalLength", "5"},
                                                       {"Exif.Photo.FocalPlaneXResolution", "16000"},
                                                       {"Exif.Photo.PixelXDimension", "4000"}}));
  EXPECT_NEAR(c.camera.fx(), 5 * 16000 / 25.4 / 4, 1e-9);  // unit absent: inches
  EXPECT_NE(c.rule.find("scaled"), std::string::npos) << c.rule;
}

TEST(ExifCamera, ThirtyFiveMillimetreEquivalentWhenNoResolution) {
  // 24 mm equivalent on a 3:2 6000 x 4000 image: diagonal 7211.1 px over 43.27 mm.
  const ExifCamera c = CameraFromExif(Tags(6000, 4000, {{"Exif.Photo.FocalLength", "8.8"},
                                                        {"Exif.Photo.FocalLengthIn35mmFilm", "24"}}));
  EXPECT_NEAR(c.camera.fx(), 24 * std::hypot(6000.0, 4000.0) / 43.2666, 1e-6);
  EXPECT_NE(c.rule.find("35"), std::string::npos) << c.rule;
  // A broken resolution (sensor 0.3 mm wide) falls through to the equivalent.
  const ExifCamera b = CameraFromExif(Tags(6000, 4000, {{"Exif.Photo.FocalLength", "8.8"},
                                                        {"Exif.Photo.FocalPlaneXResolution", "500000"},
                                                        {"Exif.Photo.FocalLengthIn35mmFilm", "24"}}));
  EXPECT_NEAR(b.camera.fx(), c.camera.fx(), 1e-9);
}

TEST(ExifCamera, SensorTableByMakeAndModel) {
  EXPECT_NEAR(*SensorWidthMm("Canon", "Canon PowerShot ELPH 300 HS"), 6.17, 1e-12);
  EXPECT_NEAR(*SensorWidthMm("DJI", "FC300S"), 6.17, 1e-12);
  EXPECT_NEAR(*SensorWidthMm("SONY ", "ILCE-6000"), 23.5, 1e-12);
  EXPECT_FALSE(SensorWidthMm("Acme", "FC300S"));
  EXPECT_FALSE(SensorWidthMm("Canon", "Unknown"));
  // Focal length alone + a known camera: 3.61 mm x 2000 px / 6.17 mm = 1170.18 px.
  const ExifCamera c = CameraFromExif(Tags(2000, 1500, {{"Exif.Image.Make", "DJI"},
                                                        {"Exif.Image.Model", "FC300S"},
                                                        {"Exif.Photo.FocalLength", "3.61"}}));
  EXPECT_NEAR(c.camera.fx(), 3.61 * 2000 / 6.17, 1e-9);
  EXPECT_NE(c.rule.find("table"), std::string::npos) << c.rule;
}

TEST(ExifCamera, NoRuleNamesThePhotoAndWhatToGive) {
  try {
    CameraFromExif(Tags(4000, 3000, {{"Exif.Image.Make", "Acme"}, {"Exif.Image.Model", "Mystery"}}));
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("synthetic.jpg"), std::string::npos) << what;
    EXPECT_NE(what.find("--camera"), std::string::npos) << what;
    EXPECT_NE(what.find("Acme Mystery"), std::string::npos) << what;
  }
  EXPECT_THROW(CameraFromExif(Tags(0, 0, {{"Exif.Photo.FocalLengthIn35mmFilm", "24"}})), InputError);
  // Nonsense values are no rule: a zero equivalent, a negative focal length.
  EXPECT_THROW(CameraFromExif(Tags(4000, 3000, {{"Exif.Photo.FocalLengthIn35mmFilm", "0"}})), InputError);
  EXPECT_THROW(CameraFromExif(Tags(4000, 3000, {{"Exif.Photo.FocalLength", "-4"},
                                                {"Exif.Photo.FocalPlaneXResolution", "8000"}})),
               InputError);
}

// The shared photos. Seneca (Canon ELPH 300 HS, no profile): FocalLength 43/10 mm,
// FocalPlaneXResolution 500000/61 px per inch (unit 2), PixelXDimension = the file's width:
// 4.3 x 500000 / 61 / 25.4 = 1387.63 px, for the 1800 px photos and the 1620 px first one
// alike (its tags say the same resolution for its own width). Brighton (DJI FC300S):
// FocalLength 3.61 mm, FocalLengthIn35mmFilm 20, no focal-plane resolution: 20 x
// hypot(2000, 1125) / 43.2666 = 1060.71 px.
TEST(ExifCamera, RealPhotos) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const double seneca_px = 4.3 * 500000.0 / 61.0 / 25.4;
  for (const char* name : {"IMG_0447.jpg", "IMG_0446.jpg"}) {
    const ExifCamera c = CameraFromExif(ReadImageMetadata(data + "/seneca-fixed-wing/images/" + name));
    SCOPED_TRACE(name + std::string(": ") + c.rule);
    EXPECT_NEAR(c.camera.fx(), seneca_px, 0.01);
    EXPECT_NE(c.rule.find("FocalPlaneXResolution"), std::string::npos);
    EXPECT_EQ(c.camera_key, "Canon|Canon PowerShot ELPH 300 HS|4.30 mm");
  }
  const ExifCamera s = CameraFromExif(ReadImageMetadata(data + "/seneca-fixed-wing/images/IMG_0447.jpg"));
  EXPECT_EQ(s.camera.width(), 1800);
  EXPECT_EQ(s.camera.height(), 1350);
  const ExifCamera b = CameraFromExif(ReadImageMetadata(data + "/brighton-beach/images/DJI_0018.JPG"));
  SCOPED_TRACE(b.rule);
  EXPECT_EQ(b.camera.width(), 2000);
  EXPECT_NEAR(b.camera.fx(), 20 * std::hypot(2000.0, 1125.0) / 43.2666, 0.01);
  EXPECT_NE(b.rule.find("FocalLengthIn35mmFilm"), std::string::npos);
}

}  // namespace
}  // namespace orthofuse
