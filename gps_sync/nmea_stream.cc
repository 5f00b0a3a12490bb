#include "gps_sync/nmea_stream.h"

#include <glog/logging.h>

#include <cmath>

#include "gps_sync/gps_reader_util.h"

namespace orthofuse {
namespace {

constexpr TimestampNs kDayNs = 86400 * kNsPerSecond;

// A line for a message: at most 100 characters, bytes outside printable ASCII as \xHH.
std::string Printable(std::string_view text) {
  std::string out;
  for (size_t i = 0; i < text.size() && i < 100; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c >= 32 && c < 127) {
      out.push_back(static_cast<char>(c));
    } else {
      static const char kHex[] = "0123456789ABCDEF";
      out += "\\x";
      out.push_back(kHex[c >> 4]);
      out.push_back(kHex[c & 15]);
    }
  }
  if (text.size() > 100) out += "...";
  return out;
}

}  // namespace

bool NmeaStreamOptions::Check(std::string* reason) const {
  if (!(max_hacc_m > 0.0)) {
    *reason = "max_hacc_m: must be > 0, got " + gps_internal::FormatNumber(max_hacc_m);
    return false;
  }
  if (max_line_bytes < 16) {
    *reason = "max_line_bytes: must be >= 16, got " + std::to_string(max_line_bytes);
    return false;
  }
  return true;
}

NmeaStreamParser::NmeaStreamParser(const NmeaStreamOptions& options) : options_(options) {}

void NmeaStreamParser::Feed(const char* data, size_t size, const ArrivalStamp& arrival,
                            std::vector<TelemetryFix>* out) {
  stats_.bytes += static_cast<int64_t>(size);
  for (size_t i = 0; i < size; ++i) {
    const char c = data[i];
    if (c == '\n' || c == '\r') {
      if (!overlong_) Line(arrival, out);
      overlong_ = false;
      line_.clear();
      continue;
    }
    if (overlong_) continue;
    if (line_.size() >= options_.max_line_bytes) {
      ++stats_.overlong;
      ++stats_.lines;
      Issue("line " + std::to_string(stats_.lines) + ": longer than " +
            std::to_string(options_.max_line_bytes) + " bytes (not NMEA); dropped up to its end");
      overlong_ = true;
      line_.clear();
      continue;
    }
    line_.push_back(c);
  }
}

void NmeaStreamParser::EndOfDatagram(const ArrivalStamp& arrival,
                                     std::vector<TelemetryFix>* out) {
  if (!overlong_) Line(arrival, out);
  overlong_ = false;
  line_.clear();
}

std::vector<std::string> NmeaStreamParser::TakeIssues() {
  std::vector<std::string> out;
  out.swap(issues_);
  return out;
}

void NmeaStreamParser::Issue(std::string text) {
  if (issues_.size() < kMaxIssues) issues_.push_back(std::move(text));
}

void NmeaStreamParser::Line(const ArrivalStamp& arrival, std::vector<TelemetryFix>* out) {
  if (gps_internal::Trim(line_).empty()) return;
  ++stats_.lines;
  const size_t dollar = line_.find_last_of("$!");
  if (dollar == std::string::npos) {
    ++stats_.malformed;
    Issue("line " + std::to_string(stats_.lines) + ": not an NMEA sentence (no '$'): '" +
          Printable(line_) + "'");
    return;
  }
  const std::string_view text = gps_internal::Trim(std::string_view(line_).substr(dollar));
  NmeaSentence s;
  std::string reason;
  if (!DecodeNmeaSentence(text, options_.require_checksum, &s, &reason)) {
    if (reason.rfind("checksum", 0) == 0 || reason.rfind("no checksum", 0) == 0) {
      ++stats_.bad_checksum;
    } else {
      ++stats_.malformed;
    }
    Issue("line " + std::to_string(stats_.lines) + ": " + reason + ": '" + Printable(text) + "'");
    return;
  }
  ++stats_.sentences;
  Use(s, arrival, out);
}

void NmeaStreamParser::Use(const NmeaSentence& s, const ArrivalStamp& arrival,
                           std::vector<TelemetryFix>* out) {
  if (s.type == NmeaType::kOther) return;
  if (held_ && held_->fix.fix.t_g_ns != s.tod_ns) Emit(out);  // a new epoch began
  if (s.type == NmeaType::kRmc) {
    if (s.rmc_dated) {
      have_rmc_ = true;
      rmc_tod_ns_ = s.tod_ns;
      rmc_day_start_ns_ = s.rmc_day_start_ns;
    }
  } else if (s.type == NmeaType::kGga) {
    if (held_) Emit(out);  // two GGAs of the same time: the first is complete
    held_ = Held{TelemetryFix{s.fix, arrival}};
    if (early_gst_ && early_gst_->tod_ns == s.tod_ns) {
      held_->fix.fix.hacc_m = early_gst_->gst_hacc_m;
      held_->fix.fix.vacc_m = early_gst_->gst_vacc_m;
    }
    early_gst_.reset();
  } else if (s.type == NmeaType::kGst) {
    if (!held_) {
      early_gst_ = s;  // a receiver that sends GST before GGA
    } else if (!held_->fix.fix.hacc_m) {
      held_->fix.fix.hacc_m = s.gst_hacc_m;
      held_->fix.fix.vacc_m = s.gst_vacc_m;
      Emit(out);  // GST ends the epoch's position sentences
    }
  }
}

void NmeaStreamParser::Flush(std::vector<TelemetryFix>* out) {
  if (held_) Emit(out);
}

void NmeaStreamParser::Emit(std::vector<TelemetryFix>* out) {
  TelemetryFix f = std::move(held_->fix);
  held_.reset();
  const TimestampNs tod = f.fix.t_g_ns;
  if (have_rmc_) {
    f.fix.t_g_ns = tod + NmeaDayOf(tod, rmc_tod_ns_, rmc_day_start_ns_);
  } else if (options_.require_date) {
    ++stats_.undated;
    return;
  } else {
    if (undated_prev_tod_ns_ >= 0 && tod < undated_prev_tod_ns_ - kDayNs / 2) {
      undated_day_ns_ += kDayNs;
    }
    undated_prev_tod_ns_ = tod;
    f.fix.t_g_ns = tod + undated_day_ns_;
  }
  if (f.fix.hacc_m && *f.fix.hacc_m > options_.max_hacc_m) {
    ++stats_.inaccurate;
    return;
  }
  ++stats_.fixes;
  f.fix.source_line = stats_.sentences;
  out->push_back(std::move(f));
}

}  // namespace orthofuse
