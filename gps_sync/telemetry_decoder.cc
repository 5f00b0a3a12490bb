#include "gps_sync/telemetry_decoder.h"

#include <glog/logging.h>

namespace orthofuse {

const char* ToString(TelemetryFormat format) {
  switch (format) {
    case TelemetryFormat::kNmea: return "nmea";
    case TelemetryFormat::kMavlink: return "mavlink";
    case TelemetryFormat::kAuto: break;
  }
  return "auto";
}

bool ParseTelemetryFormat(const std::string& text, TelemetryFormat* format) {
  for (TelemetryFormat f :
       {TelemetryFormat::kAuto, TelemetryFormat::kNmea, TelemetryFormat::kMavlink}) {
    if (text == ToString(f)) {
      *format = f;
      return true;
    }
  }
  return false;
}

bool TelemetryDecoderOptions::Check(std::string* reason) const {
  std::string why;
  if (!nmea.Check(&why)) {
    *reason = "nmea." + why;
    return false;
  }
  if (!mavlink.Check(&why)) {
    *reason = "mavlink." + why;
    return false;
  }
  return true;
}

TelemetryDecoder::TelemetryDecoder(const TelemetryDecoderOptions& options)
    : options_(options),
      format_(options.format),
      mavlink_gps_(options.mavlink),
      nmea_(options.nmea) {}

void TelemetryDecoder::Feed(const uint8_t* data, size_t size, const ArrivalStamp& arrival,
                            std::vector<TelemetryFix>* out) {
  if (bytes_ == 0) first_bytes_ = HexBytes(data, size, 24);
  bytes_ += static_cast<int64_t>(size);
  if (format_ != TelemetryFormat::kMavlink) {
    nmea_.Feed(reinterpret_cast<const char*>(data), size, arrival, out);
  }
  if (format_ != TelemetryFormat::kNmea) {
    mavlink_.Feed(data, size);
    DrainMavlink(arrival, out);
  }
  Decide();
}

void TelemetryDecoder::EndOfDatagram(const ArrivalStamp& arrival,
                                     std::vector<TelemetryFix>* out) {
  if (format_ != TelemetryFormat::kMavlink) nmea_.EndOfDatagram(arrival, out);
  if (format_ != TelemetryFormat::kNmea) mavlink_.EndOfDatagram();
  Decide();
}

void TelemetryDecoder::Flush(std::vector<TelemetryFix>* out) {
  if (format_ != TelemetryFormat::kMavlink) nmea_.Flush(out);
}

void TelemetryDecoder::DrainMavlink(const ArrivalStamp& arrival,
                                    std::vector<TelemetryFix>* out) {
  while (auto packet = mavlink_.Next()) {
    if (auto fix = mavlink_gps_.Decode(*packet)) out->push_back(TelemetryFix{*fix, arrival});
  }
}

void TelemetryDecoder::Decide() {
  if (format_ != TelemetryFormat::kAuto) return;
  // The first verified unit decides; MAVLink first, as a '$' can be a byte of a payload.
  if (mavlink_.stats().good > 0) {
    format_ = TelemetryFormat::kMavlink;
  } else if (nmea_.stats().sentences > 0) {
    format_ = TelemetryFormat::kNmea;
  } else {
    return;
  }
  LOG(INFO) << "telemetry: the stream is " << ToString(format_);
  // The other parser's complaints about the bytes before the decision are noise.
  if (format_ == TelemetryFormat::kMavlink) nmea_.TakeIssues();
  if (format_ == TelemetryFormat::kNmea) mavlink_.TakeIssues();
}

std::vector<std::string> TelemetryDecoder::TakeIssues() {
  std::vector<std::string> out;
  if (format_ == TelemetryFormat::kAuto && bytes_ < kSniffBytes) return out;
  if (format_ == TelemetryFormat::kAuto && !sniff_warned_) {
    sniff_warned_ = true;
    out.push_back("no MAVLink packet (good CRC) or NMEA GGA/RMC/GST sentence in the first " +
                  std::to_string(bytes_) + " bytes; they begin " + first_bytes_ +
                  " (set the format explicitly: ?format=nmea or ?format=mavlink)");
  }
  if (format_ != TelemetryFormat::kNmea) {
    for (std::string& s : mavlink_.TakeIssues()) out.push_back(std::move(s));
  } else {
    mavlink_.TakeIssues();
  }
  if (format_ != TelemetryFormat::kMavlink) {
    for (std::string& s : nmea_.TakeIssues()) out.push_back(std::move(s));
  } else {
    nmea_.TakeIssues();
  }
  return out;
}

TelemetryDecoderStats TelemetryDecoder::stats() const {
  TelemetryDecoderStats s;
  s.format = format_;
  s.bytes = bytes_;
  s.mavlink = mavlink_.stats();
  s.mavlink_gps = mavlink_gps_.stats();
  s.nmea = nmea_.stats();
  const bool nmea = format_ != TelemetryFormat::kMavlink;
  const bool mav = format_ != TelemetryFormat::kNmea;
  s.packets = (nmea ? s.nmea.sentences : 0) + (mav ? s.mavlink.good : 0);
  s.fixes = (nmea ? s.nmea.fixes : 0) + (mav ? s.mavlink_gps.fixes : 0);
  s.bad_crc = (nmea ? s.nmea.bad_checksum : 0) + (mav ? s.mavlink.bad_crc : 0);
  return s;
}

}  // namespace orthofuse
