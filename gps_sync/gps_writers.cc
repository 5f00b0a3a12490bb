#include "gps_sync/gps_writers.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "core/base/input_error.h"

namespace orthofuse {
namespace {

std::ofstream OpenOrThrow(const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path, "cannot open for writing");
  return out;
}

void CloseOrThrow(std::ofstream* out, const std::string& path) {
  out->close();
  if (!*out) throw InputError(path, "write failed (disk full?)");
}

// ddmm.mmmmmm (lat) or dddmm.mmmmmm (lon) and the hemisphere letter.
std::string NmeaAngle(double deg, bool is_lat) {
  const char hemi = is_lat ? (deg >= 0 ? 'N' : 'S') : (deg >= 0 ? 'E' : 'W');
  deg = std::fabs(deg);
  int whole = static_cast<int>(deg);
  double minutes = (deg - whole) * 60.0;
  if (minutes >= 59.9999995) minutes = 0.0, ++whole;  // would print as 60.000000
  char buf[32];
  std::snprintf(buf, sizeof(buf), is_lat ? "%02d%09.6f,%c" : "%03d%09.6f,%c", whole, minutes,
                hemi);
  return buf;
}

std::string Sentence(const std::string& body) { return "$" + body + "*" + NmeaChecksum(body); }

}  // namespace

std::string NmeaChecksum(const std::string& body) {
  unsigned char x = 0;
  for (const char c : body) x ^= static_cast<unsigned char>(c);
  char buf[3];
  std::snprintf(buf, sizeof(buf), "%02X", x);
  return buf;
}

void WriteGpsCsv(const std::string& path, const std::vector<GpsFix>& fixes) {
  std::ofstream out = OpenOrThrow(path);
  out << "time,lat,lon,alt,hacc,vacc\n";
  char buf[160];
  for (const GpsFix& f : fixes) {
    std::snprintf(buf, sizeof(buf), ",%.9f,%.9f,%.4f,", f.lat_deg, f.lon_deg, f.alt_m);
    out << FormatSeconds(f.t_g_ns) << buf;
    if (f.hacc_m) out << *f.hacc_m;
    out << ",";
    if (f.vacc_m) out << *f.vacc_m;
    out << "\n";
  }
  CloseOrThrow(&out, path);
}

std::string FormatNmeaFix(const GpsFix& f, bool with_gst) {
  char buf[256];
  // Rounded to the millisecond first, so that 59.9996 s prints as the next minute's 00.000
  // rather than as "60.000".
  const TimestampNs ms = f.t_g_ns >= 0 ? (f.t_g_ns + 500000) / 1000000 : -((-f.t_g_ns + 500000) / 1000000);
  const CivilTime c = UnixNsToUtc(ms * 1000000);
  char hms[16];
  std::snprintf(hms, sizeof(hms), "%02d%02d%06.3f", c.hour, c.minute, c.second);
  const std::string lat = NmeaAngle(f.lat_deg, true);
  const std::string lon = NmeaAngle(f.lon_deg, false);
  std::snprintf(buf, sizeof(buf), "GPRMC,%s,A,%s,%s,0.0,0.0,%02d%02d%02d,,,A", hms, lat.c_str(),
                lon.c_str(), c.day, c.month, c.year % 100);
  std::string out = Sentence(buf) + "\r\n";
  const double hdop = f.hacc_m ? std::max(0.5, *f.hacc_m / 5.0) : 1.0;
  std::snprintf(buf, sizeof(buf), "GPGGA,%s,%s,%s,1,12,%.1f,%.3f,M,0.0,M,,", hms, lat.c_str(),
                lon.c_str(), hdop, f.alt_m);
  out += Sentence(buf) + "\r\n";
  if (with_gst && f.hacc_m && f.vacc_m) {
    // σlat = σlon = hacc, so that a reader's sqrt((σlat² + σlon²) / 2) gives hacc back.
    std::snprintf(buf, sizeof(buf), "GPGST,%s,,,,,%.3f,%.3f,%.3f", hms, *f.hacc_m, *f.hacc_m,
                  *f.vacc_m);
    out += Sentence(buf) + "\r\n";
  }
  return out;
}

void WriteNmea(const std::string& path, const std::vector<GpsFix>& fixes) {
  std::ofstream out = OpenOrThrow(path);
  for (const GpsFix& f : fixes) out << FormatNmeaFix(f, /*with_gst=*/false);
  CloseOrThrow(&out, path);
}

void WriteDjiSrt(const std::string& path, const std::vector<GpsFix>& fixes, DurationNs t_vg_ns,
                 TimestampNs video_start_ns, TimestampNs video_end_ns) {
  std::ofstream out = OpenOrThrow(path);
  auto stamp = [](DurationNs ns, char* buf, size_t n) {
    const int64_t ms = std::max<int64_t>(0, ns / 1000000);
    std::snprintf(buf, n, "%02lld:%02lld:%02lld,%03lld", static_cast<long long>(ms / 3600000),
                  static_cast<long long>(ms / 60000 % 60), static_cast<long long>(ms / 1000 % 60),
                  static_cast<long long>(ms % 1000));
  };
  size_t block = 0;
  for (size_t i = 0; i < fixes.size(); ++i) {
    const GpsFix& f = fixes[i];
    const DurationNs start = f.t_g_ns - t_vg_ns - video_start_ns;
    if (start < 0 || start > video_end_ns - video_start_ns) continue;  // only while recording
    ++block;
    const DurationNs end = i + 1 < fixes.size() ? fixes[i + 1].t_g_ns - t_vg_ns - video_start_ns
                                                : start + 200000000;
    char a[32], b[32];
    stamp(start, a, sizeof(a));
    stamp(end, b, sizeof(b));
    const CivilTime c = UnixNsToUtc(f.t_g_ns);
    const int us = static_cast<int>(std::lround((c.second - std::floor(c.second)) * 1e6)) % 1000000;
    char line[640];
    std::snprintf(line, sizeof(line),
                  "%zu\n%s --> %s\n<font size=\"36\">FrameCnt : %zu, DiffTime : %lldms\n"
                  "%04d-%02d-%02d %02d:%02d:%02d,%03d,%03d\n"
                  "[iso : 100] [shutter : 1/1000.0] [fnum : 280] [ev : 0] [latitude : %.6f] "
                  "[longtitude : %.6f] [altitude: %.6f] </font>\n\n",
                  block, a, b, block, static_cast<long long>((end - start) / 1000000), c.year,
                  c.month, c.day, c.hour, c.minute, static_cast<int>(std::floor(c.second)),
                  us / 1000, us % 1000, f.lat_deg, f.lon_deg, f.alt_m);
    out << line;
  }
  CloseOrThrow(&out, path);
}

}  // namespace orthofuse
