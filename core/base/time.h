#pragma once

#include <cmath>
#include <cstdint>
#include <string>

namespace orthofuse {

// A point in time in integer nanoseconds. Internally every clock is kept this way; seconds
// as double appear only at the edges (files, CLI). Which clock a value is on is said by its
// name: t_v (video/frame clock) or t_g (GPS clock), with t_g = t_v + t_vg.
using TimestampNs = int64_t;
// A signed span of time in nanoseconds.
using DurationNs = int64_t;

constexpr int64_t kNsPerSecond = 1000000000;

// Seconds (double) to nanoseconds, rounded to the nearest nanosecond. Finite input only.
inline TimestampNs SecondsToNs(double seconds) {
  return static_cast<TimestampNs>(std::llround(seconds * 1e9));
}

// Nanoseconds to seconds as double (loses sub-microsecond precision past ~100 days).
inline double NsToSeconds(TimestampNs ns) { return static_cast<double>(ns) * 1e-9; }

// Formats a timestamp in seconds with 9 decimals, exact (no floating point), e.g.
// "1455008966.000000000" or "-0.500000000".
std::string FormatSeconds(TimestampNs ns);

// Parses a decimal seconds string ("1455008966.2", "-3", "12.000000001") exactly into
// nanoseconds, without going through double. Returns false on anything else.
bool ParseSeconds(const std::string& text, TimestampNs* ns);

// Nanoseconds since the Unix epoch of a civil date and time in UTC.
// year >= 1970; month 1..12; day 1..31; no validation beyond that the fields are in range.
TimestampNs UtcToUnixNs(int year, int month, int day, int hour, int minute, double second);

// A civil date and time in UTC, as UtcToUnixNs takes it.
struct CivilTime {
  int year, month, day, hour, minute;
  double second;  // with its fraction, [0, 60)
};

// The inverse of UtcToUnixNs: the UTC civil time of a Unix timestamp (any sign).
CivilTime UnixNsToUtc(TimestampNs t_ns);

}  // namespace orthofuse
