#include "gps_sync/mavlink.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace orthofuse {
namespace {

// Per message: CRC_EXTRA, the base payload length (what v1 carries: fields without the
// extensions) and the full length with every extension orthofuse knows. From
// mavlink/c_library_v2 common/mavlink_msg_{heartbeat,system_time,gps_raw_int,
// global_position_int}.h (MAVLINK_MSG_ID_*_CRC, *_MIN_LEN, *_LEN; GPS_RAW_INT's LEN is 52
// since the `yaw` extension).
struct MessageInfo {
  uint32_t msgid;
  uint8_t crc_extra;
  size_t min_len;
  size_t max_len;
};
constexpr MessageInfo kMessages[] = {
    {kMavlinkHeartbeat, 50, 9, 9},
    {kMavlinkSystemTime, 137, 12, 12},
    {kMavlinkGpsRawInt, 24, 30, 52},
    {kMavlinkGlobalPositionInt, 104, 28, 28},
};

const MessageInfo* Find(uint32_t msgid) {
  for (const MessageInfo& m : kMessages) {
    if (m.msgid == msgid) return &m;
  }
  return nullptr;
}

constexpr size_t kV1Header = 6;   // stx len seq sysid compid msgid
constexpr size_t kV2Header = 10;  // stx len incompat compat seq sysid compid msgid×3

// Little-endian field access on a payload buffer.
template <typename T>
void Put(std::vector<uint8_t>* buf, size_t offset, T value) {
  using U = std::make_unsigned_t<T>;
  U u;
  std::memcpy(&u, &value, sizeof(T));
  for (size_t i = 0; i < sizeof(T); ++i) (*buf)[offset + i] = static_cast<uint8_t>(u >> (8 * i));
}

template <typename T>
T Get(const std::vector<uint8_t>& buf, size_t offset) {
  using U = std::make_unsigned_t<T>;
  U u = 0;
  for (size_t i = 0; i < sizeof(T); ++i) u |= static_cast<U>(static_cast<U>(buf[offset + i]) << (8 * i));
  T value;
  std::memcpy(&value, &u, sizeof(T));
  return value;
}

bool Usable(const MavlinkPacket& p, uint32_t msgid) {
  return p.msgid == msgid && p.payload.size() >= MavlinkMaxPayload(msgid);
}

}  // namespace

std::optional<uint8_t> MavlinkCrcExtra(uint32_t msgid) {
  const MessageInfo* m = Find(msgid);
  if (m == nullptr) return std::nullopt;
  return m->crc_extra;
}

size_t MavlinkMaxPayload(uint32_t msgid) {
  const MessageInfo* m = Find(msgid);
  return m == nullptr ? 0 : m->max_len;
}

uint16_t MavlinkCrc(const uint8_t* data, size_t size, uint16_t crc) {
  for (size_t i = 0; i < size; ++i) {
    uint8_t tmp = data[i] ^ static_cast<uint8_t>(crc & 0xFF);
    tmp ^= static_cast<uint8_t>(tmp << 4);
    crc = static_cast<uint16_t>((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4));
  }
  return crc;
}

void MavlinkParser::Feed(const uint8_t* data, size_t size) {
  stats_.bytes += static_cast<int64_t>(size);
  buffer_.insert(buffer_.end(), data, data + size);
  while (!buffer_.empty() && ParseOne()) {
  }
}

void MavlinkParser::EndOfDatagram() {
  if (!buffer_.empty()) {
    ++stats_.truncated;
    const bool v2 = buffer_[0] == kMavlinkStxV2;
    std::string what = "truncated: MAVLink v" + std::string(v2 ? "2" : "1") + " packet cut after " +
                       std::to_string(buffer_.size()) + " bytes";
    if (buffer_.size() >= 2) {
      const size_t header = v2 ? kV2Header : kV1Header;
      const size_t sig = v2 && buffer_.size() > 2 && (buffer_[2] & kMavlinkIncompatSigned)
                             ? kMavlinkSignatureSize : 0;
      what += " of " + std::to_string(header + buffer_[1] + 2 + sig);
    }
    Issue(what + "; bytes " + HexBytes(buffer_.data(), buffer_.size()));
    buffer_.clear();
  }
}

std::vector<std::string> MavlinkParser::TakeIssues() {
  std::vector<std::string> out;
  out.swap(issues_);
  return out;
}

void MavlinkParser::Issue(std::string text) {
  if (issues_.size() < kMaxIssues) issues_.push_back(std::move(text));
}

std::string HexBytes(const uint8_t* data, size_t size, size_t max_bytes) {
  static const char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (size_t i = 0; i < size && i < max_bytes; ++i) {
    if (i > 0) out.push_back(' ');
    out.push_back(kHex[data[i] >> 4]);
    out.push_back(kHex[data[i] & 15]);
  }
  if (size > max_bytes) out += " ...";
  return out;
}

std::optional<MavlinkPacket> MavlinkParser::Next() {
  if (ready_.empty()) return std::nullopt;
  MavlinkPacket p = std::move(ready_.front());
  ready_.pop_front();
  return p;
}

void MavlinkParser::DropFront(size_t n) {
  buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(n));
}

bool MavlinkParser::ParseOne() {
  // Skip to the next start byte.
  const auto stx = std::find_if(buffer_.begin(), buffer_.end(), [](uint8_t b) {
    return b == kMavlinkStxV1 || b == kMavlinkStxV2;
  });
  const size_t junk = static_cast<size_t>(stx - buffer_.begin());
  if (junk > 0) {
    stats_.junk_bytes += static_cast<int64_t>(junk);
    DropFront(junk);
  }
  if (buffer_.size() < 2) return false;
  const bool v2 = buffer_[0] == kMavlinkStxV2;
  const size_t header = v2 ? kV2Header : kV1Header;
  if (buffer_.size() < header) return false;
  const size_t len = buffer_[1];
  const uint8_t incompat = v2 ? buffer_[2] : 0;
  if ((incompat & ~kMavlinkIncompatSigned) != 0) {
    // A flag this parser does not understand: the spec says drop. Resync after the STX.
    ++stats_.junk_bytes;
    DropFront(1);
    return true;
  }
  const size_t sig = (incompat & kMavlinkIncompatSigned) ? kMavlinkSignatureSize : 0;
  const size_t total = header + len + 2 + sig;
  if (buffer_.size() < total) return false;
  const uint32_t msgid = v2 ? buffer_[7] | (buffer_[8] << 8) | (static_cast<uint32_t>(buffer_[9]) << 16)
                            : buffer_[5];
  const MessageInfo* info = Find(msgid);
  if (info == nullptr) {
    // Its CRC cannot be checked. Trust its length (as routers do) when a start byte or the
    // end of the data follows it; otherwise it is more likely junk with a false STX.
    if (buffer_.size() > total && buffer_[total] != kMavlinkStxV1 &&
        buffer_[total] != kMavlinkStxV2) {
      ++stats_.junk_bytes;
      DropFront(1);
      return true;
    }
    ++stats_.unknown;
    DropFront(total);
    return true;
  }
  uint16_t crc = MavlinkCrc(buffer_.data() + 1, header - 1 + len);
  crc = MavlinkCrc(&info->crc_extra, 1, crc);
  const uint16_t given = buffer_[header + len] | (buffer_[header + len + 1] << 8);
  if (crc != given) {
    ++stats_.bad_crc;
    char text[160];
    std::snprintf(text, sizeof(text),
                  "bad CRC: MAVLink v%d seq %u sysid %u compid %u msgid %u len %zu, CRC 0x%04X on "
                  "the wire, 0x%04X computed; bytes ",
                  v2 ? 2 : 1, buffer_[v2 ? 4 : 2], buffer_[v2 ? 5 : 3], buffer_[v2 ? 6 : 4],
                  static_cast<unsigned>(msgid), len, given, crc);
    Issue(text + HexBytes(buffer_.data(), total));
    DropFront(1);  // resynchronise on the next STX, possibly inside this candidate
    return true;
  }
  MavlinkPacket p;
  p.version = v2 ? 2 : 1;
  p.incompat_flags = incompat;
  p.compat_flags = v2 ? buffer_[3] : 0;
  p.seq = buffer_[v2 ? 4 : 2];
  p.sysid = buffer_[v2 ? 5 : 3];
  p.compid = buffer_[v2 ? 6 : 4];
  p.msgid = msgid;
  p.is_signed = sig > 0;
  p.wire_payload_len = len;
  p.payload.assign(buffer_.begin() + static_cast<std::ptrdiff_t>(header),
                   buffer_.begin() + static_cast<std::ptrdiff_t>(header + len));
  if (p.payload.size() < info->max_len) p.payload.resize(info->max_len, 0);
  ++stats_.good;
  if (p.is_signed) ++stats_.signed_packets;
  ready_.push_back(std::move(p));
  DropFront(total);
  return true;
}

std::vector<uint8_t> EncodeMavlinkPacket(int version, uint8_t seq, uint8_t sysid,
                                         uint8_t compid, uint32_t msgid,
                                         const std::vector<uint8_t>& payload, bool sign) {
  const MessageInfo* info = Find(msgid);
  if (info == nullptr) {
    throw std::invalid_argument("EncodeMavlinkPacket: no CRC_EXTRA for message id " +
                                std::to_string(msgid));
  }
  if (version != 1 && version != 2) throw std::invalid_argument("MAVLink version must be 1 or 2");
  if (version == 1 && (msgid > 255 || sign)) {
    throw std::invalid_argument("MAVLink v1 carries neither ids above 255 nor signatures");
  }
  size_t len = std::min<size_t>(payload.size(), 255);
  if (version == 1) len = std::min(len, info->min_len);  // v1 carries no extension fields
  if (version == 2) {
    while (len > 1 && payload[len - 1] == 0) --len;  // trailing-zero trimming
  }
  std::vector<uint8_t> out;
  if (version == 1) {
    out = {kMavlinkStxV1, static_cast<uint8_t>(len), seq, sysid, compid,
           static_cast<uint8_t>(msgid)};
  } else {
    out = {kMavlinkStxV2, static_cast<uint8_t>(len),
           static_cast<uint8_t>(sign ? kMavlinkIncompatSigned : 0), 0, seq, sysid, compid,
           static_cast<uint8_t>(msgid), static_cast<uint8_t>(msgid >> 8),
           static_cast<uint8_t>(msgid >> 16)};
  }
  out.insert(out.end(), payload.begin(), payload.begin() + static_cast<std::ptrdiff_t>(len));
  uint16_t crc = MavlinkCrc(out.data() + 1, out.size() - 1);
  crc = MavlinkCrc(&info->crc_extra, 1, crc);
  out.push_back(static_cast<uint8_t>(crc & 0xFF));
  out.push_back(static_cast<uint8_t>(crc >> 8));
  if (sign) {
    const uint8_t link_id = 0;
    out.push_back(link_id);
    for (int i = 0; i < 6; ++i) out.push_back(static_cast<uint8_t>(seq + i));  // timestamp
    for (int i = 0; i < 6; ++i) out.push_back(0xA5);  // placeholder, not an HMAC
  }
  return out;
}

std::vector<uint8_t> PackHeartbeat(const MavlinkHeartbeat& m) {
  std::vector<uint8_t> b(9, 0);
  Put<uint32_t>(&b, 0, m.custom_mode);
  b[4] = m.type;
  b[5] = m.autopilot;
  b[6] = m.base_mode;
  b[7] = m.system_status;
  b[8] = m.mavlink_version;
  return b;
}

std::vector<uint8_t> PackSystemTime(const MavlinkSystemTime& m) {
  std::vector<uint8_t> b(12, 0);
  Put<uint64_t>(&b, 0, m.time_unix_usec);
  Put<uint32_t>(&b, 8, m.time_boot_ms);
  return b;
}

std::vector<uint8_t> PackGpsRawInt(const MavlinkGpsRawInt& m) {
  std::vector<uint8_t> b(52, 0);
  Put<uint64_t>(&b, 0, m.time_usec);
  Put<int32_t>(&b, 8, m.lat);
  Put<int32_t>(&b, 12, m.lon);
  Put<int32_t>(&b, 16, m.alt);
  Put<uint16_t>(&b, 20, m.eph);
  Put<uint16_t>(&b, 22, m.epv);
  Put<uint16_t>(&b, 24, m.vel);
  Put<uint16_t>(&b, 26, m.cog);
  b[28] = m.fix_type;
  b[29] = m.satellites_visible;
  Put<int32_t>(&b, 30, m.alt_ellipsoid);  // extensions, in definition order
  Put<uint32_t>(&b, 34, m.h_acc);
  Put<uint32_t>(&b, 38, m.v_acc);
  Put<uint32_t>(&b, 42, m.vel_acc);
  Put<uint32_t>(&b, 46, m.hdg_acc);
  Put<uint16_t>(&b, 50, m.yaw);
  return b;
}

std::vector<uint8_t> PackGlobalPositionInt(const MavlinkGlobalPositionInt& m) {
  std::vector<uint8_t> b(28, 0);
  Put<uint32_t>(&b, 0, m.time_boot_ms);
  Put<int32_t>(&b, 4, m.lat);
  Put<int32_t>(&b, 8, m.lon);
  Put<int32_t>(&b, 12, m.alt);
  Put<int32_t>(&b, 16, m.relative_alt);
  Put<int16_t>(&b, 20, m.vx);
  Put<int16_t>(&b, 22, m.vy);
  Put<int16_t>(&b, 24, m.vz);
  Put<uint16_t>(&b, 26, m.hdg);
  return b;
}

std::optional<MavlinkHeartbeat> UnpackHeartbeat(const MavlinkPacket& p) {
  if (!Usable(p, kMavlinkHeartbeat)) return std::nullopt;
  MavlinkHeartbeat m;
  m.custom_mode = Get<uint32_t>(p.payload, 0);
  m.type = p.payload[4];
  m.autopilot = p.payload[5];
  m.base_mode = p.payload[6];
  m.system_status = p.payload[7];
  m.mavlink_version = p.payload[8];
  return m;
}

std::optional<MavlinkSystemTime> UnpackSystemTime(const MavlinkPacket& p) {
  if (!Usable(p, kMavlinkSystemTime)) return std::nullopt;
  return MavlinkSystemTime{Get<uint64_t>(p.payload, 0), Get<uint32_t>(p.payload, 8)};
}

std::optional<MavlinkGpsRawInt> UnpackGpsRawInt(const MavlinkPacket& p) {
  if (!Usable(p, kMavlinkGpsRawInt)) return std::nullopt;
  const std::vector<uint8_t>& b = p.payload;
  MavlinkGpsRawInt m;
  m.time_usec = Get<uint64_t>(b, 0);
  m.lat = Get<int32_t>(b, 8);
  m.lon = Get<int32_t>(b, 12);
  m.alt = Get<int32_t>(b, 16);
  m.eph = Get<uint16_t>(b, 20);
  m.epv = Get<uint16_t>(b, 22);
  m.vel = Get<uint16_t>(b, 24);
  m.cog = Get<uint16_t>(b, 26);
  m.fix_type = b[28];
  m.satellites_visible = b[29];
  m.alt_ellipsoid = Get<int32_t>(b, 30);
  m.h_acc = Get<uint32_t>(b, 34);
  m.v_acc = Get<uint32_t>(b, 38);
  m.vel_acc = Get<uint32_t>(b, 42);
  m.hdg_acc = Get<uint32_t>(b, 46);
  m.yaw = Get<uint16_t>(b, 50);
  return m;
}

std::optional<MavlinkGlobalPositionInt> UnpackGlobalPositionInt(const MavlinkPacket& p) {
  if (!Usable(p, kMavlinkGlobalPositionInt)) return std::nullopt;
  const std::vector<uint8_t>& b = p.payload;
  MavlinkGlobalPositionInt m;
  m.time_boot_ms = Get<uint32_t>(b, 0);
  m.lat = Get<int32_t>(b, 4);
  m.lon = Get<int32_t>(b, 8);
  m.alt = Get<int32_t>(b, 12);
  m.relative_alt = Get<int32_t>(b, 16);
  m.vx = Get<int16_t>(b, 20);
  m.vy = Get<int16_t>(b, 22);
  m.vz = Get<int16_t>(b, 24);
  m.hdg = Get<uint16_t>(b, 26);
  return m;
}

}  // namespace orthofuse
