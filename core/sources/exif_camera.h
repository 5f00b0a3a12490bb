#pragma once
// Intrinsics of a photo from its EXIF alone, for cameras without a profile (issue 22). The
// focal length in pixels comes from the first rule that applies:
//
//   1. FocalLength (mm) × FocalPlaneXResolution / FocalPlaneResolutionUnit (pixels per mm on
//      the sensor, for an image PixelXDimension wide; scaled when the file is another width);
//   2. FocalLengthIn35mmFilm × image diagonal / 43.27 mm (the 36 × 24 mm frame's diagonal,
//      CIPA DC-008's definition of the equivalent);
//   3. FocalLength × image width / sensor width, the sensor width from a table by make and
//      model (SensorWidthMm, sources in exif_camera.cc);
//   else InputError naming the photo and what to give (--camera PROFILE).
//
// The camera is a pinhole with the principal point at the image centre: a nominal model
// for the photo aligner's self-calibration to refine (focal length, k1, k2).
//
//   const ExifCamera c = CameraFromExif(ReadImageMetadata("IMG_0447.jpg"));
//   LOG(INFO) << c.camera.fx() << " px by " << c.rule;
#include <optional>
#include <string>

#include "core/geometry/camera.h"
#include "core/sources/image_metadata.h"

namespace orthofuse {

struct ExifCamera {
  Camera camera;      // pinhole at the photo's pixel size (from the image header)
  std::string rule;   // which rule gave the focal length, with its numbers
  // The physical camera and lens setting ("Canon|Canon PowerShot ELPH 300 HS|4.3 mm"): photos
  // with the same key share one calibration (whatever their pixel size).
  std::string camera_key;
};

// The rules above on one photo's metadata. Throws InputError naming md.file when the image
// size is unknown or no rule gives a plausible focal length (implied sensor 1-80 mm wide).
ExifCamera CameraFromExif(const ImageMetadata& md);

// Sensor width (mm) of a camera in the built-in table, matched on lower-case make and model
// (model "Canon PowerShot ELPH 300 HS" or "FC300S"); nullopt when it is not in the table.
std::optional<double> SensorWidthMm(const std::string& make, const std::string& model);

// "Make|Model|focal mm" of a photo (empty fields where the tags are missing).
std::string CameraKey(const ImageMetadata& md);

}  // namespace orthofuse
