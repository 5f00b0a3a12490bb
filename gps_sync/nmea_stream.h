#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "gps_sync/nmea_sentence.h"
#include "gps_sync/telemetry_fix.h"

namespace orthofuse {

// How NmeaStreamParser treats sentences. Plain data.
struct NmeaStreamOptions {
  bool require_checksum = true;  // sentences without "*hh" are skipped (a wrong one always is)
  double max_hacc_m = 50.0;      // fixes whose GST accuracy is worse are dropped, metres, > 0
  // GGAs before the first dated RMC are dropped (counted `undated`). false: they are timed
  // from 00:00 UTC of 1970-01-01 (a stand-in day, counting midnight rollovers), as
  // ReadNmeaLog does for a log without any RMC.
  bool require_date = true;
  size_t max_line_bytes = 512;  // a "line" longer than this is junk (NMEA's limit is 82)

  // True when every field is in range; otherwise false with "field: why" in *reason.
  bool Check(std::string* reason) const;
};

// What the parser has seen. Plain counters.
struct NmeaStreamStats {
  int64_t bytes = 0;
  int64_t lines = 0;          // non-empty lines seen
  int64_t sentences = 0;      // lines that decoded (checksum good or not required)
  int64_t bad_checksum = 0;   // lines with a wrong (or, when required, missing) checksum
  int64_t malformed = 0;      // other skipped lines: malformed GGA/RMC/GST, GGA without a fix
  int64_t overlong = 0;       // lines dropped for exceeding max_line_bytes
  int64_t fixes = 0;          // fixes produced
  int64_t undated = 0;        // GGAs dropped before any dated RMC (require_date)
  int64_t inaccurate = 0;     // GGAs dropped for a GST accuracy above max_hacc_m
};

// Incremental NMEA 0183 parser for byte streams (UDP datagrams, TCP, serial): splits lines
// (CR, LF or CRLF; junk before the last '$' of a line is dropped), verifies checksums and
// decodes with the same sentence decoder as ReadNmeaLog (nmea_sentence.h).
//
// A GGA is held until its epoch is complete, so that the GST (accuracy) and RMC (date) of
// the same time of day can join it: it is emitted when a sentence of another time of day
// arrives, when its GST arrives, or on Flush() (the reader calls it when the line has been
// idle). The date is that of the latest dated RMC, with the midnight rollover rule of
// ReadNmeaLog. The emitted fix carries the arrival stamp of the chunk that completed the
// GGA line, not the time it was emitted. Not thread-safe: one owner.
//
//   NmeaStreamParser parser;
//   std::vector<TelemetryFix> fixes;
//   parser.Feed(bytes, n, ArrivalStamp::Now(), &fixes);
//   parser.Flush(&fixes);   // after an idle period
class NmeaStreamParser {
 public:
  explicit NmeaStreamParser(const NmeaStreamOptions& options = NmeaStreamOptions());

  // Parses the complete lines `data` finishes; appends the fixes they complete to *out.
  void Feed(const char* data, size_t size, const ArrivalStamp& arrival,
            std::vector<TelemetryFix>* out);
  // The end of a datagram: a last line without a line end is parsed as complete.
  void EndOfDatagram(const ArrivalStamp& arrival, std::vector<TelemetryFix>* out);
  // Emits the held GGA, if any (the epoch is over: the line has been idle).
  void Flush(std::vector<TelemetryFix>* out);

  const NmeaStreamStats& stats() const { return stats_; }

  // What was skipped since the last call, one line per rejected line naming it by its
  // number in the stream: "line 17: checksum mismatch: ...: '$GPGGA,...*4F'". At most
  // kMaxIssues are held (the counters in stats() count them all).
  std::vector<std::string> TakeIssues();
  static constexpr size_t kMaxIssues = 32;

 private:
  void Line(const ArrivalStamp& arrival, std::vector<TelemetryFix>* out);
  void Use(const NmeaSentence& s, const ArrivalStamp& arrival, std::vector<TelemetryFix>* out);
  void Emit(std::vector<TelemetryFix>* out);
  void Issue(std::string text);

  struct Held {
    TelemetryFix fix;  // fix.t_g_ns holds the time of day
  };

  NmeaStreamOptions options_;
  NmeaStreamStats stats_;
  std::string line_;
  int64_t lines_ = 0;      // lines seen (1-based number of the current one)
  std::vector<std::string> issues_;
  bool overlong_ = false;  // dropping bytes up to the next line end
  std::optional<Held> held_;
  std::optional<NmeaSentence> early_gst_;  // a GST that came before its GGA
  bool have_rmc_ = false;
  TimestampNs rmc_tod_ns_ = 0, rmc_day_start_ns_ = 0;
  TimestampNs undated_day_ns_ = 0, undated_prev_tod_ns_ = -1;  // require_date == false
};

}  // namespace orthofuse
