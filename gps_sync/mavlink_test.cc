#include "gps_sync/mavlink.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "gps_sync/mavlink_gps.h"

namespace orthofuse {
namespace {

using Bytes = std::vector<uint8_t>;

// CRC-16/MCRF4XX written here bit by bit (reflected poly 0x8408), independently of the
// table-free byte formula in mavlink.cc.
uint16_t BitwiseCrc(const Bytes& data) {
  uint16_t crc = 0xFFFF;
  for (uint8_t byte : data) {
    crc ^= byte;
    for (int i = 0; i < 8; ++i) crc = (crc & 1) ? static_cast<uint16_t>((crc >> 1) ^ 0x8408) : crc >> 1;
  }
  return crc;
}

std::vector<MavlinkPacket> ParseAll(MavlinkParser* parser, const Bytes& bytes) {
  parser->Feed(bytes.data(), bytes.size());
  std::vector<MavlinkPacket> out;
  while (auto p = parser->Next()) out.push_back(*p);
  return out;
}

Bytes Concat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

MavlinkGlobalPositionInt SamplePosition() {
  MavlinkGlobalPositionInt m;
  m.time_boot_ms = 123456;
  m.lat = 473977418;   // 47.3977418 deg
  m.lon = -85455939;   // -8.5455939 deg
  m.alt = 488123;      // 488.123 m MSL
  m.relative_alt = 35250;
  m.vx = -120;
  m.vy = 340;
  m.vz = 5;
  m.hdg = 27000;
  return m;
}

TEST(MavlinkTest, CrcOfTheCheckString) {
  const std::string check = "123456789";
  const auto* data = reinterpret_cast<const uint8_t*>(check.data());
  EXPECT_EQ(MavlinkCrc(data, check.size()), 0x6F91);
  EXPECT_EQ(BitwiseCrc(Bytes(check.begin(), check.end())), 0x6F91);
  // Continuing a CRC over two halves gives the same.
  EXPECT_EQ(MavlinkCrc(data + 4, 5, MavlinkCrc(data, 4)), 0x6F91);
}

TEST(MavlinkTest, FrameBuiltByteByByteIsParsed) {
  // A v1 SYSTEM_TIME: time_unix_usec = 1700000000123456 µs, time_boot_ms = 60000.
  Bytes frame = {0xFE, 12, 7, 1, 1, 2};
  const uint64_t unix_us = 1700000000123456ull;
  for (int i = 0; i < 8; ++i) frame.push_back(static_cast<uint8_t>(unix_us >> (8 * i)));
  for (int i = 0; i < 4; ++i) frame.push_back(static_cast<uint8_t>(60000u >> (8 * i)));
  Bytes crc_input(frame.begin() + 1, frame.end());
  crc_input.push_back(137);  // SYSTEM_TIME's CRC_EXTRA
  const uint16_t crc = BitwiseCrc(crc_input);
  frame.push_back(static_cast<uint8_t>(crc & 0xFF));
  frame.push_back(static_cast<uint8_t>(crc >> 8));

  MavlinkParser parser;
  const auto packets = ParseAll(&parser, frame);
  ASSERT_EQ(packets.size(), 1u);
  EXPECT_EQ(packets[0].version, 1);
  EXPECT_EQ(packets[0].seq, 7);
  EXPECT_EQ(packets[0].msgid, 2u);
  const auto st = UnpackSystemTime(packets[0]);
  ASSERT_TRUE(st);
  EXPECT_EQ(st->time_unix_usec, unix_us);
  EXPECT_EQ(st->time_boot_ms, 60000u);
  // The encoder builds exactly the same bytes.
  EXPECT_EQ(EncodeMavlinkPacket(1, 7, 1, 1, kMavlinkSystemTime, PackSystemTime(*st)), frame);
}

TEST(MavlinkTest, RoundTripV1AndV2) {
  const MavlinkGlobalPositionInt m = SamplePosition();
  for (int version : {1, 2}) {
    const Bytes frame = EncodeMavlinkPacket(version, 200, 42, 1, kMavlinkGlobalPositionInt,
                                            PackGlobalPositionInt(m));
    EXPECT_EQ(frame.size(), (version == 1 ? 6u : 10u) + 28 + 2) << version;
    MavlinkParser parser;
    const auto packets = ParseAll(&parser, frame);
    ASSERT_EQ(packets.size(), 1u) << version;
    EXPECT_EQ(packets[0].version, version);
    EXPECT_EQ(packets[0].sysid, 42);
    EXPECT_EQ(packets[0].seq, 200);
    const auto back = UnpackGlobalPositionInt(packets[0]);
    ASSERT_TRUE(back);
    EXPECT_EQ(back->time_boot_ms, m.time_boot_ms);
    EXPECT_EQ(back->lat, m.lat);
    EXPECT_EQ(back->lon, m.lon);
    EXPECT_EQ(back->alt, m.alt);
    EXPECT_EQ(back->relative_alt, m.relative_alt);
    EXPECT_EQ(back->vx, m.vx);
    EXPECT_EQ(back->vy, m.vy);
    EXPECT_EQ(back->vz, m.vz);
    EXPECT_EQ(back->hdg, m.hdg);
    EXPECT_EQ(parser.stats().good, 1);
    EXPECT_EQ(parser.stats().bad_crc + parser.stats().junk_bytes, 0);
  }
}

TEST(MavlinkTest, V2TrimsTrailingZerosAndTheParserPadsThem) {
  MavlinkGpsRawInt raw;
  raw.time_usec = 1700000000000000ull;
  raw.lat = 1;
  raw.lon = 2;
  raw.fix_type = 3;
  raw.satellites_visible = 0;  // byte 29; every extension is 0 too
  raw.eph = raw.epv = raw.vel = raw.cog = 0;
  const Bytes frame = EncodeMavlinkPacket(2, 0, 1, 1, kMavlinkGpsRawInt, PackGpsRawInt(raw));
  ASSERT_EQ(frame[1], 29);  // payload trimmed after fix_type (offset 28)
  EXPECT_EQ(frame.size(), 10u + 29 + 2);
  MavlinkParser parser;
  const auto packets = ParseAll(&parser, frame);
  ASSERT_EQ(packets.size(), 1u);
  EXPECT_EQ(packets[0].wire_payload_len, 29u);
  EXPECT_EQ(packets[0].payload.size(), 52u);
  const auto back = UnpackGpsRawInt(packets[0]);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->time_usec, raw.time_usec);
  EXPECT_EQ(back->fix_type, 3);
  EXPECT_EQ(back->h_acc, 0u);
  // v1 carries no extensions: 30 bytes even though h_acc is set.
  raw.h_acc = 1500;
  EXPECT_EQ(EncodeMavlinkPacket(1, 0, 1, 1, kMavlinkGpsRawInt, PackGpsRawInt(raw))[1], 30);
  // An all-zero payload keeps one byte.
  EXPECT_EQ(EncodeMavlinkPacket(2, 0, 1, 1, kMavlinkHeartbeat, Bytes(9, 0))[1], 1);
}

TEST(MavlinkTest, BadCrcIsRejectedAndTheParserResynchronises) {
  const Bytes good1 = EncodeMavlinkPacket(2, 1, 1, 1, kMavlinkHeartbeat, PackHeartbeat({}));
  Bytes bad = EncodeMavlinkPacket(2, 2, 1, 1, kMavlinkGlobalPositionInt,
                                  PackGlobalPositionInt(SamplePosition()));
  bad[15] ^= 0x40;  // a payload bit flipped in transit
  const Bytes good2 = EncodeMavlinkPacket(1, 3, 1, 1, kMavlinkSystemTime, PackSystemTime({5, 6}));
  const Bytes junk = {0x00, 0x55, 0xFD, 0x03};  // includes a false start byte
  MavlinkParser parser;
  const auto packets = ParseAll(&parser, Concat({junk, good1, bad, good2}));
  parser.EndOfDatagram();
  ASSERT_EQ(packets.size(), 2u);
  EXPECT_EQ(packets[0].seq, 1);
  EXPECT_EQ(packets[1].seq, 3);
  EXPECT_EQ(parser.stats().good, 2);
  EXPECT_GE(parser.stats().bad_crc, 1);
  EXPECT_GE(parser.stats().junk_bytes, 2);
}

TEST(MavlinkTest, TruncatedPacketAtTheEndOfADatagram) {
  const Bytes full = EncodeMavlinkPacket(2, 9, 1, 1, kMavlinkGlobalPositionInt,
                                         PackGlobalPositionInt(SamplePosition()));
  MavlinkParser parser;
  const Bytes cut(full.begin(), full.begin() + 20);
  EXPECT_TRUE(ParseAll(&parser, cut).empty());
  parser.EndOfDatagram();
  EXPECT_EQ(parser.stats().truncated, 1);
  // The next datagram starts clean.
  const auto packets = ParseAll(&parser, full);
  ASSERT_EQ(packets.size(), 1u);
  EXPECT_EQ(parser.stats().good, 1);
  EXPECT_EQ(parser.stats().bad_crc, 0);
}

TEST(MavlinkTest, SignedPacketsAreSkippedOverAndCounted) {
  const Bytes s1 = EncodeMavlinkPacket(2, 1, 1, 1, kMavlinkHeartbeat, PackHeartbeat({}), true);
  const Bytes s2 = EncodeMavlinkPacket(2, 2, 1, 1, kMavlinkSystemTime, PackSystemTime({7, 8}), true);
  const Bytes plain = EncodeMavlinkPacket(2, 3, 1, 1, kMavlinkHeartbeat, PackHeartbeat({}));
  EXPECT_EQ(s1[2], kMavlinkIncompatSigned);
  EXPECT_EQ(s1.size(), plain.size() + kMavlinkSignatureSize);
  MavlinkParser parser;
  const auto packets = ParseAll(&parser, Concat({s1, s2, plain}));
  ASSERT_EQ(packets.size(), 3u);
  EXPECT_TRUE(packets[0].is_signed);
  EXPECT_TRUE(packets[1].is_signed);
  EXPECT_FALSE(packets[2].is_signed);
  EXPECT_EQ(UnpackSystemTime(packets[1])->time_boot_ms, 8u);
  EXPECT_EQ(parser.stats().signed_packets, 2);
  EXPECT_EQ(parser.stats().junk_bytes, 0);
}

TEST(MavlinkTest, SeveralPacketsInOneChunkAndSplitAcrossChunks) {
  Bytes stream;
  for (int i = 0; i < 5; ++i) {
    MavlinkGlobalPositionInt m = SamplePosition();
    m.time_boot_ms += 200 * i;
    const Bytes f = EncodeMavlinkPacket(i % 2 ? 1 : 2, static_cast<uint8_t>(i), 1, 1,
                                        kMavlinkGlobalPositionInt, PackGlobalPositionInt(m));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  // An unknown message (id 30, ATTITUDE) in the middle: skipped by its length.
  const Bytes unknown = {0xFD, 4, 0, 0, 9, 1, 1, 30, 0, 0, 0xFE, 0xFD, 0xFE, 0xFD, 0x12, 0x34};
  stream.insert(stream.begin() + 40, unknown.begin(), unknown.end());
  for (size_t chunk : {stream.size(), size_t{1}, size_t{7}, size_t{33}}) {
    MavlinkParser parser;
    std::vector<uint32_t> times;
    for (size_t at = 0; at < stream.size(); at += chunk) {
      const size_t n = std::min(chunk, stream.size() - at);
      for (const MavlinkPacket& p : ParseAll(&parser, Bytes(stream.begin() + at, stream.begin() + at + n))) {
        times.push_back(UnpackGlobalPositionInt(p)->time_boot_ms);
      }
    }
    ASSERT_EQ(times.size(), 5u) << "chunk " << chunk;
    for (int i = 0; i < 5; ++i) EXPECT_EQ(times[i], 123456u + 200 * i);
    EXPECT_EQ(parser.stats().unknown, 1);
    EXPECT_EQ(parser.stats().bad_crc, 0);
  }
}

TEST(MavlinkGpsDecoderTest, TimesGlobalPositionFromSystemTime) {
  MavlinkGpsDecoder decoder;
  auto packet = [](uint32_t msgid, const Bytes& payload) {
    MavlinkParser parser;
    const Bytes f = EncodeMavlinkPacket(2, 0, 1, 1, msgid, payload);
    parser.Feed(f.data(), f.size());
    return *parser.Next();
  };
  const MavlinkGlobalPositionInt pos = SamplePosition();
  // No SYSTEM_TIME yet: untimed.
  EXPECT_FALSE(decoder.Decode(packet(kMavlinkGlobalPositionInt, PackGlobalPositionInt(pos))));
  EXPECT_EQ(decoder.stats().untimed, 1);
  // Boot at 1700000000.000 s UTC: time_unix_usec − time_boot_ms.
  const uint64_t unix_us = 1700000100500000ull;  // 100.5 s after boot
  decoder.Decode(packet(kMavlinkSystemTime, PackSystemTime({unix_us, 100500})));
  ASSERT_TRUE(decoder.BootToUtcNs(1));
  EXPECT_EQ(*decoder.BootToUtcNs(1), 1700000000LL * kNsPerSecond);
  // A GPS_RAW_INT with h_acc/v_acc, boot-time stamped, then the position.
  MavlinkGpsRawInt raw;
  raw.time_usec = 123400000;  // µs since boot
  raw.lat = pos.lat;
  raw.lon = pos.lon;
  raw.fix_type = 3;
  raw.h_acc = 1800;
  raw.v_acc = 3200;
  raw.eph = 90;  // HDOP 0.9: not an accuracy
  EXPECT_FALSE(decoder.Decode(packet(kMavlinkGpsRawInt, PackGpsRawInt(raw))));
  const auto fix = decoder.Decode(packet(kMavlinkGlobalPositionInt, PackGlobalPositionInt(pos)));
  ASSERT_TRUE(fix);
  EXPECT_EQ(fix->t_g_ns, 1700000000LL * kNsPerSecond + 123456LL * 1000000);
  EXPECT_NEAR(fix->lat_deg, 47.3977418, 1e-12);
  EXPECT_NEAR(fix->lon_deg, -8.5455939, 1e-12);
  EXPECT_NEAR(fix->alt_m, 488.123, 1e-9);
  EXPECT_EQ(fix->alt_ref, AltitudeReference::kMeanSeaLevel);
  EXPECT_NEAR(*fix->rel_alt_m, 35.25, 1e-9);
  EXPECT_NEAR(*fix->hacc_m, 1.8, 1e-12);
  EXPECT_NEAR(*fix->vacc_m, 3.2, 1e-12);
  EXPECT_EQ(decoder.stats().fixes, 1);
  // With alt_ellipsoid in GPS_RAW_INT, heights become ellipsoidal: the fused MSL altitude
  // plus the receiver's geoid separation (447.5 - 400.0 m).
  raw.alt = 400000;
  raw.alt_ellipsoid = 447500;
  EXPECT_FALSE(decoder.Decode(packet(kMavlinkGpsRawInt, PackGpsRawInt(raw))));
  const auto ell = decoder.Decode(packet(kMavlinkGlobalPositionInt, PackGlobalPositionInt(pos)));
  ASSERT_TRUE(ell);
  EXPECT_NEAR(ell->alt_m, 488.123 + 47.5, 1e-9);
  EXPECT_EQ(ell->alt_ref, AltitudeReference::kEllipsoid);
  // 0/0 before the EKF has an origin: no fix.
  MavlinkGlobalPositionInt zero = pos;
  zero.lat = zero.lon = 0;
  EXPECT_FALSE(decoder.Decode(packet(kMavlinkGlobalPositionInt, PackGlobalPositionInt(zero))));
  EXPECT_EQ(decoder.stats().no_fix, 1);
}

TEST(MavlinkGpsDecoderTest, GpsRawIntWithUnixTime) {
  MavlinkGpsOptions options;
  options.source = MavlinkFixSource::kGpsRawInt;
  MavlinkGpsDecoder decoder(options);
  MavlinkGpsRawInt raw;
  raw.time_usec = 1700000000250000ull;
  raw.lat = -338688000;
  raw.lon = 1512093000;
  raw.alt = 58000;
  raw.fix_type = 3;
  raw.h_acc = 700;
  const Bytes f = EncodeMavlinkPacket(1, 0, 1, 1, kMavlinkGpsRawInt, PackGpsRawInt(raw));
  MavlinkParser parser;
  parser.Feed(f.data(), f.size());
  const auto fix = decoder.Decode(*parser.Next());
  // v1 drops the extensions, so h_acc is unknown here.
  ASSERT_TRUE(fix);
  EXPECT_EQ(fix->t_g_ns, 1700000000250000000LL);
  EXPECT_NEAR(fix->lat_deg, -33.8688, 1e-12);
  EXPECT_NEAR(fix->alt_m, 58.0, 1e-12);
  EXPECT_FALSE(fix->hacc_m.has_value());
  raw.fix_type = 1;  // no fix
  const Bytes g = EncodeMavlinkPacket(2, 1, 1, 1, kMavlinkGpsRawInt, PackGpsRawInt(raw));
  parser.Feed(g.data(), g.size());
  EXPECT_FALSE(decoder.Decode(*parser.Next()));
  EXPECT_EQ(decoder.stats().no_fix, 1);
}

}  // namespace
}  // namespace orthofuse
