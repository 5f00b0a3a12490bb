#include "gps_sync/nmea_stream.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "gps_sync/gps_writers.h"
#include "gps_sync/telemetry_decoder.h"

namespace orthofuse {
namespace {

// "$" + body + "*" + XOR checksum, computed here independently of NmeaChecksum().
std::string Sentence(const std::string& body) {
  unsigned x = 0;
  for (const char c : body) x ^= static_cast<unsigned char>(c);
  char buf[4];
  std::snprintf(buf, sizeof(buf), "%02X", x);
  return "$" + body + "*" + buf + "\r\n";
}

constexpr double kLat = 48.0 + 7.038 / 60.0;  // 4807.038,N
constexpr double kLon = 11.0 + 31.0 / 60.0;   // 01131.000,E

ArrivalStamp Stamp(int64_t n) { return ArrivalStamp{n * 1000, n * 1000 + 7}; }

std::vector<TelemetryFix> FeedString(NmeaStreamParser* parser, const std::string& text,
                                     int64_t stamp) {
  std::vector<TelemetryFix> out;
  parser->Feed(text.data(), text.size(), Stamp(stamp), &out);
  return out;
}

TEST(NmeaStreamTest, EpochsWithDateAndAccuracyInAnyChunking) {
  const std::string epoch1 = Sentence("GPRMC,235959.00,A,4807.038,N,01131.000,E,0.0,0.0,310124,,,A") +
                             Sentence("GPGGA,235959.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,") +
                             Sentence("GPGST,235959.00,1.2,2.0,1.0,0.0,0.6,0.8,1.5");
  const std::string epoch2 = Sentence("GNGGA,000000.50,4807.038,S,01131.000,W,1,08,0.9,545.4,M,,M,,") +
                             Sentence("GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00");
  const std::string text = epoch1 + epoch2;
  for (size_t chunk : {text.size(), size_t{1}, size_t{5}, size_t{64}}) {
    NmeaStreamParser parser;
    std::vector<TelemetryFix> fixes;
    for (size_t at = 0; at < text.size(); at += chunk) {
      parser.Feed(text.data() + at, std::min(chunk, text.size() - at), Stamp(static_cast<int64_t>(at)),
                  &fixes);
    }
    // The first fix is out as soon as its GST arrived; the second waits for the idle flush.
    ASSERT_EQ(fixes.size(), 1u) << chunk;
    parser.Flush(&fixes);
    ASSERT_EQ(fixes.size(), 2u) << chunk;
    const TimestampNs jan31 = UtcToUnixNs(2024, 1, 31, 0, 0, 0.0);
    EXPECT_EQ(fixes[0].fix.t_g_ns, jan31 + (23 * 3600 + 59 * 60 + 59) * kNsPerSecond);
    EXPECT_NEAR(fixes[0].fix.lat_deg, kLat, 1e-12);
    EXPECT_NEAR(fixes[0].fix.lon_deg, kLon, 1e-12);
    EXPECT_DOUBLE_EQ(fixes[0].fix.alt_m, 545.4 + 46.9);
    EXPECT_DOUBLE_EQ(*fixes[0].fix.hacc_m, std::sqrt((0.36 + 0.64) / 2.0));
    EXPECT_DOUBLE_EQ(*fixes[0].fix.vacc_m, 1.5);
    // Past midnight after the 31 Jan RMC: 1 Feb.
    EXPECT_EQ(fixes[1].fix.t_g_ns, UtcToUnixNs(2024, 2, 1, 0, 0, 0.0) + 500000000);
    EXPECT_NEAR(fixes[1].fix.lat_deg, -kLat, 1e-12);
    EXPECT_EQ(fixes[1].fix.alt_ref, AltitudeReference::kMeanSeaLevel);
    EXPECT_FALSE(fixes[1].fix.hacc_m.has_value());
    // The arrival is that of the chunk that ended the GGA line.
    const size_t gga1_cr = epoch1.find("\r\n", epoch1.find("GPGGA"));  // the byte ending it
    EXPECT_EQ(fixes[0].arrival.steady_ns, static_cast<int64_t>(gga1_cr / chunk * chunk) * 1000);
    EXPECT_EQ(parser.stats().sentences, 5);
    EXPECT_EQ(parser.stats().fixes, 2);
  }
}

TEST(NmeaStreamTest, BadChecksumJunkAndNoDate) {
  NmeaStreamParser parser;
  std::vector<TelemetryFix> fixes;
  std::string text = "\x01\x02garbage" + Sentence("GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,10.0,M,,M,,");
  text += "$GPGGA,120001.00,4807.038,N,01131.000,E,1,08,0.9,10.0,M,,M,,*00\r\n";
  text += std::string(600, 'x') + "\n";
  text += Sentence("GPRMC,120002.00,A,4807.038,N,01131.000,E,0.0,0.0,150625,,,A");
  text += Sentence("GPGGA,120002.00,4807.038,N,01131.000,E,1,08,0.9,10.0,M,,M,,");
  fixes = FeedString(&parser, text, 1);
  parser.Flush(&fixes);
  // 12:00:00 came before any date (dropped), 12:00:01 had a bad checksum.
  ASSERT_EQ(fixes.size(), 1u);
  EXPECT_EQ(fixes[0].fix.t_g_ns, UtcToUnixNs(2025, 6, 15, 12, 0, 2.0));
  EXPECT_EQ(parser.stats().undated, 1);
  EXPECT_EQ(parser.stats().bad_checksum, 1);
  EXPECT_EQ(parser.stats().overlong, 1);

  NmeaStreamOptions options;
  options.require_date = false;
  NmeaStreamParser undated(options);
  fixes = FeedString(&undated, Sentence("GPGGA,235959.00,4807.038,N,01131.000,E,1,08,0.9,1,M,,M,,") +
                                   Sentence("GPGGA,000001.00,4807.038,N,01131.000,E,1,08,0.9,1,M,,M,,"),
                     1);
  undated.Flush(&fixes);
  ASSERT_EQ(fixes.size(), 2u);
  EXPECT_EQ(fixes[0].fix.t_g_ns, (23 * 3600 + 59 * 60 + 59) * kNsPerSecond);
  EXPECT_EQ(fixes[1].fix.t_g_ns, (86400 + 1) * kNsPerSecond);  // rollover counted
}

TEST(NmeaStreamTest, DatagramWithoutLineEndAndInaccurateFixes) {
  NmeaStreamParser parser;
  std::vector<TelemetryFix> fixes;
  std::string rmc = Sentence("GPRMC,101010.00,A,4807.038,N,01131.000,E,0.0,0.0,010125,,,A");
  std::string gga = Sentence("GPGGA,101010.00,4807.038,N,01131.000,E,1,08,0.9,10.0,M,,M,,");
  gga.resize(gga.size() - 2);  // one sentence per datagram, no CRLF
  parser.Feed(rmc.data(), rmc.size(), Stamp(1), &fixes);
  parser.Feed(gga.data(), gga.size(), Stamp(2), &fixes);
  parser.EndOfDatagram(Stamp(2), &fixes);
  parser.Flush(&fixes);
  ASSERT_EQ(fixes.size(), 1u);
  EXPECT_EQ(fixes[0].arrival.system_ns, 2007);
  // A GST of 80 m (> max_hacc_m 50) drops the fix.
  fixes = FeedString(&parser, Sentence("GPGGA,101011.00,4807.038,N,01131.000,E,1,08,0.9,10.0,M,,M,,") +
                                  Sentence("GPGST,101011.00,1,1,1,0,80.0,80.0,90.0"),
                     3);
  EXPECT_TRUE(fixes.empty());
  EXPECT_EQ(parser.stats().inaccurate, 1);
}

TEST(NmeaStreamTest, EncoderRoundTripWithGst) {
  GpsFix fix;
  fix.t_g_ns = UtcToUnixNs(2026, 3, 4, 5, 6, 7.25);
  fix.lat_deg = -12.3456789;
  fix.lon_deg = 123.456789;
  fix.alt_m = 321.5;
  fix.hacc_m = 1.25;
  fix.vacc_m = 2.5;
  const std::string text = FormatNmeaFix(fix, /*with_gst=*/true);
  NmeaStreamParser parser;
  const auto fixes = FeedString(&parser, text, 1);
  ASSERT_EQ(fixes.size(), 1u);  // the GST ends the epoch
  EXPECT_EQ(fixes[0].fix.t_g_ns, fix.t_g_ns);
  EXPECT_NEAR(fixes[0].fix.lat_deg, fix.lat_deg, 1e-8);  // 1e-6 arc-minutes
  EXPECT_NEAR(fixes[0].fix.lon_deg, fix.lon_deg, 1e-8);
  EXPECT_NEAR(fixes[0].fix.alt_m, 321.5, 1e-9);
  EXPECT_NEAR(*fixes[0].fix.hacc_m, 1.25, 1e-9);
  EXPECT_NEAR(*fixes[0].fix.vacc_m, 2.5, 1e-9);
  // Without GST: the same two sentences WriteNmea writes.
  EXPECT_EQ(FormatNmeaFix(fix, false).find("GST"), std::string::npos);
}

TEST(TelemetryDecoderTest, AutoDetectsEachFormat) {
  GpsFix fix;
  fix.t_g_ns = UtcToUnixNs(2026, 1, 2, 3, 4, 5.0);
  fix.lat_deg = 10.0;
  fix.lon_deg = 20.0;
  const std::string nmea = FormatNmeaFix(fix, false);
  TelemetryDecoder decoder;
  std::vector<TelemetryFix> out;
  decoder.Feed(reinterpret_cast<const uint8_t*>(nmea.data()), nmea.size(), Stamp(1), &out);
  decoder.Flush(&out);
  EXPECT_EQ(decoder.format(), TelemetryFormat::kNmea);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].fix.t_g_ns, fix.t_g_ns);

  TelemetryDecoder mav;
  const std::vector<uint8_t> st = EncodeMavlinkPacket(2, 0, 1, 1, kMavlinkSystemTime,
                                                      PackSystemTime({1700000001000000ull, 1000}));
  MavlinkGlobalPositionInt m;
  m.time_boot_ms = 2000;
  m.lat = 100000000;
  m.lon = 200000000;
  const std::vector<uint8_t> pos =
      EncodeMavlinkPacket(2, 1, 1, 1, kMavlinkGlobalPositionInt, PackGlobalPositionInt(m));
  out.clear();
  mav.Feed(st.data(), st.size(), Stamp(1), &out);
  mav.Feed(pos.data(), pos.size(), Stamp(2), &out);
  EXPECT_EQ(mav.format(), TelemetryFormat::kMavlink);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].fix.t_g_ns, 1700000002LL * kNsPerSecond);
  EXPECT_EQ(out[0].arrival.steady_ns, 2000);
  EXPECT_EQ(mav.stats().packets, 2);
  EXPECT_EQ(mav.stats().fixes, 1);
}

}  // namespace
}  // namespace orthofuse
