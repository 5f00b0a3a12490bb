#pragma once

#include <string>

#include "core/base/config.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// Which clock a DJI SRT fix's t_g_ns is taken from.
enum class SrtClock {
  kDateTime,  // the block's date-time line (local wall-clock time, see local_utc_offset_min)
  kSubtitle,  // the subtitle start time (video clock, ns since the start of the video)
};

// Which height DJI logs (SRT, photo XMP) report as GpsFix::alt_m.
enum class DjiAltitude {
  kAbsolute,  // GPS/barometric altitude above mean sea level, falling back to relative
  kRelative,  // height above the take-off point, falling back to absolute
};

// Options shared by every GPS log reader (csv_gps_reader.h, nmea_reader.h, srt_reader.h,
// gpx_reader.h, exif_gps_reader.h, gps_log.h). Plain data; a const instance may be shared
// between threads. Filled from the `gps` section of the configuration by
// LoadGpsReaderOptions().
struct GpsReaderOptions {
  // NMEA: accept sentences that carry no "*hh" checksum. A sentence with a wrong checksum
  // is always skipped.
  bool nmea_require_checksum = true;
  // DJI SRT: "datetime" or "subtitle" (see SrtClock). With "datetime", a file without any
  // date-time line falls back to subtitle times and says so in the report.
  SrtClock srt_clock = SrtClock::kDateTime;
  // DJI SRT date-time lines and EXIF DateTimeOriginal (without OffsetTimeOriginal) are local
  // wall-clock times without a zone; this is that zone's offset from UTC, minutes
  // (-840..840, e.g. 120 for UTC+2). t_g = local time - offset. 0 takes them as UTC.
  int local_utc_offset_min = 0;
  // DJI SRT and photo XMP: "absolute" or "relative" (see DjiAltitude).
  DjiAltitude dji_altitude = DjiAltitude::kAbsolute;
  // CSV: what the `alt` column is measured from: "ellipsoid", "msl", "relative", "unknown"
  // (the CSV format cannot say).
  AltitudeReference csv_alt_ref = AltitudeReference::kUnknown;
  // Fixes reporting a horizontal accuracy (CSV hacc, NMEA GST) worse than this are skipped,
  // metres, > 0. Fixes without an accuracy are kept.
  double max_hacc_m = 50.0;

  // True when every field is in range; otherwise false and *reason starts with the field's
  // name and ": " ("max_hacc_m: must be > 0, got -1").
  bool Check(std::string* reason) const;
};

// Reads every field of GpsReaderOptions from `section` (keys named as the fields; enums as
// the strings listed above), then validates. Throws InputError naming the file, line and
// key of a bad value. Fields whose key is absent keep their value in *options.
void LoadGpsReaderOptions(const ConfigNode& section, GpsReaderOptions* options);

// The configuration spelling of each value: "datetime"/"subtitle", "absolute"/"relative".
const char* ToString(SrtClock clock);
const char* ToString(DjiAltitude altitude);

}  // namespace orthofuse
