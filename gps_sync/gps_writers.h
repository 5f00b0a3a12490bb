#pragma once

#include <string>
#include <vector>

#include "core/base/time.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// Writers for the GPS formats orthofuse reads, so that simulated flights (and tests) produce
// the same files a drone would. Each writes the whole file and throws InputError naming the
// path when it cannot be written. Thread-safe for different paths.

// CSV: header `time,lat,lon,alt,hacc,vacc`; time in seconds on the GPS clock (9 decimals),
// lat/lon in degrees (9 decimals, ~0.1 mm), alt in metres; hacc/vacc empty when unknown.
void WriteGpsCsv(const std::string& path, const std::vector<GpsFix>& fixes);

// NMEA 0183: a $GPRMC and a $GPGGA sentence per fix, with checksums. t_g_ns must be Unix
// time (UTC). The altitude is written as MSL with a geoid separation of 0, so a reader gets
// back alt_m as the ellipsoidal height. HDOP is written as hacc/5 m (or 1.0 when unknown),
// an informal convention only.
void WriteNmea(const std::string& path, const std::vector<GpsFix>& fixes);

// The sentences WriteNmea writes for one fix ("$GPRMC...*hh\r\n$GPGGA...*hh\r\n"), plus,
// when `with_gst` and the fix has both accuracies, a $GPGST with σlat = σlon = hacc_m and
// σalt = vacc_m (so ReadNmeaLog and NmeaStreamParser give the accuracies back). For
// streaming NMEA (`orthofuse stream`) and tests. Thread-safe.
std::string FormatNmeaFix(const GpsFix& fix, bool with_gst);

// DJI SRT, in the Mavic 2 style: one subtitle block per fix, the block's start time on the
// video clock (`fix.t_g_ns - t_vg_ns - video_start_ns`; fixes before the video starts are
// not written, nor those after `video_end_ns`, as a drone writes subtitles only while it
// records), the date-time line
// from t_g_ns (UTC), `[latitude : ..] [longtitude : ..] [altitude: ..]` (DJI's spelling).
void WriteDjiSrt(const std::string& path, const std::vector<GpsFix>& fixes, DurationNs t_vg_ns,
                 TimestampNs video_start_ns, TimestampNs video_end_ns);

// The NMEA checksum of the text between '$' and '*': XOR of all bytes, as two hex digits.
std::string NmeaChecksum(const std::string& body);

}  // namespace orthofuse
