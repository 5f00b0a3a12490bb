#include "gps_sync/srt_reader.h"

#include <glog/logging.h>

#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>
#include <optional>

#include "gps_sync/gps_reader_util.h"

namespace orthofuse {
namespace {

using gps_internal::ParseFiniteDouble;
using gps_internal::Trim;

// What one subtitle block says, before the file-level choices (clock, altitude) are made.
struct SrtBlock {
  int64_t line = 0;                    // first line of the block
  std::string label;                   // "block 12" (its index) for messages
  std::optional<TimestampNs> t_v_ns;   // subtitle start
  std::optional<TimestampNs> local_ns; // date-time line, local time read as UTC
  std::optional<double> lat_deg, lon_deg, abs_alt_m, rel_alt_m;
  std::optional<Eigen::Vector3d> gimbal_ypr_deg, flight_ypr_deg;
  std::string error;                   // non-empty: unusable, and why
  std::string warning;                 // recovered oddity (e.g. trailing date-time digits)
};

bool IsDigit(char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; }
bool IsIndexLine(std::string_view s) {
  s = Trim(s);
  if (s.empty()) return false;
  for (const char c : s) {
    if (!IsDigit(c)) return false;
  }
  return true;
}

// Reads up to `max_digits` digits at s[*i]; false when there are fewer than `min_digits`.
bool Digits(std::string_view s, size_t* i, size_t min_digits, size_t max_digits, int64_t* v) {
  size_t n = 0;
  *v = 0;
  while (*i < s.size() && n < max_digits && IsDigit(s[*i])) {
    *v = *v * 10 + (s[(*i)++] - '0');
    ++n;
  }
  return n >= min_digits;
}

// "HH:MM:SS,mmm --> HH:MM:SS,mmm": the start time in ns.
bool ParseArrowLine(std::string_view s, TimestampNs* start_ns) {
  s = Trim(s);
  if (s.find("-->") == std::string_view::npos) return false;
  size_t i = 0;
  int64_t h = 0, m = 0, sec = 0, ms = 0;
  if (!Digits(s, &i, 1, 3, &h) || i >= s.size() || s[i++] != ':' || !Digits(s, &i, 2, 2, &m) ||
      i >= s.size() || s[i++] != ':' || !Digits(s, &i, 2, 2, &sec) || i >= s.size() ||
      (s[i] != ',' && s[i] != '.')) {
    return false;
  }
  ++i;
  if (!Digits(s, &i, 3, 3, &ms)) return false;
  *start_ns = ((h * 60 + m) * 60 + sec) * kNsPerSecond + ms * 1000000;
  return true;
}

// A date-time "YYYY-MM-DD HH:MM:SS[.fff | ,mmm[,uuu]]" (also "YYYY.M.D") starting at s[i].
// *extra gets anything after the microsecond group that still looks like digit groups.
bool ParseDateTimeAt(std::string_view s, size_t i, TimestampNs* ns, std::string* extra) {
  int64_t y = 0, mo = 0, d = 0, h = 0, mi = 0, sec = 0;
  if (!Digits(s, &i, 4, 4, &y) || i >= s.size() || (s[i] != '-' && s[i] != '.')) return false;
  const char sep = s[i++];
  if (!Digits(s, &i, 1, 2, &mo) || i >= s.size() || s[i++] != sep || !Digits(s, &i, 1, 2, &d) ||
      i >= s.size() || s[i++] != ' ' || !Digits(s, &i, 1, 2, &h) || i >= s.size() ||
      s[i++] != ':' || !Digits(s, &i, 2, 2, &mi) || i >= s.size() || s[i++] != ':' ||
      !Digits(s, &i, 2, 2, &sec)) {
    return false;
  }
  if (y < 1970 || y > gps_internal::kMaxYear || mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || sec > 60) {
    return false;
  }
  int64_t frac_ns = 0, group = 0;
  if (i + 1 < s.size() && s[i] == '.' && IsDigit(s[i + 1])) {
    const size_t begin = ++i;
    Digits(s, &i, 1, 9, &group);
    frac_ns = group;
    for (size_t n = i - begin; n < 9; ++n) frac_ns *= 10;
  } else if (i + 1 < s.size() && s[i] == ',' && IsDigit(s[i + 1])) {
    ++i;
    Digits(s, &i, 1, 3, &group);  // milliseconds
    frac_ns = group * 1000000;
    if (i + 1 < s.size() && s[i] == ',' && IsDigit(s[i + 1])) {
      ++i;
      Digits(s, &i, 1, 3, &group);  // microseconds
      frac_ns += group * 1000;
    }
  }
  const std::string_view rest = s.substr(i);
  const size_t end = rest.find_first_not_of("0123456789,");
  *extra = std::string(rest.substr(0, end));
  *ns = UtcToUnixNs(static_cast<int>(y), static_cast<int>(mo), static_cast<int>(d),
                    static_cast<int>(h), static_cast<int>(mi), 0.0) +
        sec * kNsPerSecond + frac_ns;
  return true;
}

bool FindDateTime(std::string_view s, TimestampNs* ns, std::string* extra) {
  for (size_t i = 0; i + 4 <= s.size(); ++i) {
    if ((i == 0 || !IsDigit(s[i - 1])) && IsDigit(s[i]) && ParseDateTimeAt(s, i, ns, extra)) {
      return true;
    }
  }
  return false;
}

// Position just after `key` followed by blanks and `delim`, for a key not glued to a
// preceding letter/digit/underscore; npos when absent.
size_t FindKey(std::string_view s, std::string_view key, char delim) {
  for (size_t at = s.find(key); at != std::string_view::npos; at = s.find(key, at + 1)) {
    if (at > 0 && (std::isalnum(static_cast<unsigned char>(s[at - 1])) || s[at - 1] == '_')) {
      continue;
    }
    size_t i = at + key.size();
    while (i < s.size() && s[i] == ' ') ++i;
    if (i < s.size() && s[i] == delim) return i + 1;
  }
  return std::string_view::npos;
}

// The number text starting at s[i] (after blanks): sign, digits, '.', exponent.
std::string_view NumberAt(std::string_view s, size_t i) {
  while (i < s.size() && s[i] == ' ') ++i;
  size_t j = i;
  while (j < s.size() && (IsDigit(s[j]) || s[j] == '-' || s[j] == '+' || s[j] == '.')) ++j;
  return s.substr(i, j - i);
}

// Value of "key : number"; sets *bad when the key is there but its value is not a number.
std::optional<double> KeyNumber(std::string_view s, std::string_view key, bool* bad) {
  const size_t i = FindKey(s, key, ':');
  if (i == std::string_view::npos) return std::nullopt;
  double v = 0.0;
  if (ParseFiniteDouble(NumberAt(s, i), &v)) return v;
  *bad = true;
  return std::nullopt;
}

// The comma-separated values inside "key (a, b, c)"; empty when absent.
std::vector<std::string_view> KeyTuple(std::string_view s, std::string_view key) {
  std::vector<std::string_view> parts;
  const size_t open = FindKey(s, key, '(');
  if (open == std::string_view::npos) return parts;
  const size_t close = s.find(')', open);
  if (close == std::string_view::npos) return parts;
  std::string_view inside = s.substr(open, close - open);
  for (size_t comma; (comma = inside.find(',')) != std::string_view::npos;) {
    parts.push_back(Trim(inside.substr(0, comma)));
    inside.remove_prefix(comma + 1);
  }
  parts.push_back(Trim(inside));
  return parts;
}

// "2.7°" → 2.7 (the degree sign is UTF-8 "\xC2\xB0").
bool ParseDegrees(std::string_view s, double* v) {
  if (s.size() >= 2 && s.substr(s.size() - 2) == "\xC2\xB0") s.remove_suffix(2);
  return ParseFiniteDouble(s, v);
}

// "F.PRY (pitch°, roll°, yaw°)" → (yaw, pitch, roll).
std::optional<Eigen::Vector3d> PitchRollYaw(std::string_view s, std::string_view key) {
  const std::vector<std::string_view> t = KeyTuple(s, key);
  double p = 0, r = 0, y = 0;
  if (t.size() != 3 || !ParseDegrees(t[0], &p) || !ParseDegrees(t[1], &r) ||
      !ParseDegrees(t[2], &y)) {
    return std::nullopt;
  }
  return Eigen::Vector3d(y, p, r);
}

// Position from "[latitude: ..] [longtitude: ..]" or "GPS(lon, lat, satellites)".
void ParsePosition(std::string_view s, SrtBlock* b) {
  bool bad = false;
  b->lat_deg = KeyNumber(s, "latitude", &bad);
  b->lon_deg = KeyNumber(s, "longtitude", &bad);
  if (!b->lon_deg) b->lon_deg = KeyNumber(s, "longitude", &bad);
  if (bad) b->error = "latitude/longitude value is not a number";
  if (b->lat_deg || b->lon_deg || bad) return;
  const std::vector<std::string_view> gps = KeyTuple(s, "GPS");
  if (gps.empty()) return;
  double lon = 0.0, lat = 0.0;
  if (gps.size() >= 2 && (gps[0] == "N/A" || gps[1] == "N/A")) {
    b->error = "GPS(N/A,N/A): no GPS lock";
  } else if (gps.size() < 2 || !ParseFiniteDouble(gps[0], &lon) ||
             !ParseFiniteDouble(gps[1], &lat)) {
    b->error = "GPS(...) does not hold longitude, latitude";
  } else {
    b->lat_deg = lat;
    b->lon_deg = lon;
  }
}

// "..., H 200.70m, ...": the relative height field of the Mini / P4 layouts.
std::optional<double> CommaFieldH(std::string_view s) {
  for (size_t at = s.find(", H "); at != std::string_view::npos; at = s.find(", H ", at + 1)) {
    const std::string_view num = NumberAt(s, at + 4);
    double v = 0.0;
    if (at + 4 + num.size() < s.size() && s[at + 4 + num.size()] == 'm' &&
        ParseFiniteDouble(num, &v)) {
      return v;
    }
  }
  return std::nullopt;
}

void ParseHeightsAndAttitude(std::string_view s, SrtBlock* b) {
  bool bad = false;
  b->abs_alt_m = KeyNumber(s, "abs_alt", &bad);
  if (!b->abs_alt_m) b->abs_alt_m = KeyNumber(s, "altitude", &bad);
  b->rel_alt_m = KeyNumber(s, "rel_alt", &bad);
  if (!b->rel_alt_m) b->rel_alt_m = KeyNumber(s, "BAROMETER", &bad);
  if (!b->rel_alt_m) b->rel_alt_m = KeyNumber(s, "Hb", &bad);
  if (!b->rel_alt_m) b->rel_alt_m = CommaFieldH(s);
  if (bad && b->error.empty()) b->error = "an altitude value is not a number";
  b->flight_ypr_deg = PitchRollYaw(s, "F.PRY");
  b->gimbal_ypr_deg = PitchRollYaw(s, "G.PRY");
  bool bad_gimbal = false;
  const auto yaw = KeyNumber(s, "gb_yaw", &bad_gimbal);
  const auto pitch = KeyNumber(s, "gb_pitch", &bad_gimbal);
  const auto roll = KeyNumber(s, "gb_roll", &bad_gimbal);
  if (yaw && pitch && roll) b->gimbal_ypr_deg = Eigen::Vector3d(*yaw, *pitch, *roll);
}

// Parses the lines of one block (no blank line among them).
SrtBlock ParseBlock(const std::vector<std::string>& lines, size_t begin, size_t end) {
  SrtBlock b;
  b.line = static_cast<int64_t>(begin) + 1;
  size_t i = begin;
  b.label = IsIndexLine(lines[i]) ? "block " + std::string(Trim(lines[i++])) : "block";
  std::string text;
  for (; i < end; ++i) {
    TimestampNs t = 0;
    if (!b.t_v_ns && ParseArrowLine(lines[i], &t)) {
      b.t_v_ns = t;
      continue;
    }
    std::string extra;
    if (!b.local_ns && FindDateTime(lines[i], &t, &extra)) {
      b.local_ns = t;
      if (!extra.empty()) b.warning = "ignored '" + extra + "' after the date-time";
    }
    text += lines[i];
    text += ' ';
  }
  ParsePosition(text, &b);
  ParseHeightsAndAttitude(text, &b);
  if (b.error.empty() && (!b.lat_deg || !b.lon_deg)) {
    b.error = b.lat_deg   ? "no longitude (truncated block?)"
              : b.lon_deg ? "no latitude (truncated block?)"
                          : "no GPS coordinates";
  }
  return b;
}

// Splits the file into blocks at blank lines, and also where an index line is directly
// followed by a subtitle time line (a missing blank line).
std::vector<SrtBlock> ParseBlocks(const std::vector<std::string>& lines) {
  std::vector<SrtBlock> blocks;
  size_t begin = 0;
  TimestampNs t = 0;
  for (size_t i = 0; i <= lines.size(); ++i) {
    const bool blank = i == lines.size() || Trim(lines[i]).empty();
    const bool new_block = !blank && i > begin && i + 1 < lines.size() &&
                           IsIndexLine(lines[i]) && ParseArrowLine(lines[i + 1], &t);
    if (blank || new_block) {
      const bool only_index = i == begin + 1 && IsIndexLine(lines[begin]);
      if (i > begin && !only_index) blocks.push_back(ParseBlock(lines, begin, i));
      begin = blank ? i + 1 : i;
    }
  }
  return blocks;
}

// Turns one block into a fix under the file-level clock choice; false + reason to skip.
bool BlockToFix(const SrtBlock& b, bool use_datetime, const GpsReaderOptions& options,
                GpsFix* fix, std::string* reason) {
  if (!b.error.empty()) {
    *reason = b.error;
    return false;
  }
  if (!gps_internal::CheckLatLon(*b.lat_deg, *b.lon_deg, reason)) return false;
  if (*b.lat_deg == 0.0 && *b.lon_deg == 0.0) {
    *reason = "latitude and longitude are 0,0 (no GPS lock)";
    return false;
  }
  const auto& clock = use_datetime ? b.local_ns : b.t_v_ns;
  if (!clock) {
    *reason = use_datetime ? "no date-time line" : "no subtitle time line";
    return false;
  }
  fix->t_g_ns = use_datetime ? *clock - int64_t{options.local_utc_offset_min} * 60 * kNsPerSecond
                             : *clock;
  fix->t_v_ns = b.t_v_ns;
  fix->lat_deg = *b.lat_deg;
  fix->lon_deg = *b.lon_deg;
  fix->rel_alt_m = b.rel_alt_m;
  const bool relative = options.dji_altitude == DjiAltitude::kRelative;
  const bool use_rel = b.rel_alt_m && (relative || !b.abs_alt_m);
  if (use_rel) {
    fix->alt_m = *b.rel_alt_m;
    fix->alt_ref = AltitudeReference::kRelative;
  } else if (b.abs_alt_m) {
    fix->alt_m = *b.abs_alt_m;
    fix->alt_ref = AltitudeReference::kMeanSeaLevel;
  } else {
    fix->alt_m = std::numeric_limits<double>::quiet_NaN();
    fix->alt_ref = AltitudeReference::kUnknown;
  }
  fix->gimbal_ypr_deg = b.gimbal_ypr_deg;
  fix->flight_ypr_deg = b.flight_ypr_deg;
  fix->source_line = b.line;
  return true;
}

// Turns the blocks of one file or track into a log: the clock choice is made over all of
// them, then each block gives a fix or a skipped record.
GpsLog BlocksToLog(const std::vector<SrtBlock>& blocks, const std::string& name,
                   const std::string& format, const GpsReaderOptions& options) {
  InputReport report;
  report.file = name;
  bool any_datetime = false;
  for (const SrtBlock& b : blocks) any_datetime = any_datetime || b.local_ns.has_value();
  const bool use_datetime = options.srt_clock == SrtClock::kDateTime && any_datetime;
  std::vector<GpsFix> fixes;
  for (const SrtBlock& b : blocks) {
    GpsFix fix;
    std::string reason;
    if (BlockToFix(b, use_datetime, options, &fix, &reason)) {
      if (!b.warning.empty()) report.Warn(b.line, b.label + ": " + b.warning);
      fixes.push_back(std::move(fix));
    } else {
      report.Skip(b.line, b.label + ": " + reason);
    }
  }
  // After the blocks, so that a file with no fix reports a skipped block first.
  if (options.srt_clock == SrtClock::kDateTime && !any_datetime) {
    report.Warn(0, "no date-time line in the file: t_g is the subtitle start time "
                   "(video clock)");
  }
  VLOG(1) << name << ": " << blocks.size() << " SRT blocks, clock "
          << (use_datetime ? "date-time" : "subtitle");
  return gps_internal::FinishLog(format, std::move(fixes), std::move(report),
                                 static_cast<int64_t>(blocks.size()), "SRT blocks",
                                 "no SRT telemetry blocks found");
}

}  // namespace

GpsLog ReadSrtText(const std::string& text, const std::string& name,
                   const GpsReaderOptions& options) {
  const std::vector<std::string> lines = gps_internal::SplitLines(text);
  const std::vector<SrtBlock> blocks = ParseBlocks(lines);
  if (text.empty()) throw InputError(name, "empty file");
  if (blocks.empty()) {
    throw InputError(name, "no SRT telemetry blocks found (" + std::to_string(lines.size()) +
                               " lines)");
  }
  return BlocksToLog(blocks, name, "srt", options);
}

GpsLog ReadSrtLog(const std::string& path, const GpsReaderOptions& options) {
  return ReadSrtText(gps_internal::ReadWholeFile(path), path, options);
}

GpsLog ReadSrtCues(const std::vector<SrtCue>& cues, const std::string& name,
                   const GpsReaderOptions& options) {
  std::vector<SrtBlock> blocks;
  for (const SrtCue& cue : cues) {
    const std::vector<std::string> lines = gps_internal::SplitLines(cue.text);
    SrtBlock b = lines.empty() ? SrtBlock() : ParseBlock(lines, 0, lines.size());
    if (lines.empty()) b.error = "empty subtitle";
    if (!cue.error.empty()) b.error = cue.error;
    b.line = cue.record;
    b.label = "subtitle " + std::to_string(cue.record) + " at " + FormatSeconds(cue.t_v_ns) + " s";
    b.t_v_ns = cue.t_v_ns;
    blocks.push_back(std::move(b));
  }
  if (blocks.empty()) throw InputError(name, "the subtitle track has no subtitle");
  GpsLog log = BlocksToLog(blocks, name, "srt-track", options);
  // A track has no lines: the "line" of its records is the subtitle's number.
  const std::string line_word = " (same time as line ";
  for (InputIssue& issue : log.report.issues) {
    const size_t at = issue.message.find(line_word);
    if (at != std::string::npos) issue.message.replace(at, line_word.size(), " (same time as subtitle ");
  }
  return log;
}

}  // namespace orthofuse
