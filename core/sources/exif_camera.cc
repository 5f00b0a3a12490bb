#include "core/sources/exif_camera.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include "core/base/input_error.h"

namespace orthofuse {
namespace {

// Sensor widths by camera, for photos whose EXIF has a focal length in mm but neither the
// focal-plane resolution nor a 35 mm equivalent. Each maker's data sheet gives the sensor
// *type* ("1/2.3-inch CMOS", "1-inch", "APS-C"); the widths in mm are those of the type in
// the usual table (Wikipedia, "Image sensor format", table of sensor formats and sizes:
// 1/2.3" 6.17 x 4.55 mm, 1/1.7" 7.44 x 5.58 mm, 1" 13.2 x 8.8 mm, 4/3" 17.3 x 13 mm,
// Sony APS-C 23.5 x 15.6 mm). Sensor types: Canon's PowerShot specifications pages
// (ELPH 300 HS, S100, S110: "1/2.3-type" / "1/1.7-type CMOS"), DJI's product specs pages
// (Phantom 3 FC300S/FC300X/FC300C, Phantom 4 FC330, Mavic Pro FC220, Mini FC7203:
// 1/2.3"; Phantom 4 Pro FC6310, Mavic 2 Pro L1D-20c: 1"; Mavic 3 L2D-20c: 4/3"), GoPro's
// (HERO3/4: 1/2.3"), Sony's (DSC-WX220: 1/2.3"; ILCE-6000 / a6000: APS-C 23.5 mm).
struct SensorEntry {
  const char* make;   // lower case
  const char* model;  // lower case, as EXIF Model writes it (after the make, if repeated)
  double width_mm;
};
constexpr SensorEntry kSensors[] = {
    {"canon", "canon powershot elph 300 hs", 6.17},
    {"canon", "canon ixus 220 hs", 6.17},
    {"canon", "canon powershot s100", 7.44},
    {"canon", "canon powershot s110", 7.44},
    {"dji", "fc300s", 6.17},
    {"dji", "fc300x", 6.17},
    {"dji", "fc300c", 6.17},
    {"dji", "fc330", 6.17},
    {"dji", "fc220", 6.17},
    {"dji", "fc7203", 6.17},
    {"dji", "fc6310", 13.2},
    {"hasselblad", "l1d-20c", 13.2},
    {"hasselblad", "l2d-20c", 17.3},
    {"gopro", "hero4 black", 6.17},
    {"gopro", "hero3+ black edition", 6.17},
    {"sony", "dsc-wx220", 6.17},
    {"sony", "ilce-6000", 23.5},
};

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  size_t i = 0;
  while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  return s.substr(i);
}

std::string Fmt(const char* fmt, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof(buf), fmt, a, b, c, d);
  return buf;
}

// A positive finite tag value, else nullopt.
std::optional<double> Positive(const ImageMetadata& md, const std::string& key) {
  const std::optional<double> v = md.Number(key);
  if (v && std::isfinite(*v) && *v > 0) return v;
  return std::nullopt;
}

// Millimetres per FocalPlaneResolutionUnit: 2 inch (also the default), 3 cm; 4 mm and 5 um
// are the DNG / exiftool extensions some cameras write.
std::optional<double> UnitMm(const ImageMetadata& md) {
  const std::optional<double> unit = md.Number("Exif.Photo.FocalPlaneResolutionUnit");
  if (!unit) return 25.4;
  switch (static_cast<int>(std::lround(*unit))) {
    case 1:
    case 2: return 25.4;
    case 3: return 10.0;
    case 4: return 1.0;
    case 5: return 0.001;
    default: return std::nullopt;
  }
}

// Physical sensor widths outside this are taken as a broken tag, mm.
constexpr double kMinSensorMm = 1.0;
constexpr double kMaxSensorMm = 80.0;

}  // namespace

std::optional<double> SensorWidthMm(const std::string& make, const std::string& model) {
  const std::string mk = Lower(make), md = Lower(model);
  for (const SensorEntry& e : kSensors) {
    if (mk.find(e.make) == std::string::npos) continue;
    if (md == e.model || mk + " " + md == e.model || md == std::string(e.model).substr(std::string(e.make).size() + 1))
      return e.width_mm;
  }
  return std::nullopt;
}

std::string CameraKey(const ImageMetadata& md) {
  const std::optional<double> f = Positive(md, "Exif.Photo.FocalLength");
  return md.Text("Exif.Image.Make").value_or("") + "|" + md.Text("Exif.Image.Model").value_or("") + "|" +
         (f ? Fmt("%.2f mm", *f) : std::string());
}

ExifCamera CameraFromExif(const ImageMetadata& md) {
  const int w = md.width_px, h = md.height_px;
  if (w <= 0 || h <= 0) throw InputError(md.file, "image size unknown: cannot derive a camera from the EXIF");
  ExifCamera out;
  out.camera_key = CameraKey(md);
  const std::optional<double> f_mm = Positive(md, "Exif.Photo.FocalLength");
  const std::optional<double> res = Positive(md, "Exif.Photo.FocalPlaneXResolution");
  const std::optional<double> unit_mm = UnitMm(md);
  double f_px = 0;
  if (f_mm && res && unit_mm) {
    // The resolution is for an image PixelXDimension wide; this file may have been resized.
    const double ref_w = Positive(md, "Exif.Photo.PixelXDimension").value_or(w);
    const double px_per_mm = *res / *unit_mm * (w / ref_w);
    const double sensor_mm = w / px_per_mm;
    if (sensor_mm >= kMinSensorMm && sensor_mm <= kMaxSensorMm) {
      f_px = *f_mm * px_per_mm;
      out.rule = Fmt("EXIF FocalLength %.2f mm x FocalPlaneXResolution %.6g px/", *f_mm, *res) +
                 Fmt("%.4g mm", *unit_mm) + (ref_w != w ? Fmt(" (for %.0f px, scaled to %.0f)", ref_w, w) : "") +
                 Fmt(" = %.2f px (sensor %.2f mm wide)", f_px, sensor_mm);
    }
  }
  const std::optional<double> f35 = Positive(md, "Exif.Photo.FocalLengthIn35mmFilm");
  if (f_px <= 0 && f35) {
    f_px = *f35 * std::hypot(w, h) / 43.2666;
    out.rule = Fmt("EXIF FocalLengthIn35mmFilm %.0f mm x diagonal %.1f px / 43.27 mm", *f35, std::hypot(w, h)) +
               Fmt(" = %.2f px", f_px);
  }
  const std::string make = md.Text("Exif.Image.Make").value_or("");
  const std::string model = md.Text("Exif.Image.Model").value_or("");
  if (f_px <= 0 && f_mm) {
    if (const std::optional<double> sensor = SensorWidthMm(make, model)) {
      f_px = *f_mm * w / *sensor;
      out.rule = Fmt("EXIF FocalLength %.2f mm x width %.0f px / sensor %.2f mm (table: ", *f_mm, w, *sensor) +
                 make + " " + model + Fmt(") = %.2f px", f_px);
    }
  }
  if (!(f_px > 0) || !std::isfinite(f_px)) {
    throw InputError(md.file, "the EXIF has no FocalLength with FocalPlaneXResolution, no "
                              "FocalLengthIn35mmFilm, and camera '" + make + " " + model +
                              "' is not in the sensor table (core/exif_camera.cc); give one with --camera PROFILE "
                              "(a camera YAML, see config/cameras/)");
  }
  out.camera = Camera::Pinhole(w, h, f_px, f_px, (w - 1) / 2.0, (h - 1) / 2.0);
  out.camera.set_name(make + " " + model + ", from EXIF");
  out.camera.set_notes("nominal (" + out.rule + "), not calibrated");
  return out;
}

}  // namespace orthofuse
