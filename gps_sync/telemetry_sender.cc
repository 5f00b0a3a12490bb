#include "gps_sync/telemetry_sender.h"

#include <arpa/inet.h>
#include <glog/logging.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_writers.h"
#include "gps_sync/mavlink.h"
#include "gps_sync/telemetry_source.h"

namespace orthofuse {
namespace {

template <typename T>
T Clamp(double v) {
  const double lo = static_cast<double>(std::numeric_limits<T>::min());
  const double hi = static_cast<double>(std::numeric_limits<T>::max());
  if (!std::isfinite(v)) return 0;
  return static_cast<T>(std::llround(std::min(hi, std::max(lo, v))));
}

}  // namespace

bool TelemetryEncoderOptions::Check(std::string* reason) const {
  auto fail = [&](const std::string& text) {
    *reason = text;
    return false;
  };
  if (format == TelemetryFormat::kAuto) return fail("format: must be nmea or mavlink");
  if (mavlink_version != 1 && mavlink_version != 2) return fail("mavlink_version: must be 1 or 2");
  if (sysid < 1 || sysid > 255) return fail("sysid: must be 1..255");
  if (compid < 0 || compid > 255) return fail("compid: must be 0..255");
  if (!(boot_lead_s >= 0.0) || boot_lead_s > 86400 * 40.0) return fail("boot_lead_s: must be 0..3456000");
  if (!(system_time_period_s > 0.0)) return fail("system_time_period_s: must be > 0");
  return true;
}

TelemetryEncoder::TelemetryEncoder(const TelemetryEncoderOptions& options) : options_(options) {
  std::string why;
  CHECK(options_.Check(&why)) << "TelemetryEncoderOptions: " << why;
}

std::string TelemetryEncoder::Encode(const GpsFix& fix) {
  if (options_.format == TelemetryFormat::kNmea) return FormatNmeaFix(fix, options_.nmea_gst);
  return EncodeMavlink(fix);
}

void TelemetryEncoder::Packet(uint32_t msgid, const std::vector<uint8_t>& payload,
                              std::string* out) {
  const std::vector<uint8_t> bytes =
      EncodeMavlinkPacket(options_.mavlink_version, seq_++, static_cast<uint8_t>(options_.sysid),
                          static_cast<uint8_t>(options_.compid), msgid, payload);
  out->append(bytes.begin(), bytes.end());
}

std::string TelemetryEncoder::EncodeMavlink(const GpsFix& fix) {
  std::string out;
  if (!boot_utc_ns_) {
    boot_utc_ns_ = fix.t_g_ns - SecondsToNs(options_.boot_lead_s);
    first_alt_m_ = std::isfinite(fix.alt_m) ? fix.alt_m : 0.0;
  }
  const TimestampNs boot_ns = std::max<TimestampNs>(0, fix.t_g_ns - *boot_utc_ns_);
  const uint32_t boot_ms = static_cast<uint32_t>(boot_ns / 1000000);
  if (previous_ == std::nullopt ||
      fix.t_g_ns - last_system_time_ns_ >= SecondsToNs(options_.system_time_period_s)) {
    last_system_time_ns_ = fix.t_g_ns;
    MavlinkHeartbeat hb;
    hb.type = 2;        // MAV_TYPE_QUADROTOR
    hb.autopilot = 3;   // MAV_AUTOPILOT_ARDUPILOTMEGA
    hb.base_mode = 128 | 1;  // armed, custom mode
    hb.system_status = 4;    // MAV_STATE_ACTIVE
    Packet(kMavlinkHeartbeat, PackHeartbeat(hb), &out);
    // SYSTEM_TIME at the fix's own instant: boot -> UTC exact to the ms of time_boot_ms.
    MavlinkSystemTime st;
    st.time_boot_ms = boot_ms;
    st.time_unix_usec = static_cast<uint64_t>(*boot_utc_ns_ / 1000) + static_cast<uint64_t>(boot_ms) * 1000;
    Packet(kMavlinkSystemTime, PackSystemTime(st), &out);
  }
  const double alt_m = std::isfinite(fix.alt_m) ? fix.alt_m : 0.0;
  MavlinkGlobalPositionInt g;
  g.time_boot_ms = boot_ms;
  g.lat = Clamp<int32_t>(fix.lat_deg * 1e7);
  g.lon = Clamp<int32_t>(fix.lon_deg * 1e7);
  g.alt = Clamp<int32_t>(alt_m * 1e3);
  g.relative_alt = Clamp<int32_t>((fix.rel_alt_m ? *fix.rel_alt_m : alt_m - first_alt_m_) * 1e3);
  if (previous_ && fix.t_g_ns > previous_->t_g_ns) {
    const LocalEnu enu(Geodetic{previous_->lat_deg, previous_->lon_deg, 0.0});
    const Eigen::Vector3d d = enu.Forward(Geodetic{fix.lat_deg, fix.lon_deg, 0.0});
    const double dt = NsToSeconds(fix.t_g_ns - previous_->t_g_ns);
    const double prev_alt = std::isfinite(previous_->alt_m) ? previous_->alt_m : alt_m;
    g.vx = Clamp<int16_t>(d.y() / dt * 100.0);  // cm/s north
    g.vy = Clamp<int16_t>(d.x() / dt * 100.0);  // cm/s east
    g.vz = Clamp<int16_t>(-(alt_m - prev_alt) / dt * 100.0);  // cm/s down
    double hdg = std::atan2(d.x(), d.y()) * 180.0 / M_PI;
    if (hdg < 0) hdg += 360.0;
    g.hdg = static_cast<uint16_t>(std::lround(hdg * 100.0) % 36000);
  }
  // GPS_RAW_INT first, so that the position message of the same instant finds its accuracy.
  if (options_.mavlink_gps_raw) {
    MavlinkGpsRawInt r;
    r.time_usec = static_cast<uint64_t>(fix.t_g_ns / 1000);
    r.lat = g.lat;
    r.lon = g.lon;
    r.alt = g.alt;
    r.alt_ellipsoid = g.alt;
    r.fix_type = 3;
    r.satellites_visible = 12;
    r.eph = fix.hacc_m ? Clamp<uint16_t>(std::max(50.0, *fix.hacc_m / 5.0 * 100.0)) : 100;
    r.epv = fix.vacc_m ? Clamp<uint16_t>(std::max(50.0, *fix.vacc_m / 5.0 * 100.0)) : 100;
    if (fix.hacc_m) r.h_acc = Clamp<uint32_t>(*fix.hacc_m * 1e3);
    if (fix.vacc_m) r.v_acc = Clamp<uint32_t>(*fix.vacc_m * 1e3);
    Packet(kMavlinkGpsRawInt, PackGpsRawInt(r), &out);
  }
  Packet(kMavlinkGlobalPositionInt, PackGlobalPositionInt(g), &out);
  previous_ = fix;
  return out;
}

UdpTelemetrySender::UdpTelemetrySender(const std::string& url) : url_(url) {
  const TelemetryUrl parsed = ParseTelemetryUrl(url);
  if (parsed.scheme != "udp") throw InputError(url, "the stream sends telemetry over udp:// only");
  if (parsed.port == 0) throw InputError(url, "needs a port to send to");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(parsed.port));
  if (::inet_pton(AF_INET, parsed.host.c_str(), &addr.sin_addr) != 1) {
    throw InputError(url, "UDP host '" + parsed.host + "' is not an IPv4 address (e.g. 127.0.0.1)");
  }
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw InputError(url, std::string("socket: ") + std::strerror(errno));
  // connect() fixes the destination; sends to a closed port then fail with ECONNREFUSED
  // only on the next send, which Send() treats as "nobody listens yet".
  if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd_);
    throw InputError(url, "cannot address " + parsed.host + ":" + std::to_string(parsed.port) + ": " + why);
  }
}

UdpTelemetrySender::~UdpTelemetrySender() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpTelemetrySender::Send(const std::string& bytes) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    if (::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(bytes.size())) {
      ++datagrams_;
      bytes_ += static_cast<int64_t>(bytes.size());
      return true;
    }
    if (errno != ECONNREFUSED) break;  // an ICMP from an earlier datagram: retry once
  }
  if (errno == ECONNREFUSED) return false;  // nobody listens (yet): UDP goes on
  if (!warned_) LOG(WARNING) << url_ << ": send failed: " << std::strerror(errno);
  warned_ = true;
  return false;
}

}  // namespace orthofuse
