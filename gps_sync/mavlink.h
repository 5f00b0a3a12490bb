#pragma once

// MAVLink v1/v2 framing (decoder and encoder) and the four messages orthofuse reads, written
// from the published protocol (https://mavlink.io/en/guide/serialization.html); no MAVLink
// library is used (none is packaged for Debian 12).
//
//   MavlinkParser parser;
//   parser.Feed(datagram.data(), datagram.size());   // any chunking; several packets or junk
//   parser.EndOfDatagram();                          // UDP: a packet never spans datagrams
//   while (auto packet = parser.Next()) { ... packet->msgid, packet->payload ... }
//
// Byte layout (little-endian; payload fields sorted by size, largest first; extension
// fields after them in definition order):
//   v1: 0xFE len seq sysid compid msgid(1)      payload crc(2)
//   v2: 0xFD len incompat compat seq sysid compid msgid(3) payload crc(2) [signature(13)]
// crc = CRC-16/MCRF4XX over everything after the STX up to the end of the payload, then the
// message's CRC_EXTRA byte. v2 senders trim trailing zero bytes of the payload.

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

namespace orthofuse {

constexpr uint8_t kMavlinkStxV1 = 0xFE;
constexpr uint8_t kMavlinkStxV2 = 0xFD;
constexpr uint8_t kMavlinkIncompatSigned = 0x01;  // v2 incompat flag: 13-byte signature follows
constexpr size_t kMavlinkSignatureSize = 13;

// Message ids and CRC_EXTRA seeds, checked against the generated C headers of
// mavlink/c_library_v2 (common/mavlink_msg_*.h, as vendored in ArduPilot's
// libraries/GCS_MAVLink/include/mavlink/v2.0/common/): HEARTBEAT 0 / 50, SYSTEM_TIME 2 / 137,
// GPS_RAW_INT 24 / 24, GLOBAL_POSITION_INT 33 / 104.
enum MavlinkMsgId : uint32_t {
  kMavlinkHeartbeat = 0,
  kMavlinkSystemTime = 2,
  kMavlinkGpsRawInt = 24,
  kMavlinkGlobalPositionInt = 33,
};

// The CRC_EXTRA of a known message id, nullopt for any other.
std::optional<uint8_t> MavlinkCrcExtra(uint32_t msgid);
// The full (untrimmed) payload length orthofuse knows for a message id (GPS_RAW_INT with
// all its extensions up to yaw: 52), 0 for unknown ids.
size_t MavlinkMaxPayload(uint32_t msgid);

// CRC-16/MCRF4XX (the X.25 accumulate of MAVLink: poly 0x1021 reflected, init 0xFFFF, no
// final xor). Feed `crc` from a previous call to continue. "123456789" gives 0x6F91.
uint16_t MavlinkCrc(const uint8_t* data, size_t size, uint16_t crc = 0xFFFF);

// One framed packet, verified. payload is padded with zeros to MavlinkMaxPayload(msgid)
// when the wire carried fewer bytes (v2 trimming, older shorter message versions).
struct MavlinkPacket {
  int version = 2;              // 1 or 2
  uint8_t seq = 0;
  uint8_t sysid = 0;
  uint8_t compid = 0;
  uint32_t msgid = 0;
  uint8_t incompat_flags = 0;   // v2 only
  uint8_t compat_flags = 0;     // v2 only
  bool is_signed = false;       // v2 with the 13-byte signature (not verified, skipped)
  size_t wire_payload_len = 0;  // payload bytes on the wire, before zero padding
  std::vector<uint8_t> payload;
};

// What a parser has seen so far. Plain counters.
struct MavlinkParserStats {
  int64_t bytes = 0;           // bytes fed
  int64_t good = 0;            // packets with a good CRC and a known message id
  int64_t bad_crc = 0;         // candidate packets of a known id whose CRC did not match
  int64_t unknown = 0;         // well-framed packets of ids this parser has no CRC_EXTRA for
  int64_t truncated = 0;       // packets cut short at the end of a datagram or stream
  int64_t signed_packets = 0;  // good packets that carried a signature
  int64_t junk_bytes = 0;      // bytes skipped while looking for a start byte
};

// Streaming MAVLink parser: feed bytes in chunks of any size; complete packets come out of
// Next(). After a bad CRC it drops only the start byte and resynchronises on the next STX
// inside the rejected bytes. A packet of an unknown id (whose CRC cannot be checked) is
// skipped whole by its length and counted when a start byte or the end of the data so far
// follows it; otherwise its STX is taken for junk. Not thread-safe: one owner.
class MavlinkParser {
 public:
  // Appends bytes and parses every complete packet they finish.
  void Feed(const uint8_t* data, size_t size);
  // The end of one UDP datagram (or of the stream): a partial packet left in the buffer is
  // counted as truncated and dropped, so that the next datagram starts clean.
  void EndOfDatagram();
  // The next parsed packet in arrival order, nullopt when none is waiting.
  std::optional<MavlinkPacket> Next();

  const MavlinkParserStats& stats() const { return stats_; }

  // What was rejected since the last call, one line per bad-CRC or truncated packet naming
  // it: "bad CRC: MAVLink v2 seq 12 sysid 1 compid 1 msgid 33 len 28, CRC 0x1A2B on the
  // wire, 0x3C4D computed; bytes FD 1C 00 ...". At most kMaxIssues are held (the counters
  // in stats() count them all).
  std::vector<std::string> TakeIssues();
  static constexpr size_t kMaxIssues = 32;

 private:
  // Parses from the front of buffer_; false when more bytes are needed.
  bool ParseOne();
  void DropFront(size_t n);
  void Issue(std::string text);

  std::vector<uint8_t> buffer_;
  std::deque<MavlinkPacket> ready_;
  MavlinkParserStats stats_;
  std::vector<std::string> issues_;
};

// The first `max_bytes` of a buffer as hex, "FD 1C 00 ..." (with " ..." when cut), for
// messages.
std::string HexBytes(const uint8_t* data, size_t size, size_t max_bytes = 16);

// Frames a payload as one packet: trims trailing zeros for v2 (keeping at least one byte),
// sets the signed flag and appends a 13-byte signature block (link id 0, timestamp, and a
// placeholder signature: for tests of receivers; it is not a valid HMAC) when `sign`.
// The CRC_EXTRA must be known (MavlinkCrcExtra) — throws std::invalid_argument otherwise.
std::vector<uint8_t> EncodeMavlinkPacket(int version, uint8_t seq, uint8_t sysid,
                                         uint8_t compid, uint32_t msgid,
                                         const std::vector<uint8_t>& payload,
                                         bool sign = false);

// The messages, with the fields orthofuse uses (units as on the wire).
struct MavlinkHeartbeat {
  uint32_t custom_mode = 0;
  uint8_t type = 0, autopilot = 0, base_mode = 0, system_status = 0, mavlink_version = 3;
};
struct MavlinkSystemTime {
  uint64_t time_unix_usec = 0;  // µs since the Unix epoch (0: the sender does not know it)
  uint32_t time_boot_ms = 0;    // ms since the sender booted
};
struct MavlinkGpsRawInt {
  uint64_t time_usec = 0;     // µs, Unix epoch or since boot (the magnitude tells)
  int32_t lat = 0, lon = 0;   // degE7
  int32_t alt = 0;            // mm, MSL
  uint16_t eph = 0xFFFF;      // HDOP × 100, unitless (UINT16_MAX unknown)
  uint16_t epv = 0xFFFF;      // VDOP × 100, unitless (UINT16_MAX unknown)
  uint16_t vel = 0xFFFF, cog = 0xFFFF;
  uint8_t fix_type = 0;       // GPS_FIX_TYPE: 0-1 no fix, 2 2D, 3 3D, 4+ DGPS/RTK
  uint8_t satellites_visible = 255;
  // Extensions (0 when the sender's message version stops before them).
  int32_t alt_ellipsoid = 0;  // mm above the WGS84 ellipsoid
  uint32_t h_acc = 0;         // mm, horizontal position uncertainty
  uint32_t v_acc = 0;         // mm, vertical position uncertainty
  uint32_t vel_acc = 0, hdg_acc = 0;
  uint16_t yaw = 0;
};
struct MavlinkGlobalPositionInt {
  uint32_t time_boot_ms = 0;  // ms since boot
  int32_t lat = 0, lon = 0;   // degE7
  int32_t alt = 0;            // mm, MSL
  int32_t relative_alt = 0;   // mm above home
  int16_t vx = 0, vy = 0, vz = 0;  // cm/s north, east, down
  uint16_t hdg = 0xFFFF;      // cdeg
};

// Payload (full length, untrimmed) of each message.
std::vector<uint8_t> PackHeartbeat(const MavlinkHeartbeat& m);
std::vector<uint8_t> PackSystemTime(const MavlinkSystemTime& m);
std::vector<uint8_t> PackGpsRawInt(const MavlinkGpsRawInt& m);
std::vector<uint8_t> PackGlobalPositionInt(const MavlinkGlobalPositionInt& m);

// Decodes a packet's payload; nullopt when the id does not match. Requires the padded
// payload MavlinkParser produces (at least MavlinkMaxPayload(msgid) bytes).
std::optional<MavlinkHeartbeat> UnpackHeartbeat(const MavlinkPacket& p);
std::optional<MavlinkSystemTime> UnpackSystemTime(const MavlinkPacket& p);
std::optional<MavlinkGpsRawInt> UnpackGpsRawInt(const MavlinkPacket& p);
std::optional<MavlinkGlobalPositionInt> UnpackGlobalPositionInt(const MavlinkPacket& p);

}  // namespace orthofuse
