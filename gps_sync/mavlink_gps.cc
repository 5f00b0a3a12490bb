#include "gps_sync/mavlink_gps.h"

#include <cmath>

namespace orthofuse {
namespace {

// time_usec at or above this is Unix time (2001-09-09), below it time since boot (31 years).
constexpr uint64_t kUnixThresholdUs = 1000000000000000ull;

bool ValidPosition(int32_t lat_e7, int32_t lon_e7) {
  if (lat_e7 == 0 && lon_e7 == 0) return false;  // autopilots send 0/0 before a position
  return std::abs(static_cast<int64_t>(lat_e7)) <= 900000000 &&
         std::abs(static_cast<int64_t>(lon_e7)) <= 1800000000;
}

GpsFix PositionFix(int32_t lat_e7, int32_t lon_e7, int32_t alt_mm) {
  GpsFix fix;
  fix.lat_deg = lat_e7 * 1e-7;
  fix.lon_deg = lon_e7 * 1e-7;
  fix.alt_m = alt_mm * 1e-3;
  fix.alt_ref = AltitudeReference::kMeanSeaLevel;
  return fix;
}

}  // namespace

bool MavlinkGpsOptions::Check(std::string* reason) const {
  if (sysid < 0 || sysid > 255) {
    *reason = "sysid: must be 0 (any) or 1..255, got " + std::to_string(sysid);
    return false;
  }
  if (!(max_accuracy_age_s >= 0.0) || !std::isfinite(max_accuracy_age_s)) {
    *reason = "max_accuracy_age_s: must be >= 0, got " + std::to_string(max_accuracy_age_s);
    return false;
  }
  return true;
}

MavlinkGpsDecoder::MavlinkGpsDecoder(const MavlinkGpsOptions& options) : options_(options) {}

std::optional<DurationNs> MavlinkGpsDecoder::BootToUtcNs(uint8_t sysid) const {
  const auto it = boot_to_utc_ns_.find(sysid);
  if (it == boot_to_utc_ns_.end()) return std::nullopt;
  return it->second;
}

std::optional<GpsFix> MavlinkGpsDecoder::Decode(const MavlinkPacket& packet) {
  ++packets_;
  if (options_.sysid != 0 && packet.sysid != options_.sysid) return std::nullopt;
  switch (packet.msgid) {
    case kMavlinkHeartbeat:
      if (UnpackHeartbeat(packet)) ++stats_.heartbeats;
      return std::nullopt;
    case kMavlinkSystemTime: {
      const auto st = UnpackSystemTime(packet);
      if (!st || st->time_unix_usec == 0) return std::nullopt;
      ++stats_.system_times;
      boot_to_utc_ns_[packet.sysid] = static_cast<DurationNs>(st->time_unix_usec) * 1000 -
                                      static_cast<DurationNs>(st->time_boot_ms) * 1000000;
      return std::nullopt;
    }
    case kMavlinkGlobalPositionInt: return FromGlobalPosition(packet);
    case kMavlinkGpsRawInt: return FromGpsRaw(packet);
    default: return std::nullopt;
  }
}

std::optional<GpsFix> MavlinkGpsDecoder::FromGlobalPosition(const MavlinkPacket& p) {
  if (options_.source != MavlinkFixSource::kGlobalPositionInt) return std::nullopt;
  const auto m = UnpackGlobalPositionInt(p);
  if (!m) return std::nullopt;
  if (!ValidPosition(m->lat, m->lon)) {
    ++stats_.no_fix;
    return std::nullopt;
  }
  const auto offset = BootToUtcNs(p.sysid);
  if (!offset) {
    ++stats_.untimed;
    return std::nullopt;
  }
  GpsFix fix = PositionFix(m->lat, m->lon, m->alt);
  fix.t_g_ns = *offset + static_cast<TimestampNs>(m->time_boot_ms) * 1000000;
  fix.rel_alt_m = m->relative_alt * 1e-3;
  const auto raw = last_raw_.find(p.sysid);
  if (raw != last_raw_.end() &&
      std::abs(NsToSeconds(fix.t_g_ns - raw->second.t_g_ns)) <= options_.max_accuracy_age_s) {
    if (raw->second.hacc_m > 0) fix.hacc_m = raw->second.hacc_m;
    if (raw->second.vacc_m > 0) fix.vacc_m = raw->second.vacc_m;
    if (raw->second.geoid_separation_m) {
      fix.alt_m += *raw->second.geoid_separation_m;
      fix.alt_ref = AltitudeReference::kEllipsoid;
    }
  }
  fix.source_line = packets_;
  ++stats_.fixes;
  return fix;
}

std::optional<GpsFix> MavlinkGpsDecoder::FromGpsRaw(const MavlinkPacket& p) {
  const auto m = UnpackGpsRawInt(p);
  if (!m) return std::nullopt;
  const bool as_fix = options_.source == MavlinkFixSource::kGpsRawInt;
  if (m->fix_type < 2 || !ValidPosition(m->lat, m->lon)) {
    if (as_fix) ++stats_.no_fix;
    return std::nullopt;
  }
  TimestampNs t_g_ns = 0;
  if (m->time_usec >= kUnixThresholdUs) {
    t_g_ns = static_cast<TimestampNs>(m->time_usec) * 1000;
  } else if (const auto offset = BootToUtcNs(p.sysid)) {
    t_g_ns = *offset + static_cast<TimestampNs>(m->time_usec) * 1000;
  } else {
    if (as_fix) ++stats_.untimed;
    return std::nullopt;
  }
  RawAccuracy raw{t_g_ns, m->h_acc * 1e-3, m->v_acc * 1e-3, std::nullopt};
  if (m->alt_ellipsoid != 0) raw.geoid_separation_m = (m->alt_ellipsoid - static_cast<double>(m->alt)) * 1e-3;
  last_raw_[p.sysid] = raw;
  if (!as_fix) return std::nullopt;
  GpsFix fix = PositionFix(m->lat, m->lon, m->alt);
  if (m->alt_ellipsoid != 0) {
    fix.alt_m = m->alt_ellipsoid * 1e-3;
    fix.alt_ref = AltitudeReference::kEllipsoid;
  }
  fix.t_g_ns = t_g_ns;
  if (m->h_acc > 0) fix.hacc_m = m->h_acc * 1e-3;
  if (m->v_acc > 0) fix.vacc_m = m->v_acc * 1e-3;
  fix.source_line = packets_;
  ++stats_.fixes;
  return fix;
}

}  // namespace orthofuse
