#pragma once

#include <string>
#include <string_view>

#include "gps_sync/gps_fix.h"
#include "gps_sync/gps_reader_options.h"
#include "gps_sync/nmea_sentence.h"

namespace orthofuse {

// Reads an NMEA 0183 log (one sentence per line, any talker: GP, GN, GL, GA, BD…).
//
// - GGA gives each fix: time of day, position, fix quality (0 = no fix: skipped), altitude.
//   alt_m is MSL + geoid separation, i.e. ellipsoidal (alt_ref kEllipsoid), when the
//   separation field is present; MSL (kMeanSeaLevel) when it is empty; NaN when the
//   altitude field is empty.
// - RMC (status A) gives the date. A GGA takes the date of the latest RMC before it (the
//   first RMC after it for GGAs before any RMC), moved by one day when the two times of day
//   are more than 12 h apart: that is the midnight rollover. Without any dated RMC, t_g_ns
//   is the time since 00:00 UTC of the (unknown) first day, counting a day up whenever the
//   time of day goes back by more than 12 h; the report carries a warning saying so.
// - GST (σ latitude, σ longitude, σ altitude, metres) of the same time of day gives
//   hacc_m = sqrt((σlat² + σlon²) / 2) (per-axis 1-sigma) and vacc_m = σalt. HDOP is not
//   turned into an accuracy: without the receiver's range error it has no unit.
// Checksums ("*hh") are verified; a wrong one is skipped with its line, a missing one too
// unless options.nmea_require_checksum is false. Other sentence types are ignored.
// Throws InputError when the file cannot be opened or gives no fix. Thread-safe.
GpsLog ReadNmeaLog(const std::string& path, const GpsReaderOptions& options);

// NmeaChecksum() is declared in gps_sync/nmea_sentence.h.

}  // namespace orthofuse
