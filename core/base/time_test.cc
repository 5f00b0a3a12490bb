#include "core/base/time.h"

#include <gtest/gtest.h>

namespace orthofuse {
namespace {

TEST(Time, ParseSecondsIsExact) {
  TimestampNs ns = 0;
  ASSERT_TRUE(ParseSeconds("1455008967.200000", &ns));
  EXPECT_EQ(ns, 1455008967200000000LL);
  ASSERT_TRUE(ParseSeconds("-0.5", &ns));
  EXPECT_EQ(ns, -500000000LL);
  ASSERT_TRUE(ParseSeconds(" 12.0000000019 ", &ns));  // past 9 decimals: truncated
  EXPECT_EQ(ns, 12000000001LL);
  ASSERT_TRUE(ParseSeconds("3", &ns));
  EXPECT_EQ(ns, 3000000000LL);
}

TEST(Time, ParseSecondsRejectsGarbage) {
  TimestampNs ns = 0;
  for (const char* bad : {"", "abc", "1.2.3", "1e5", "--1", ".", "12a"}) {
    EXPECT_FALSE(ParseSeconds(bad, &ns)) << bad;
  }
}

TEST(Time, FormatRoundTrips) {
  for (TimestampNs ns : {0LL, 1LL, -1LL, 1455008967200000000LL, -2500000001LL}) {
    TimestampNs back = 0;
    ASSERT_TRUE(ParseSeconds(FormatSeconds(ns), &back));
    EXPECT_EQ(back, ns);
  }
  EXPECT_EQ(FormatSeconds(-500000000LL), "-0.500000000");
}

TEST(Time, UtcToUnix) {
  EXPECT_EQ(UtcToUnixNs(1970, 1, 1, 0, 0, 0.0), 0);
  // 2016-02-09 09:09:26 UTC = 1455008966 (phantom3-village's first frame time).
  EXPECT_EQ(UtcToUnixNs(2016, 2, 9, 9, 9, 26.0), 1455008966LL * kNsPerSecond);
  EXPECT_EQ(UtcToUnixNs(2000, 3, 1, 0, 0, 0.25), 951868800LL * kNsPerSecond + 250000000LL);
}

TEST(Time, UnixToUtcInvertsUtcToUnix) {
  for (const TimestampNs t : {0LL, 1455008966000000000LL, 951868800250000000LL, -1LL,
                              1780000002500000000LL}) {
    const CivilTime c = UnixNsToUtc(t);
    EXPECT_EQ(UtcToUnixNs(c.year, c.month, c.day, c.hour, c.minute, c.second), t) << t;
  }
  const CivilTime c = UnixNsToUtc(1455008966000000000LL);  // 2016-02-09 09:09:26
  EXPECT_EQ(c.year, 2016);
  EXPECT_EQ(c.month, 2);
  EXPECT_EQ(c.day, 9);
  EXPECT_EQ(c.hour, 9);
  EXPECT_EQ(c.minute, 9);
  EXPECT_DOUBLE_EQ(c.second, 26.0);
}

TEST(Time, SecondsConversions) {
  EXPECT_EQ(SecondsToNs(1.5), 1500000000LL);
  EXPECT_EQ(SecondsToNs(-0.000000001), -1);
  EXPECT_DOUBLE_EQ(NsToSeconds(2500000000LL), 2.5);
}

}  // namespace
}  // namespace orthofuse
