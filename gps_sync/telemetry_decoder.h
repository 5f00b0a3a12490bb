#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "gps_sync/mavlink.h"
#include "gps_sync/mavlink_gps.h"
#include "gps_sync/nmea_stream.h"
#include "gps_sync/telemetry_fix.h"

namespace orthofuse {

// The byte format of a telemetry stream.
enum class TelemetryFormat {
  kAuto,     // decided by the first verified unit: a MAVLink packet (0xFE/0xFD) or a '$' sentence
  kNmea,     // NMEA 0183 sentences
  kMavlink,  // MAVLink v1/v2 packets
};

// "auto", "nmea", "mavlink".
const char* ToString(TelemetryFormat format);
// Parses those spellings; false for anything else.
bool ParseTelemetryFormat(const std::string& text, TelemetryFormat* format);

// How a TelemetryDecoder reads bytes. Plain data.
struct TelemetryDecoderOptions {
  TelemetryFormat format = TelemetryFormat::kAuto;  // the stream's format, or kAuto to sniff
  NmeaStreamOptions nmea;                           // for NMEA streams
  MavlinkGpsOptions mavlink;                        // for MAVLink streams

  // True when every field is in range; otherwise false with "field: why" in *reason.
  bool Check(std::string* reason) const;
};

// Counters of a TelemetryDecoder, over both formats.
struct TelemetryDecoderStats {
  TelemetryFormat format = TelemetryFormat::kAuto;  // kAuto until the format is known
  int64_t bytes = 0;     // bytes fed
  int64_t packets = 0;   // verified units: MAVLink packets with a good CRC, NMEA sentences
  int64_t fixes = 0;     // fixes produced
  int64_t bad_crc = 0;   // MAVLink bad CRCs + NMEA bad checksums
  MavlinkParserStats mavlink;
  MavlinkGpsStats mavlink_gps;
  NmeaStreamStats nmea;
};

// Bytes of one telemetry stream in, TelemetryFix out. In kAuto it feeds both parsers until
// one of them verifies a unit (a MAVLink packet with a good CRC of a known id, or an NMEA
// GGA/RMC/GST sentence), then keeps only that one. Not thread-safe: one owner (the
// source's reader thread).
class TelemetryDecoder {
 public:
  explicit TelemetryDecoder(const TelemetryDecoderOptions& options = TelemetryDecoderOptions());

  // Parses `size` bytes that arrived at `arrival`; appends the fixes they complete.
  void Feed(const uint8_t* data, size_t size, const ArrivalStamp& arrival,
            std::vector<TelemetryFix>* out);
  // The end of a UDP datagram: nothing spans datagrams (NMEA: a last line without a line
  // end is complete; MAVLink: a partial packet is truncated).
  void EndOfDatagram(const ArrivalStamp& arrival, std::vector<TelemetryFix>* out);
  // The stream has been idle: emit what is held (an NMEA GGA waiting for its epoch's end).
  void Flush(std::vector<TelemetryFix>* out);

  // The format in use (kAuto while still sniffing).
  TelemetryFormat format() const { return format_; }
  TelemetryDecoderStats stats() const;

  // The rejected packets and lines since the last call (MavlinkParser::TakeIssues,
  // NmeaStreamParser::TakeIssues), of the format in use. While the format is still being
  // sniffed nothing is returned (the wrong parser's complaints are noise), unless no unit
  // has been recognised in the first kSniffBytes: then one line saying so with the first
  // bytes, and from then on both parsers' issues.
  std::vector<std::string> TakeIssues();
  static constexpr int64_t kSniffBytes = 4096;

 private:
  void DrainMavlink(const ArrivalStamp& arrival, std::vector<TelemetryFix>* out);
  void Decide();

  TelemetryDecoderOptions options_;
  TelemetryFormat format_;
  MavlinkParser mavlink_;
  MavlinkGpsDecoder mavlink_gps_;
  NmeaStreamParser nmea_;
  int64_t bytes_ = 0;
  bool sniff_warned_ = false;
  std::string first_bytes_;  // hex of the first bytes, for the sniffing warning
};

}  // namespace orthofuse
