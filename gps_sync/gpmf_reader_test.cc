#include "gps_sync/gpmf_reader.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gps_sync/gpmf_test_util.h"

namespace orthofuse {
namespace {

using namespace gpmf_testing;  // NOLINT: test-only builders

const TimestampNs kGpsu = UtcToUnixNs(2023, 6, 15, 10, 30, 0.0) + 500000000;  // GPSU below

Bytes Gpsu() {
  const std::string t = "230615103000.500";
  return Klv("GPSU", 'U', 16, 1, Bytes(t.begin(), t.end()));
}

// A HERO-style GPS5 stream: 4 samples at 47.39765xx N, 8.54432xx E, 512.345 m + k.
Bytes Gps5Stream(int fix = 3, int dop_x100 = 150) {
  std::vector<int64_t> gps5;
  for (int k = 0; k < 4; ++k) {
    gps5.insert(gps5.end(), {473976541 + 100 * k, 85443210 - 50 * k, 512345 + 1000 * k,
                             4500 + k, 470 + k});
  }
  return Nest("STRM", {Int32s("TSMP", 'L', {100}, 1),
                       Text("STNM", "GPS (Lat., Long., Alt., 2D speed, 3D speed)"),
                       Int32s("GPSF", 'L', {fix}, 1), Gpsu(),
                       Uint16("GPSP", dop_x100), Text("UNIT", "degdegm\0\0m/sm/s"),
                       Int32s("SCAL", 'l', {10000000, 10000000, 1000, 1000, 100}, 1),
                       Int32s("GPS5", 'l', gps5, 5)});
}

// An accelerometer stream the GPS reader must step over.
Bytes AcclStream() {
  Bytes accl;
  for (int k = 0; k < 6; ++k) Put(&accl, static_cast<uint64_t>(1000 + k), 2);
  return Nest("STRM", {Klv("SCAL", 's', 2, 1, Bytes{0x01, 0xa2}), Klv("ACCL", 's', 6, 2, accl)});
}

Bytes Device(const std::vector<Bytes>& streams) {
  std::vector<Bytes> children = {Int32s("DVID", 'L', {1}, 1), Text("DVNM", "Camera")};
  children.insert(children.end(), streams.begin(), streams.end());
  return Nest("DEVC", children);
}

GpmfPayload Payload(Bytes bytes, double t_v_s, double duration_s = 1.0) {
  GpmfPayload p;
  p.bytes = std::move(bytes);
  p.t_v_ns = SecondsToNs(t_v_s);
  p.duration_ns = SecondsToNs(duration_s);
  return p;
}

TEST(GpmfReader, Gps5WithScalAndGpsuGivesKnownValues) {
  InputReport report;
  const std::vector<GpmfGpsSample> s =
      ParseGpmfGps(Payload(Device({AcclStream(), Gps5Stream()}), 2.0), &report);
  EXPECT_TRUE(report.issues.empty()) << report.BriefReport();
  ASSERT_EQ(s.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(s[k].key, "GPS5");
    EXPECT_NEAR(s[k].lat_deg, 47.3976541 + 1e-5 * k, 1e-9);
    EXPECT_NEAR(s[k].lon_deg, 8.5443210 - 5e-6 * k, 1e-9);
    EXPECT_NEAR(s[k].alt_m, 512.345 + k, 1e-9);
    EXPECT_NEAR(s[k].speed_2d_mps, 4.5 + 0.001 * k, 1e-9);
    EXPECT_NEAR(s[k].speed_3d_mps, 4.7 + 0.01 * k, 1e-9);
    EXPECT_EQ(s[k].fix, 3);
    EXPECT_DOUBLE_EQ(s[k].dop, 1.5);
    // 4 samples spread over the 1 s payload: 250 ms apart on both clocks.
    EXPECT_EQ(s[k].t_v_ns, int64_t{2000000000} + 250000000 * k);
    EXPECT_EQ(s[k].t_g_ns, kGpsu + 250000000 * k);
  }
}

// GPS9 (HERO11+): a '?' struct typed by TYPE "lllllllSS", each sample with its own time.
Bytes Gps9Stream() {
  const int64_t days = (UtcToUnixNs(2023, 6, 15, 0, 0, 0.0) - UtcToUnixNs(2000, 1, 1, 0, 0, 0.0)) /
                       (86400 * kNsPerSecond);
  Bytes samples;
  const int fixes[2] = {3, 0};
  for (int k = 0; k < 2; ++k) {
    for (const int64_t v : {int64_t{-337654321} - k, int64_t{1512345678} + k, int64_t{-12500} + k,
                            int64_t{2500}, int64_t{260}, days, int64_t{37860500} + 100 * k}) {
      Put(&samples, static_cast<uint64_t>(v), 4);
    }
    Put(&samples, 210, 2);  // DOP 2.1
    Put(&samples, static_cast<uint64_t>(fixes[k]), 2);
  }
  return Nest("STRM", {Text("TYPE", "lllllllSS"),
                       Int32s("SCAL", 'l', {10000000, 10000000, 1000, 1000, 100, 1, 1000, 100, 1}, 1),
                       Klv("GPS9", '?', 32, 2, samples)});
}

TEST(GpmfReader, Gps9TypedStructGivesPerSampleTimes) {
  InputReport report;
  const std::vector<GpmfGpsSample> s = ParseGpmfGps(Payload(Device({Gps9Stream()}), 5.0, 0.2), &report);
  EXPECT_TRUE(report.issues.empty()) << report.BriefReport();
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].key, "GPS9");
  EXPECT_NEAR(s[0].lat_deg, -33.7654321, 1e-9);
  EXPECT_NEAR(s[1].lon_deg, 151.2345679, 1e-9);
  EXPECT_NEAR(s[1].alt_m, -12.499, 1e-9);
  EXPECT_NEAR(s[0].speed_3d_mps, 2.6, 1e-9);
  EXPECT_DOUBLE_EQ(s[0].dop, 2.1);
  EXPECT_EQ(s[0].fix, 3);
  EXPECT_EQ(s[1].fix, 0);
  EXPECT_EQ(s[0].t_g_ns, UtcToUnixNs(2023, 6, 15, 10, 31, 0.0) + 500000000);
  EXPECT_EQ(s[1].t_g_ns, UtcToUnixNs(2023, 6, 15, 10, 31, 0.0) + 600000000);
  EXPECT_EQ(s[1].t_v_ns, 5100000000);  // 2 samples over 0.2 s
}

TEST(GpmfReader, ReadPayloadsSkipsSamplesWithoutLockAndTimesByNextPayload) {
  std::vector<GpmfPayload> payloads = {Payload(Device({Gps9Stream()}), 1.0, 0.0),
                                       Payload(Device({Gps5Stream()}), 0.0, 0.0)};
  const GpsLog log = ReadGpmfPayloads(payloads, "clip.mp4", GpsReaderOptions());
  EXPECT_EQ(log.format, "gpmf");
  ASSERT_EQ(log.fixes.size(), 5u);  // 4 GPS5 + the GPS9 sample with a lock
  EXPECT_EQ(log.report.records_skipped, 1);
  ASSERT_EQ(log.report.issues.size(), 1u);
  EXPECT_NE(log.report.issues[0].message.find("no GPS lock (fix 0)"), std::string::npos)
      << log.report.issues[0].ToString();
  // The GPS5 payload starts at 0 and has no duration: the next payload, 1 s later, bounds it.
  EXPECT_EQ(*log.fixes[1].t_v_ns, 250000000);
  EXPECT_EQ(log.fixes[0].alt_ref, AltitudeReference::kEllipsoid);
  EXPECT_NEAR(log.fixes[0].alt_m, 512.345, 1e-9);
}

// GPSA "MSLV" (newer cameras): the altitudes are above mean sea level.
TEST(GpmfReader, GpsaMslvMakesAltitudesMsl) {
  std::vector<int64_t> gps5 = {473976541, 85443210, 512345, 4500, 470};
  const Bytes stream = Nest("STRM", {Int32s("GPSF", 'L', {3}, 1), Gpsu(), Uint16("GPSP", 150),
                                     Klv("GPSA", 'F', 4, 1, Bytes{'M', 'S', 'L', 'V'}),
                                     Int32s("SCAL", 'l', {10000000, 10000000, 1000, 1000, 100}, 1),
                                     Int32s("GPS5", 'l', gps5, 5)});
  const GpsLog msl = ReadGpmfPayloads({Payload(Device({stream}), 0.0)}, "msl.mp4", GpsReaderOptions());
  ASSERT_EQ(msl.fixes.size(), 1u);
  EXPECT_EQ(msl.fixes[0].alt_ref, AltitudeReference::kMeanSeaLevel);
  EXPECT_NEAR(msl.fixes[0].alt_m, 512.345, 1e-9);
  const GpsLog wgs = ReadGpmfPayloads({Payload(Device({Gps5Stream()}), 0.0)}, "wgs.mp4", GpsReaderOptions());
  EXPECT_EQ(wgs.fixes[0].alt_ref, AltitudeReference::kEllipsoid);
}

TEST(GpmfReader, LowQualityGps5IsSkipped) {
  EXPECT_THROW(ReadGpmfPayloads({Payload(Device({Gps5Stream(0)}), 0.0)}, "nolock.mp4", GpsReaderOptions()),
               InputError);
  try {
    ReadGpmfPayloads({Payload(Device({Gps5Stream(3, 2500)}), 0.0)}, "dop.mp4", GpsReaderOptions());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("DOP 25 above 10"), std::string::npos) << e.what();
  }
}

// The first issue of parsing `bytes`, as "message @ byte offset".
std::string FirstIssue(const Bytes& bytes, size_t* samples) {
  InputReport report;
  report.file = "t";
  GpmfPayload p = Payload(bytes, 0.0);
  p.file_offset = 1000;
  *samples = ParseGpmfGps(p, &report).size();
  if (report.issues.empty()) return "";
  return report.issues[0].message + " @" + std::to_string(report.issues[0].where.byte_offset);
}

TEST(GpmfReader, BrokenKlvsAreReportedWithTheirByteOffset) {
  const Bytes good = Device({Gps5Stream()});
  size_t n = 0;
  // Cut inside the GPS5 values: the device and stream are truncated, GPS5 runs past them.
  Bytes cut(good.begin(), good.end() - 12);
  const std::string cut_issue = FirstIssue(cut, &n);
  EXPECT_EQ(n, 0u);
  EXPECT_EQ(cut_issue.rfind("GPMF DEVC: container truncated, ", 0), 0u) << cut_issue;
  InputReport report;
  ParseGpmfGps(Payload(cut, 0.0), &report);
  ASSERT_GE(report.issues.size(), 3u);
  EXPECT_NE(report.issues[2].message.find("GPS5: size 20 x 4 = 80 bytes runs past its container"),
            std::string::npos) << report.issues[2].message;
  EXPECT_EQ(report.issues[2].where.byte_offset, static_cast<int64_t>(good.size() - 88));
  // GPS5 with a struct size that is no multiple of int32.
  Bytes odd = Device({Nest("STRM", {Gpsu(),
                                    Klv("GPS5", 'l', 18, 2, Bytes(36, 1))})});
  EXPECT_NE(FirstIssue(odd, &n).find("GPS5: struct size 18 is not a multiple of type 'l'"),
            std::string::npos);
  // SCAL with too few divisors; an unknown type (stepped over: the GPS5 after it is read).
  Bytes scal = Device({Nest("STRM", {Int32s("SCAL", 'l', {1, 2}, 1), Int32s("GPS5", 'l', std::vector<int64_t>(5, 7), 5)})});
  EXPECT_NE(FirstIssue(scal, &n).find("SCAL has 2 values for 5 fields"), std::string::npos);
  Bytes unknown = Gps5Stream();
  Bytes junk = Klv("JUNK", 'Z', 4, 1, Bytes(4, 9));
  unknown.insert(unknown.begin() + 8, junk.begin(), junk.end());
  unknown[7] = static_cast<uint8_t>(unknown[7] + 3);  // the STRM grows by the 12 bytes
  EXPECT_EQ(FirstIssue(Device({unknown}), &n), "GPMF JUNK: unknown type 0x5a, KLV skipped @" +
                                                   std::to_string(1000 + 20 + 16 + 8));
  EXPECT_EQ(n, 4u);
  // A bad GPSU: the GPS5 samples have no time and are dropped.
  Bytes bad_time = Device({Nest("STRM", {Text("GPSU", "23061510xx00.500"),
                                         Int32s("GPS5", 'l', std::vector<int64_t>(5, 7), 5)})});
  EXPECT_EQ(FirstIssue(bad_time, &n).rfind("GPMF GPSU: not a", 0), 0u);
  EXPECT_EQ(n, 0u);
  // Not GPMF at all.
  EXPECT_EQ(FirstIssue(Bytes{0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08}, &n),
            "GPMF not a GPMF key (non-ASCII FourCC); rest of the container skipped @1000");
}

// Seeded random corruption of a valid payload: every outcome is a report (or, with no fix
// left, an InputError), never a crash, and every fix kept is a valid position.
TEST(GpmfReader, CorruptedPayloadsNeverCrash) {
  const Bytes good = Device({AcclStream(), Gps5Stream(), Gps9Stream()});
  std::mt19937 rng(1234);
  int64_t issues = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    Bytes b = good;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) b[rng() % b.size()] = static_cast<uint8_t>(rng());
    if (trial % 3 == 0) b.resize(rng() % b.size());
    InputReport report;
    ASSERT_NO_THROW(ParseGpmfGps(Payload(b, 0.0), &report));
    issues += static_cast<int64_t>(report.issues.size());
    try {
      const GpsLog log = ReadGpmfPayloads({Payload(b, 0.0)}, "fuzz", GpsReaderOptions());
      for (const GpsFix& f : log.fixes) {
        ASSERT_TRUE(std::isfinite(f.lat_deg) && std::abs(f.lat_deg) <= 90.0) << trial;
        ASSERT_TRUE(std::isfinite(f.lon_deg) && std::abs(f.lon_deg) <= 180.0) << trial;
      }
    } catch (const InputError&) {
    }
  }
  EXPECT_GT(issues, 1000);  // corruption is seen and reported, not silently accepted
}

}  // namespace
}  // namespace orthofuse
