#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "gps_sync/gps_fix.h"
#include "gps_sync/gps_reader_options.h"

namespace orthofuse {

// GoPro's GPMF telemetry (the `gpmd` track of HERO5+ MP4s), GPS streams only. GPMF is a
// big-endian KLV format: a 4-byte FourCC key, a 1-byte type character, a 1-byte struct size
// and a 2-byte repeat count, then struct size x repeat bytes of value padded to 4 bytes.
// Type 0 marks a container of nested KLVs (DEVC devices hold STRM streams). Inside a
// stream, SCAL (divisors, one per field or one for all) and TYPE (the field types of a
// '?' complex struct, "f[8]" arrays allowed) apply to the data KLV that follows.
//
// GPS keys read:
//   GPS5  lat, lon (deg), alt (m, WGS 84 per GoPro's documentation), 2D, 3D speed (m/s) as
//         int32 / SCAL; one GPSU (UTC "yymmddhhmmss.sss"), GPSF (fix: 0 none, 2 2D, 3 3D)
//         and GPSP (DOP x 100) per payload; sample k of n is at GPSU + k x spacing.
//   GPS9  lat, lon, alt, 2D, 3D speed, days since 2000-01-01, seconds since midnight, DOP,
//         fix per sample (TYPE "lllllllSS"), each sample timed by its own date and time.
// GPSA (altitude reference, FourCC; "MSLV" = mean sea level, newer cameras) makes the
// altitudes MSL; without it they are WGS 84 ellipsoidal. Samples without a lock (fix < 2)
// or with DOP above kMaxGpmfDop are skipped. TSMP, STMP and UNIT are read and ignored (the
// MP4 sample times are the clock).
//
// Video clock: a payload is one MP4 sample of the gpmd track; its samples are spread evenly
// over the payload's duration: t_v = payload PTS + k x duration / n.
//
// Bad input never crashes: every read is bounds-checked; a KLV whose size runs past its
// container, an unknown type, a struct size that does not fit its type, or a bad GPSU is
// skipped and reported with its byte offset (InputLocation::byte_offset, in the file when
// the payload's file position is known, else in the payload). Thread-safe (no state).

// DOP above which a GPMF GPS sample is skipped (GoPro: "under 5 is good").
constexpr double kMaxGpmfDop = 10.0;

// One payload of a gpmd track.
struct GpmfPayload {
  std::vector<uint8_t> bytes;   // the GPMF KLV data of one MP4 sample
  TimestampNs t_v_ns = 0;       // its presentation time on the video clock, ns
  DurationNs duration_ns = 0;   // its duration, ns; 0 unknown (then 1 s, GoPro's rate)
  int64_t file_offset = -1;     // its byte position in the file; -1 unknown
};

// One decoded GPS sample, before the reader's choices (for tests and tools).
struct GpmfGpsSample {
  TimestampNs t_g_ns = 0;      // UTC, ns since the Unix epoch
  TimestampNs t_v_ns = 0;      // video clock, ns
  double lat_deg = 0.0, lon_deg = 0.0, alt_m = 0.0;
  double speed_2d_mps = 0.0, speed_3d_mps = 0.0;
  double dop = 0.0;            // dilution of precision (GPSP / 100); 0 unknown
  int fix = -1;                // 0 none, 2 2D, 3 3D; -1 not reported
  bool altitude_msl = false;   // the stream's GPSA is "MSLV" (mean sea level), else WGS 84
  std::string key;             // "GPS5" or "GPS9"
  int64_t byte_offset = 0;     // of its KLV
};

// Decodes every GPS sample of one payload; problems go to *report (skipped KLVs with their
// byte offsets). Samples of a GPS5 stream without GPSU are reported and dropped.
std::vector<GpmfGpsSample> ParseGpmfGps(const GpmfPayload& payload, InputReport* report);

// Reads the GPS fixes of a whole gpmd track (payloads in any order) into a GpsLog of format
// "gpmf": t_g from GPSU / GPS9 time, t_v_ns from the payload times, alt_ref kEllipsoid
// (kMeanSeaLevel under GPSA "MSLV").
// `name` is the file for messages. Throws InputError when no sample is usable.
GpsLog ReadGpmfPayloads(const std::vector<GpmfPayload>& payloads, const std::string& name,
                        const GpsReaderOptions& options);

}  // namespace orthofuse
