#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "core/base/time.h"
#include "gps_sync/gps_fix.h"
#include "gps_sync/mavlink.h"

namespace orthofuse {

// Which MAVLink message becomes a GpsFix.
enum class MavlinkFixSource {
  kGlobalPositionInt,  // the autopilot's fused position (every autopilot sends it, has rel alt)
  kGpsRawInt,          // the GPS receiver's own fix (its time_usec, h_acc/v_acc)
};

// How MavlinkGpsDecoder turns packets into fixes. Plain data.
struct MavlinkGpsOptions {
  MavlinkFixSource source = MavlinkFixSource::kGlobalPositionInt;  // message giving the fixes
  int sysid = 0;  // only packets of this MAVLink system id (1..255); 0 accepts any system
  // GLOBAL_POSITION_INT has no accuracy; the h_acc/v_acc of the latest GPS_RAW_INT of the same
  // system is attached when it is at most this old on the GPS clock, seconds (>= 0).
  double max_accuracy_age_s = 1.0;

  // True when every field is in range; otherwise false with "field: why" in *reason.
  bool Check(std::string* reason) const;
};

// What the decoder did with the packets it was given.
struct MavlinkGpsStats {
  int64_t fixes = 0;         // fixes produced
  int64_t untimed = 0;       // position messages dropped: no SYSTEM_TIME (boot→UTC) yet
  int64_t no_fix = 0;        // position messages without a position (fix_type < 2, 0/0, range)
  int64_t system_times = 0;  // SYSTEM_TIME messages with a Unix time
  int64_t heartbeats = 0;    // HEARTBEAT messages
};

// Turns verified MAVLink packets (MavlinkParser) into GpsFix on the UTC clock.
//
// - SYSTEM_TIME gives each system's boot→UTC offset: time_unix_usec − time_boot_ms (the
//   latest one is kept; a SYSTEM_TIME with time_unix_usec 0 — no GPS time yet — is ignored).
// - GLOBAL_POSITION_INT: t_g = offset + time_boot_ms; lat/lon 1e-7 deg; alt mm MSL
//   (kMeanSeaLevel); relative_alt → rel_alt_m.
// - GPS_RAW_INT: t_g = time_usec when it is Unix time (≥ 1e15 µs, i.e. after 2001-09-09),
//   else time_usec is since boot and the offset is applied; alt mm MSL; h_acc/v_acc (mm,
//   extension fields, 0 = unknown) → hacc_m/vacc_m. eph/epv are HDOP/VDOP × 100 (unitless in
//   common.xml) and, as for NMEA, are not turned into an accuracy.
// - Heights: when GPS_RAW_INT carries alt_ellipsoid (v2 extension, non-zero), fixes are
//   ellipsoidal (kEllipsoid): GPS_RAW_INT's own alt_ellipsoid, and GLOBAL_POSITION_INT's
//   MSL alt plus the receiver's geoid separation (alt_ellipsoid − alt of the latest
//   GPS_RAW_INT within max_accuracy_age_s). Otherwise MSL as sent (kMeanSeaLevel).
// A position message before any usable offset is dropped and counted (`untimed`).
// Not thread-safe: one owner.
class MavlinkGpsDecoder {
 public:
  explicit MavlinkGpsDecoder(const MavlinkGpsOptions& options = MavlinkGpsOptions());

  // Uses one packet; returns the fix it completes, if any.
  std::optional<GpsFix> Decode(const MavlinkPacket& packet);

  // The boot→UTC offset of a system, ns (UTC ns = offset + boot ns); nullopt before its
  // first SYSTEM_TIME with a Unix time.
  std::optional<DurationNs> BootToUtcNs(uint8_t sysid) const;

  const MavlinkGpsStats& stats() const { return stats_; }

 private:
  std::optional<GpsFix> FromGlobalPosition(const MavlinkPacket& p);
  std::optional<GpsFix> FromGpsRaw(const MavlinkPacket& p);

  struct RawAccuracy {
    TimestampNs t_g_ns = 0;
    double hacc_m = 0.0, vacc_m = 0.0;  // 0: unknown
    std::optional<double> geoid_separation_m;  // alt_ellipsoid - alt, when alt_ellipsoid is sent
  };

  MavlinkGpsOptions options_;
  std::map<uint8_t, DurationNs> boot_to_utc_ns_;
  std::map<uint8_t, RawAccuracy> last_raw_;
  MavlinkGpsStats stats_;
  int64_t packets_ = 0;
};

}  // namespace orthofuse
