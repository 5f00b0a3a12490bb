#include "core/base/time.h"

#include <cctype>
#include <cstdlib>
#include <limits>

namespace orthofuse {

std::string FormatSeconds(TimestampNs ns) {
  const bool negative = ns < 0;
  // Careful with INT64_MIN: work in unsigned.
  const uint64_t mag = negative ? 0 - static_cast<uint64_t>(ns) : static_cast<uint64_t>(ns);
  std::string frac = std::to_string(mag % kNsPerSecond);
  frac.insert(0, 9 - frac.size(), '0');
  return (negative ? "-" : "") + std::to_string(mag / kNsPerSecond) + "." + frac;
}

bool ParseSeconds(const std::string& text, TimestampNs* ns) {
  size_t i = 0;
  while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
  bool negative = false;
  if (i < text.size() && (text[i] == '-' || text[i] == '+')) negative = text[i++] == '-';
  uint64_t whole = 0, frac = 0;
  int whole_digits = 0, frac_digits = 0;
  for (; i < text.size() && std::isdigit(static_cast<unsigned char>(text[i])); ++i) {
    if (++whole_digits > 10) return false;  // > ~300 years in seconds: not a timestamp
    whole = whole * 10 + static_cast<uint64_t>(text[i] - '0');
  }
  if (i < text.size() && text[i] == '.') {
    ++i;
    for (; i < text.size() && std::isdigit(static_cast<unsigned char>(text[i])); ++i) {
      if (frac_digits < 9) {
        frac = frac * 10 + static_cast<uint64_t>(text[i] - '0');
        ++frac_digits;
      }
    }
  }
  while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
  if (i != text.size() || (whole_digits == 0 && frac_digits == 0)) return false;
  for (int d = frac_digits; d < 9; ++d) frac *= 10;
  const int64_t value = static_cast<int64_t>(whole * kNsPerSecond + frac);
  *ns = negative ? -value : value;
  return true;
}

TimestampNs UtcToUnixNs(int year, int month, int day, int hour, int minute, double second) {
  // Days from civil (Howard Hinnant's algorithm), exact for the proleptic Gregorian calendar.
  const int y = year - (month <= 2 ? 1 : 0);
  const int era = (y >= 0 ? y : y - 399) / 400;
  const int yoe = y - era * 400;
  const int mp = (month + 9) % 12;
  const int doy = (153 * mp + 2) / 5 + day - 1;
  const int doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  const int64_t days = static_cast<int64_t>(era) * 146097 + doe - 719468;
  const int64_t whole_s = days * 86400 + hour * 3600 + minute * 60;
  return whole_s * kNsPerSecond + SecondsToNs(second);
}

CivilTime UnixNsToUtc(TimestampNs t_ns) {
  const int64_t s = t_ns >= 0 ? t_ns / kNsPerSecond : (t_ns - kNsPerSecond + 1) / kNsPerSecond;
  const int64_t frac_ns = t_ns - s * kNsPerSecond;
  const int64_t days = s >= 0 ? s / 86400 : (s - 86399) / 86400;
  const int64_t sod = s - days * 86400;
  const int64_t z = days + 719468;
  const int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const int64_t doe = z - era * 146097;
  const int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const int64_t mp = (5 * doy + 2) / 153;
  const int d = static_cast<int>(doy - (153 * mp + 2) / 5 + 1);
  const int m = static_cast<int>(mp < 10 ? mp + 3 : mp - 9);
  const int y = static_cast<int>(yoe + era * 400 + (m <= 2 ? 1 : 0));
  return CivilTime{y, m, d, static_cast<int>(sod / 3600), static_cast<int>(sod % 3600 / 60),
          static_cast<double>(sod % 60) + static_cast<double>(frac_ns) * 1e-9};
}


}  // namespace orthofuse
