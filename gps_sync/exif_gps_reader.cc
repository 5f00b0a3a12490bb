#include "gps_sync/exif_gps_reader.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include "core/sources/image_metadata.h"
#include "gps_sync/gps_reader_util.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using gps_internal::ParseFiniteDouble;

const std::string kGps = "Exif.GPSInfo.";
const std::string kDji = "Xmp.drone-dji.";

// "46/1 50/1 333855/10000" → {46, 50, 33.3855}, exactly as the rationals say.
bool ParseRationals(const std::string& text, std::vector<double>* values) {
  std::istringstream in(text);
  std::string token;
  values->clear();
  while (in >> token) {
    const size_t slash = token.find('/');
    double num = 0.0, den = 1.0;
    if (!ParseFiniteDouble(token.substr(0, slash), &num) ||
        (slash != std::string::npos && !ParseFiniteDouble(token.substr(slash + 1), &den)) ||
        den == 0.0) {
      return false;
    }
    values->push_back(num / den);
  }
  return !values->empty();
}

// Degrees from a GPS degrees/minutes/seconds tag and its N/S/E/W reference.
bool ParseDms(const ImageMetadata& md, const std::string& name, const char* negative_ref,
              double* deg, std::string* reason) {
  const auto value = md.Text(kGps + name);
  const auto ref = md.Text(kGps + name + "Ref");
  std::vector<double> dms;
  if (!value) {
    *reason = "no GPS position (" + kGps + name + " missing)";
    return false;
  }
  if (!ParseRationals(*value, &dms) || dms.size() > 3) {
    *reason = kGps + name + " '" + *value + "' is not degrees, minutes, seconds";
    return false;
  }
  dms.resize(3, 0.0);
  if (!ref || ref->empty()) {
    *reason = kGps + name + "Ref missing (hemisphere unknown)";
    return false;
  }
  *deg = dms[0] + dms[1] / 60.0 + dms[2] / 3600.0;
  if ((*ref)[0] == negative_ref[0]) *deg = -*deg;
  return true;
}

std::optional<double> XmpNumber(const ImageMetadata& md, const std::string& key) {
  const auto text = md.Text(kDji + key);
  double v = 0.0;
  if (!text || !ParseFiniteDouble(*text, &v)) return std::nullopt;
  return v;
}

std::optional<Eigen::Vector3d> XmpYpr(const ImageMetadata& md, const std::string& prefix) {
  const auto y = XmpNumber(md, prefix + "YawDegree");
  const auto p = XmpNumber(md, prefix + "PitchDegree");
  const auto r = XmpNumber(md, prefix + "RollDegree");
  if (!y || !p || !r) return std::nullopt;
  return Eigen::Vector3d(*y, *p, *r);
}

void ParseAltitude(const ImageMetadata& md, const GpsReaderOptions& options, GpsFix* fix) {
  std::vector<double> alt;
  std::optional<double> abs_m;
  if (const auto text = md.Text(kGps + "GPSAltitude"); text && ParseRationals(*text, &alt)) {
    const auto ref = md.Text(kGps + "GPSAltitudeRef");
    abs_m = ref && *ref == "1" ? -alt[0] : alt[0];
  } else {
    abs_m = XmpNumber(md, "AbsoluteAltitude");
  }
  fix->rel_alt_m = XmpNumber(md, "RelativeAltitude");
  const bool relative = options.dji_altitude == DjiAltitude::kRelative;
  if (fix->rel_alt_m && (relative || !abs_m)) {
    fix->alt_m = *fix->rel_alt_m;
    fix->alt_ref = AltitudeReference::kRelative;
  } else if (abs_m) {
    fix->alt_m = *abs_m;
    fix->alt_ref = AltitudeReference::kMeanSeaLevel;
  } else {
    fix->alt_m = std::numeric_limits<double>::quiet_NaN();
    fix->alt_ref = AltitudeReference::kUnknown;
  }
}

// "2016:06:23 16:31:59" (EXIF date-time) or "2016:06:23" + h,m,s → ns, read as UTC.
bool ParseExifDate(const std::string& text, int* y, int* mo, int* d, size_t* used) {
  int n = 0;
  if (std::sscanf(text.c_str(), "%4d:%2d:%2d%n", y, mo, d, &n) != 3) return false;
  *used = static_cast<size_t>(n);
  return *y >= 1970 && *y <= gps_internal::kMaxYear && *mo >= 1 && *mo <= 12 && *d >= 1 && *d <= 31;
}

bool ParseDateTimeOriginal(const ImageMetadata& md, const GpsReaderOptions& options,
                           TimestampNs* ns) {
  const auto text = md.Text("Exif.Photo.DateTimeOriginal");
  int y = 0, mo = 0, d = 0, h = 0, mi = 0, s = 0, n = 0;
  size_t used = 0;
  if (!text || !ParseExifDate(*text, &y, &mo, &d, &used) ||
      std::sscanf(text->c_str() + used, " %2d:%2d:%2d%n", &h, &mi, &s, &n) != 3 || h > 23 ||
      mi > 59 || s > 60) {
    return false;
  }
  *ns = UtcToUnixNs(y, mo, d, h, mi, 0.0) + s * kNsPerSecond;
  TimestampNs sub_ns = 0;
  if (const auto sub = md.Text("Exif.Photo.SubSecTimeOriginal");
      sub && !sub->empty() && ParseSeconds("0." + std::string(gps_internal::Trim(*sub)), &sub_ns)) {
    *ns += sub_ns;
  }
  int64_t offset_min = options.local_utc_offset_min;
  int oh = 0, om = 0;
  char sign = 0;
  if (const auto off = md.Text("Exif.Photo.OffsetTimeOriginal");
      off && std::sscanf(off->c_str(), "%c%2d:%2d", &sign, &oh, &om) == 3 &&
      (sign == '+' || sign == '-')) {
    offset_min = (sign == '-' ? -1 : 1) * (oh * 60 + om);
  }
  *ns -= offset_min * 60 * kNsPerSecond;
  return true;
}

bool ParseGpsTimeStamp(const ImageMetadata& md, TimestampNs* ns) {
  const auto date = md.Text(kGps + "GPSDateStamp");
  const auto time = md.Text(kGps + "GPSTimeStamp");
  int y = 0, mo = 0, d = 0;
  size_t used = 0;
  std::vector<double> hms;
  if (!date || !time || !ParseExifDate(*date, &y, &mo, &d, &used) ||
      !ParseRationals(*time, &hms) || hms.size() != 3) {
    return false;
  }
  *ns = UtcToUnixNs(y, mo, d, 0, 0, 0.0) + SecondsToNs(hms[0] * 3600 + hms[1] * 60 + hms[2]);
  return true;
}

bool PhotoToFix(const ImageMetadata& md, const GpsReaderOptions& options, GpsFix* fix,
                std::string* reason) {
  if (!ParseDms(md, "GPSLatitude", "S", &fix->lat_deg, reason) ||
      !ParseDms(md, "GPSLongitude", "W", &fix->lon_deg, reason) ||
      !gps_internal::CheckLatLon(fix->lat_deg, fix->lon_deg, reason)) {
    return false;
  }
  if (fix->lat_deg == 0.0 && fix->lon_deg == 0.0) {
    *reason = "GPS position is 0,0 (no GPS lock)";
    return false;
  }
  if (!ParseDateTimeOriginal(md, options, &fix->t_g_ns) && !ParseGpsTimeStamp(md, &fix->t_g_ns)) {
    *reason = "no usable Exif.Photo.DateTimeOriginal and no GPSDateStamp/GPSTimeStamp";
    return false;
  }
  ParseAltitude(md, options, fix);
  fix->gimbal_ypr_deg = XmpYpr(md, "Gimbal");
  fix->flight_ypr_deg = XmpYpr(md, "Flight");
  return true;
}

bool IsJpeg(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".jpg" || ext == ".jpeg";
}

std::vector<fs::path> ListPhotos(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path, "no such file or folder");
  if (!fs::is_directory(path, ec)) return {fs::path(path)};
  std::vector<fs::path> photos;
  for (const auto& entry : fs::directory_iterator(path, ec)) {
    if (entry.is_regular_file(ec) && IsJpeg(entry.path())) photos.push_back(entry.path());
  }
  if (ec) throw InputError(path, "cannot list folder: " + ec.message());
  std::sort(photos.begin(), photos.end());
  if (photos.empty()) throw InputError(path, "folder holds no .jpg/.jpeg photo");
  return photos;
}

// Counts a skipped photo, reported under the photo's own path.
void SkipPhoto(const fs::path& photo, const std::string& reason, InputReport* report) {
  ++report->records_skipped;
  if (report->issues.size() >= InputReport::kMaxIssues) return;
  InputIssue issue;
  issue.where.file = photo.string();
  issue.message = reason;
  report->issues.push_back(std::move(issue));
}

}  // namespace

GpsLog ReadExifGpsLog(const std::string& path, const GpsReaderOptions& options) {
  const std::vector<fs::path> photos = ListPhotos(path);
  InputReport report;
  report.file = path;
  std::vector<GpsFix> fixes;
  for (size_t i = 0; i < photos.size(); ++i) {
    GpsFix fix;
    std::string reason;
    try {
      const ImageMetadata md = ReadImageMetadata(photos[i].string());
      if (!PhotoToFix(md, options, &fix, &reason)) {
        SkipPhoto(photos[i], reason, &report);
        continue;
      }
    } catch (const InputError& e) {
      std::string message = e.what();
      const std::string prefix = e.where().ToString() + ": ";
      if (message.compare(0, prefix.size(), prefix) == 0) message.erase(0, prefix.size());
      SkipPhoto(photos[i], message, &report);
      continue;
    }
    fix.source_line = static_cast<int64_t>(i) + 1;
    fix.source_name = photos[i].filename().string();
    fixes.push_back(std::move(fix));
  }
  return gps_internal::FinishLog("exif", std::move(fixes), std::move(report),
                                 static_cast<int64_t>(photos.size()), "photos",
                                 "no photo");
}

}  // namespace orthofuse
