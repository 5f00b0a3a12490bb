#pragma once

// The sending side of live telemetry, for `orthofuse stream` and tests: GPS fixes encoded as
// NMEA 0183 sentences or MAVLink packets (what a GPS receiver or an autopilot would send),
// and a UDP sender. The receiving side is telemetry_source.h.
//
//   TelemetryEncoder encoder(TelemetryEncoderOptions{TelemetryFormat::kMavlink});
//   UdpTelemetrySender sender("udp://127.0.0.1:14551");
//   for (const GpsFix& fix : fixes) sender.Send(encoder.Encode(fix));   // one datagram per fix

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/base/time.h"
#include "gps_sync/gps_fix.h"
#include "gps_sync/telemetry_decoder.h"

namespace orthofuse {

// How fixes are encoded. Plain data.
struct TelemetryEncoderOptions {
  TelemetryFormat format = TelemetryFormat::kNmea;  // kNmea or kMavlink (not kAuto)
  bool nmea_gst = true;   // NMEA: a $GPGST with the accuracies when the fix has both
  int mavlink_version = 2;  // 1 or 2 (v2: trailing zeros trimmed, as autopilots send)
  int sysid = 1;          // MAVLink system and component id of the simulated autopilot, 1..255
  int compid = 1;
  // MAVLink: the autopilot "booted" this long before the first fix; every position message
  // is timed from boot (time_boot_ms) and SYSTEM_TIME (boot -> UTC) is sent with the first
  // fix and then at least every system_time_period_s, as ArduPilot and PX4 do.
  double boot_lead_s = 30.0;
  double system_time_period_s = 1.0;
  bool mavlink_gps_raw = true;  // also GPS_RAW_INT (Unix time_usec, h_acc/v_acc) per fix

  // True when every field is in range; otherwise false with "field: why" in *reason.
  bool Check(std::string* reason) const;
};

// Fixes to bytes. Not thread-safe: one owner.
//
// NMEA: RMC + GGA (+ GST) per fix (FormatNmeaFix): the altitude as MSL with a geoid
// separation of 0, so a reader gets alt_m back. MAVLink: HEARTBEAT and SYSTEM_TIME (first
// fix, then once per system_time_period_s), then per fix GPS_RAW_INT (3D fix, Unix
// time_usec, hacc/vacc as h_acc/v_acc in mm, alt_m also as alt_ellipsoid) and
// GLOBAL_POSITION_INT (alt_m as alt in mm, rel_alt_m — or the height above the first fix —
// as relative_alt, velocity from the previous fix), each packet with its own sequence number.
class TelemetryEncoder {
 public:
  explicit TelemetryEncoder(const TelemetryEncoderOptions& options = TelemetryEncoderOptions());

  // The bytes of one fix (one datagram's worth). Fixes must come in time order.
  std::string Encode(const GpsFix& fix);

 private:
  std::string EncodeMavlink(const GpsFix& fix);
  void Packet(uint32_t msgid, const std::vector<uint8_t>& payload, std::string* out);

  TelemetryEncoderOptions options_;
  uint8_t seq_ = 0;
  std::optional<TimestampNs> boot_utc_ns_;
  TimestampNs last_system_time_ns_ = 0;
  std::optional<GpsFix> previous_;
  double first_alt_m_ = 0.0;
};

// Sends datagrams to one UDP address ("udp://HOST:PORT", IPv4 dotted HOST). Thread-safe
// (sendto on one socket). Sending to a port nobody listens on is not an error (UDP).
class UdpTelemetrySender {
 public:
  // Throws InputError naming `url` when it is not udp://IPv4:PORT or the socket fails.
  explicit UdpTelemetrySender(const std::string& url);
  ~UdpTelemetrySender();
  UdpTelemetrySender(const UdpTelemetrySender&) = delete;
  UdpTelemetrySender& operator=(const UdpTelemetrySender&) = delete;

  // Sends one datagram; false (and a warning once) when the system refuses it.
  bool Send(const std::string& bytes);

  int64_t datagrams() const { return datagrams_; }
  int64_t bytes() const { return bytes_; }

 private:
  std::string url_;
  int fd_ = -1;
  int64_t datagrams_ = 0, bytes_ = 0;
  bool warned_ = false;
};

}  // namespace orthofuse
