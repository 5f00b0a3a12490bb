#include "gps_sync/nmea_sentence.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <vector>

#include "gps_sync/gps_reader_util.h"

namespace orthofuse {
namespace {

using gps_internal::ParseFiniteDouble;
constexpr TimestampNs kDayNs = 86400 * kNsPerSecond;

std::vector<std::string_view> SplitFields(std::string_view body) {
  std::vector<std::string_view> fields;
  size_t begin = 0;
  while (true) {
    const size_t comma = body.find(',', begin);
    fields.push_back(body.substr(begin, comma == std::string_view::npos ? body.npos
                                                                         : comma - begin));
    if (comma == std::string_view::npos) return fields;
    begin = comma + 1;
  }
}

// "hhmmss[.sss]" → ns since 00:00.
bool ParseTimeOfDay(std::string_view s, TimestampNs* ns) {
  int64_t hh = 0, mm = 0;
  TimestampNs sec_ns = 0;
  if (s.size() < 6 || !gps_internal::ParseUnsigned(s.substr(0, 2), &hh) ||
      !gps_internal::ParseUnsigned(s.substr(2, 2), &mm) ||
      !ParseSeconds(std::string(s.substr(4)), &sec_ns) || hh > 23 || mm > 59 || sec_ns < 0 ||
      sec_ns >= 61 * kNsPerSecond) {
    return false;
  }
  *ns = (hh * 3600 + mm * 60) * kNsPerSecond + sec_ns;
  return true;
}

// "ddmm.mmmm" / "dddmm.mmmm" with hemisphere → signed degrees.
bool ParseAngle(std::string_view value, std::string_view hemi, double max_deg, double* deg) {
  double v = 0.0;
  if (!ParseFiniteDouble(value, &v) || v < 0.0) return false;
  const double whole = std::floor(v / 100.0);
  const double minutes = v - whole * 100.0;
  if (minutes >= 60.0) return false;
  double d = whole + minutes / 60.0;
  if (d > max_deg) return false;
  if (hemi == "S" || hemi == "W") {
    d = -d;
  } else if (hemi != "N" && hemi != "E") {
    return false;
  }
  *deg = d;
  return true;
}

// Verifies the checksum and returns the text between '$' and '*'; nullopt + reason if bad.
std::optional<std::string_view> SentenceBody(std::string_view line, bool require_checksum,
                                             std::string* reason) {
  if (line.empty() || (line.front() != '$' && line.front() != '!')) {
    *reason = "not an NMEA sentence (does not start with '$')";
    return std::nullopt;
  }
  const size_t star = line.find('*');
  if (star == std::string_view::npos) {
    if (!require_checksum) return line.substr(1);
    *reason = "no checksum (nmea_require_checksum is true)";
    return std::nullopt;
  }
  const std::string expected = NmeaChecksum(line.substr(0, star));
  std::string given(line.substr(star + 1));
  for (char& c : given) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (given != expected) {
    *reason = "checksum mismatch: sentence says '" + std::string(line.substr(star + 1)) +
              "', computed " + expected;
    return std::nullopt;
  }
  return line.substr(1, star - 1);
}

bool ParseGgaAltitude(const std::vector<std::string_view>& f, GpsFix* fix, std::string* reason) {
  if (f[9].empty()) {
    fix->alt_m = std::numeric_limits<double>::quiet_NaN();
    fix->alt_ref = AltitudeReference::kUnknown;
    return true;
  }
  double msl = 0.0, sep = 0.0;
  if (!ParseFiniteDouble(f[9], &msl)) {
    *reason = "GGA altitude '" + std::string(f[9]) + "' is not a number";
    return false;
  }
  fix->alt_m = msl;
  fix->alt_ref = AltitudeReference::kMeanSeaLevel;
  if (f.size() > 11 && !f[11].empty()) {
    if (!ParseFiniteDouble(f[11], &sep)) {
      *reason = "GGA geoid separation '" + std::string(f[11]) + "' is not a number";
      return false;
    }
    fix->alt_m = msl + sep;
    fix->alt_ref = AltitudeReference::kEllipsoid;
  }
  return true;
}

bool ParseGga(const std::vector<std::string_view>& f, GpsFix* fix, std::string* reason) {
  if (f.size() < 10) {
    *reason = "GGA has " + std::to_string(f.size()) + " fields, expected at least 10";
    return false;
  }
  if (!ParseTimeOfDay(f[1], &fix->t_g_ns)) {
    *reason = "GGA time '" + std::string(f[1]) + "' is not hhmmss.ss";
    return false;
  }
  if (f[6] == "0" || f[6].empty()) {
    *reason = "GGA fix quality " + std::string(f[6].empty() ? "empty" : "0") + " (no fix)";
    return false;
  }
  if (!ParseAngle(f[2], f[3], 90.0, &fix->lat_deg) ||
      !ParseAngle(f[4], f[5], 180.0, &fix->lon_deg)) {
    *reason = "GGA position '" + std::string(f[2]) + "," + std::string(f[3]) + "," +
              std::string(f[4]) + "," + std::string(f[5]) + "' is not ddmm.mm,N|S,dddmm.mm,E|W";
    return false;
  }
  return ParseGgaAltitude(f, fix, reason);
}

// RMC with status A → its date; returns false (with reason) when malformed. A void RMC
// (status V) sets *dated false and is not an error.
bool ParseRmc(const std::vector<std::string_view>& f, NmeaSentence* s, std::string* reason) {
  s->rmc_dated = false;
  if (f.size() < 10) {
    *reason = "RMC has " + std::to_string(f.size()) + " fields, expected at least 10";
    return false;
  }
  if (f[2] != "A") return true;
  int64_t ddmmyy = 0;
  if (!ParseTimeOfDay(f[1], &s->tod_ns) || f[9].size() != 6 ||
      !gps_internal::ParseUnsigned(f[9], &ddmmyy)) {
    *reason = "RMC time '" + std::string(f[1]) + "' or date '" + std::string(f[9]) +
              "' malformed";
    return false;
  }
  const int day = static_cast<int>(ddmmyy / 10000), month = static_cast<int>(ddmmyy / 100 % 100);
  const int yy = static_cast<int>(ddmmyy % 100);
  if (day < 1 || day > 31 || month < 1 || month > 12) {
    *reason = "RMC date '" + std::string(f[9]) + "' is not ddmmyy";
    return false;
  }
  // Two-digit years: 80..99 → 19xx, 00..79 → 20xx (GPS began in 1980).
  s->rmc_day_start_ns = UtcToUnixNs(yy >= 80 ? 1900 + yy : 2000 + yy, month, day, 0, 0, 0.0);
  s->rmc_dated = true;
  return true;
}

bool ParseGst(const std::vector<std::string_view>& f, NmeaSentence* s, std::string* reason) {
  double lat_err = 0.0, lon_err = 0.0, alt_err = 0.0;
  if (f.size() < 9 || !ParseTimeOfDay(f[1], &s->tod_ns) ||
      !ParseFiniteDouble(f[6], &lat_err) || !ParseFiniteDouble(f[7], &lon_err) ||
      !ParseFiniteDouble(f[8], &alt_err) || lat_err < 0 || lon_err < 0 || alt_err < 0) {
    *reason = "GST malformed (expected time and non-negative σlat, σlon, σalt in fields 6-8)";
    return false;
  }
  s->gst_hacc_m = std::sqrt((lat_err * lat_err + lon_err * lon_err) / 2.0);
  s->gst_vacc_m = alt_err;
  return true;
}


}  // namespace

bool DecodeNmeaSentence(std::string_view line, bool require_checksum, NmeaSentence* out,
                        std::string* reason) {
  *out = NmeaSentence();
  const auto body = SentenceBody(line, require_checksum, reason);
  if (!body) return false;
  const std::vector<std::string_view> f = SplitFields(*body);
  const std::string_view type = f[0].size() == 5 ? f[0].substr(2) : std::string_view();
  if (type == "GGA") {
    out->type = NmeaType::kGga;
    if (!ParseGga(f, &out->fix, reason)) return false;
    out->tod_ns = out->fix.t_g_ns;
  } else if (type == "RMC") {
    out->type = NmeaType::kRmc;
    return ParseRmc(f, out, reason);
  } else if (type == "GST") {
    out->type = NmeaType::kGst;
    return ParseGst(f, out, reason);
  }
  return true;
}

TimestampNs NmeaDayOf(TimestampNs gga_tod_ns, TimestampNs rmc_tod_ns,
                      TimestampNs rmc_day_start_ns) {
  TimestampNs day = rmc_day_start_ns;
  const TimestampNs diff = gga_tod_ns - rmc_tod_ns;
  if (diff > kDayNs / 2) day -= kDayNs;
  if (diff < -kDayNs / 2) day += kDayNs;
  return day;
}

std::string NmeaChecksum(std::string_view sentence) {
  if (!sentence.empty() && (sentence.front() == '$' || sentence.front() == '!')) {
    sentence.remove_prefix(1);
  }
  const size_t star = sentence.find('*');
  unsigned char x = 0;
  for (const char c : sentence.substr(0, star)) x ^= static_cast<unsigned char>(c);
  char buf[3];
  std::snprintf(buf, sizeof(buf), "%02X", x);
  return buf;
}

}  // namespace orthofuse
