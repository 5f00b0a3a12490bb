#pragma once

// One NMEA 0183 sentence decoder, shared by the file reader (nmea_reader.h) and the stream
// parser (nmea_stream.h). Pure functions; thread-safe.

#include <string>
#include <string_view>

#include "core/base/time.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// The sentence types orthofuse uses; everything else is kOther (and ignored).
enum class NmeaType { kGga, kRmc, kGst, kOther };

// What one sentence says. Which fields are set depends on `type`.
struct NmeaSentence {
  NmeaType type = NmeaType::kOther;
  TimestampNs tod_ns = 0;  // GGA, RMC, GST: time of day, ns since 00:00 UTC
  // GGA: lat_deg, lon_deg, alt_m and alt_ref (see ReadNmeaLog for the altitude rule);
  // t_g_ns holds tod_ns until a date is known.
  GpsFix fix;
  bool rmc_dated = false;          // RMC: status A and a valid date
  TimestampNs rmc_day_start_ns = 0;  // RMC: 00:00 UTC of its date, ns since the epoch
  double gst_hacc_m = 0.0;  // GST: sqrt((σlat² + σlon²) / 2), metres
  double gst_vacc_m = 0.0;  // GST: σalt, metres
};

// Verifies the checksum of one line ("$GPGGA,...*hh", no line end) and decodes it. False
// with *reason (the words the readers report) when it must be skipped: not a sentence, bad
// or (when require_checksum) missing checksum, a malformed GGA/RMC/GST, a GGA without a fix.
// A void RMC (status V) is not an error: rmc_dated stays false.
bool DecodeNmeaSentence(std::string_view line, bool require_checksum, NmeaSentence* out,
                        std::string* reason);

// 00:00 UTC of the day a GGA at `gga_tod_ns` belongs to, given a dated RMC (its time of
// day and the start of its date): the RMC's day, moved by one day when the two times of
// day are more than 12 h apart (the midnight rollover).
TimestampNs NmeaDayOf(TimestampNs gga_tod_ns, TimestampNs rmc_tod_ns,
                      TimestampNs rmc_day_start_ns);

// The NMEA checksum of a sentence: XOR of the characters between '$' (exclusive) and '*'
// (exclusive, or the end), as two upper-case hex digits. Input may start with '$'.
std::string NmeaChecksum(std::string_view sentence);

}  // namespace orthofuse
