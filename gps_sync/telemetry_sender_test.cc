#include "gps_sync/telemetry_sender.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>
#include <vector>

#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/telemetry_source.h"

namespace orthofuse {
namespace {

// A short straight flight north-east at 10 m/s, 5 Hz, with accuracies.
std::vector<GpsFix> Flight(int n) {
  std::vector<GpsFix> fixes;
  const LocalEnu enu(Geodetic{47.3977, 8.5456, 500.0});
  for (int i = 0; i < n; ++i) {
    const Geodetic g = enu.Reverse(Eigen::Vector3d(1.0 * i, 1.5 * i, 0.2 * i));
    GpsFix f;
    f.t_g_ns = UtcToUnixNs(2026, 12, 20, 23, 59, 59.0) + i * 200000000LL;  // crosses midnight
    f.lat_deg = g.lat_deg;
    f.lon_deg = g.lon_deg;
    f.alt_m = g.alt_m;
    f.hacc_m = 0.8;
    f.vacc_m = 1.6;
    fixes.push_back(f);
  }
  return fixes;
}

std::vector<TelemetryFix> Decode(const std::vector<std::string>& datagrams, TelemetryFormat format) {
  TelemetryDecoderOptions options;
  options.format = format;
  options.mavlink.source = MavlinkFixSource::kGlobalPositionInt;
  TelemetryDecoder decoder(options);
  std::vector<TelemetryFix> out;
  for (const std::string& d : datagrams) {
    decoder.Feed(reinterpret_cast<const uint8_t*>(d.data()), d.size(), ArrivalStamp::Now(), &out);
    decoder.EndOfDatagram(ArrivalStamp::Now(), &out);
  }
  decoder.Flush(&out);
  EXPECT_EQ(decoder.stats().bad_crc, 0);
  EXPECT_TRUE(decoder.TakeIssues().empty());
  return out;
}

void ExpectSameFixes(const std::vector<GpsFix>& sent, const std::vector<TelemetryFix>& got,
                     double time_tolerance_s, bool accuracies) {
  ASSERT_EQ(got.size(), sent.size());
  for (size_t i = 0; i < sent.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_NEAR(NsToSeconds(got[i].fix.t_g_ns - sent[i].t_g_ns), 0.0, time_tolerance_s);
    EXPECT_NEAR(got[i].fix.lat_deg, sent[i].lat_deg, 1e-7);  // degE7 / NMEA 1e-6 minutes
    EXPECT_NEAR(got[i].fix.lon_deg, sent[i].lon_deg, 1e-7);
    EXPECT_NEAR(got[i].fix.alt_m, sent[i].alt_m, 1e-3);
    if (accuracies) {
      ASSERT_TRUE(got[i].fix.hacc_m && got[i].fix.vacc_m);
      EXPECT_NEAR(*got[i].fix.hacc_m, 0.8, 1e-3);
      EXPECT_NEAR(*got[i].fix.vacc_m, 1.6, 1e-3);
    }
  }
}

TEST(TelemetryEncoderTest, NmeaRoundTripAcrossMidnight) {
  const std::vector<GpsFix> fixes = Flight(12);
  TelemetryEncoder encoder(TelemetryEncoderOptions{TelemetryFormat::kNmea});
  std::vector<std::string> datagrams;
  for (const GpsFix& f : fixes) datagrams.push_back(encoder.Encode(f));
  EXPECT_EQ(datagrams[0].rfind("$GPRMC,235959.000,A,", 0), 0u) << datagrams[0];
  ExpectSameFixes(fixes, Decode(datagrams, TelemetryFormat::kAuto), 0.0005, true);
}

TEST(TelemetryEncoderTest, MavlinkV1AndV2RoundTrip) {
  const std::vector<GpsFix> fixes = Flight(12);
  for (int version : {1, 2}) {
    SCOPED_TRACE(version);
    TelemetryEncoderOptions options;
    options.format = TelemetryFormat::kMavlink;
    options.mavlink_version = version;
    TelemetryEncoder encoder(options);
    std::vector<std::string> datagrams;
    for (const GpsFix& f : fixes) datagrams.push_back(encoder.Encode(f));
    ASSERT_EQ(static_cast<uint8_t>(datagrams[0][0]), version == 1 ? kMavlinkStxV1 : kMavlinkStxV2);
    // Times go through time_boot_ms: exact to the millisecond. v1 has no h_acc/v_acc
    // (GPS_RAW_INT extensions), v2 attaches them to GLOBAL_POSITION_INT.
    ExpectSameFixes(fixes, Decode(datagrams, TelemetryFormat::kAuto), 0.0010001, version == 2);
    // The velocity from the previous fix: 5 m/s east, 7.5 m/s north at 5 Hz.
    MavlinkParser parser;
    parser.Feed(reinterpret_cast<const uint8_t*>(datagrams[3].data()), datagrams[3].size());
    bool seen = false;
    while (auto p = parser.Next()) {
      if (auto g = UnpackGlobalPositionInt(*p)) {
        seen = true;
        EXPECT_NEAR(g->vx, 750, 2);
        EXPECT_NEAR(g->vy, 500, 2);
        EXPECT_NEAR(g->vz, -100, 2);
        EXPECT_NEAR(g->relative_alt, 600, 2);
      }
    }
    EXPECT_TRUE(seen);
  }
}

TEST(TelemetryEncoderTest, UdpSenderToATelemetrySource) {
  auto source = OpenTelemetrySource("udp://127.0.0.1:0?format=mavlink", TelemetrySourceOptions());
  source->Start();
  UdpTelemetrySender sender("udp://127.0.0.1:" + std::to_string(source->local_port()));
  TelemetryEncoderOptions options;
  options.format = TelemetryFormat::kMavlink;
  TelemetryEncoder encoder(options);
  const std::vector<GpsFix> fixes = Flight(5);
  for (const GpsFix& f : fixes) ASSERT_TRUE(sender.Send(encoder.Encode(f)));
  std::vector<TelemetryFix> got;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (got.size() < fixes.size() && std::chrono::steady_clock::now() < deadline) {
    if (auto f = source->TryPop()) {
      got.push_back(*f);
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  source->Stop();
  ExpectSameFixes(fixes, got, 0.0010001, true);
  EXPECT_EQ(sender.datagrams(), 5);
}

TEST(TelemetryEncoderTest, SenderUrlErrors) {
  EXPECT_THROW(UdpTelemetrySender("tcp://127.0.0.1:5760"), InputError);
  EXPECT_THROW(UdpTelemetrySender("udp://localhost:14551"), InputError);
  EXPECT_THROW(UdpTelemetrySender("udp://127.0.0.1:0"), InputError);
  // Nobody listening is not an error for UDP.
  UdpTelemetrySender sender("udp://127.0.0.1:9");
  sender.Send("x");
  sender.Send("y");
}

}  // namespace
}  // namespace orthofuse
