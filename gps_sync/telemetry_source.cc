#include "gps_sync/telemetry_source.h"

#include <glog/logging.h>

#include <algorithm>
#include <cstdio>

#include "core/base/input_error.h"
#include "gps_sync/gps_reader_util.h"
#include "gps_sync/telemetry_links.h"

namespace orthofuse {
namespace {

int DefaultPort(const std::string& scheme) {
  if (scheme == "udp") return 14551;
  if (scheme == "gpsd") return 2947;
  return 0;  // tcp: required
}

int ParsePort(const std::string& url, const std::string& text) {
  int64_t port = -1;
  if (!gps_internal::ParseUnsigned(text, &port) || port > 65535) {
    throw InputError(url, "port '" + text + "' is not 0..65535");
  }
  return static_cast<int>(port);
}

std::map<std::string, std::string> ParseQuery(const std::string& url, const std::string& text) {
  std::map<std::string, std::string> query;
  size_t begin = 0;
  while (begin <= text.size() && !text.empty()) {
    const size_t amp = std::min(text.find('&', begin), text.size());
    const std::string item = text.substr(begin, amp - begin);
    const size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw InputError(url, "query parameter '" + item + "' is not key=value");
    }
    const std::string key = item.substr(0, eq);
    if (key != "baud" && key != "format") {
      throw InputError(url, "unknown query parameter '" + key + "' (known: baud, format)");
    }
    query[key] = item.substr(eq + 1);
    begin = amp + 1;
  }
  return query;
}

void ParseHostPort(const std::string& url, const std::string& rest, TelemetryUrl* out) {
  const size_t colon = rest.rfind(':');
  out->host = colon == std::string::npos ? rest : rest.substr(0, colon);
  if (out->host.find(':') != std::string::npos || out->host.find('/') != std::string::npos) {
    throw InputError(url, "expected HOST:PORT after '//', got '" + rest + "' (IPv6 is not supported)");
  }
  if (out->host.empty()) out->host = "127.0.0.1";
  out->port = colon == std::string::npos ? DefaultPort(out->scheme)
                                         : ParsePort(url, rest.substr(colon + 1));
  if (out->port == 0 && out->scheme != "udp") {
    throw InputError(url, out->scheme + " needs a port, e.g. " + out->scheme + "://127.0.0.1:5760");
  }
}

}  // namespace

TelemetryUrl ParseTelemetryUrl(const std::string& url) {
  const size_t sep = url.find("://");
  if (sep == std::string::npos) {
    throw InputError(url, "not a telemetry URL (expected udp://, tcp://, serial:// or gpsd://)");
  }
  TelemetryUrl out;
  out.scheme = url.substr(0, sep);
  if (out.scheme != "udp" && out.scheme != "tcp" && out.scheme != "serial" &&
      out.scheme != "gpsd") {
    throw InputError(url, "unknown scheme '" + out.scheme + "' (known: udp, tcp, serial, gpsd)");
  }
  std::string rest = url.substr(sep + 3);
  const size_t q = rest.find('?');
  if (q != std::string::npos) {
    out.query = ParseQuery(url, rest.substr(q + 1));
    rest.resize(q);
  }
  if (out.scheme == "serial") {
    if (rest.empty() || rest.front() != '/') {
      throw InputError(url, "serial needs a device path, e.g. serial:///dev/ttyUSB0?baud=57600");
    }
    out.path = rest;
  } else {
    ParseHostPort(url, rest, &out);
  }
  if (const auto it = out.query.find("format"); it != out.query.end()) {
    TelemetryFormat format;
    if (!ParseTelemetryFormat(it->second, &format)) {
      throw InputError(url, "format '" + it->second + "' is not nmea, mavlink or auto");
    }
  }
  return out;
}

bool TelemetrySourceOptions::Check(std::string* reason) const {
  std::string why;
  if (!decoder.Check(&why)) {
    *reason = "decoder." + why;
    return false;
  }
  auto fail = [&](const std::string& text) {
    *reason = text;
    return false;
  };
  if (queue_capacity < 1) return fail("queue_capacity: must be >= 1");
  if (poll_timeout_ms < 1 || poll_timeout_ms > 200) {
    return fail("poll_timeout_ms: must be 1..200, got " + std::to_string(poll_timeout_ms));
  }
  if (reconnect_min_ms < 1) return fail("reconnect_min_ms: must be >= 1");
  if (reconnect_max_ms < reconnect_min_ms) return fail("reconnect_max_ms: must be >= reconnect_min_ms");
  if (connect_timeout_ms < 1) return fail("connect_timeout_ms: must be >= 1");
  if (idle_reconnect_ms != 0 && idle_reconnect_ms < 100) {
    return fail("idle_reconnect_ms: must be 0 (never) or >= 100, got " +
                std::to_string(idle_reconnect_ms));
  }
  if (max_logged_issues < 0) return fail("max_logged_issues: must be >= 0");
  if (!telemetry_internal::IsSerialBaud(serial_baud)) {
    return fail("serial_baud: " + std::to_string(serial_baud) + " is not a standard rate");
  }
  return true;
}

std::string TelemetryStats::BriefReport() const {
  char buf[256];
  std::snprintf(buf, sizeof(buf),
                " %s: %lld fixes, %lld packets, %lld bytes, %lld bad CRC, %lld rejected, "
                "%lld dropped, %lld reconnects, %s",
                ToString(format), static_cast<long long>(fixes), static_cast<long long>(packets),
                static_cast<long long>(bytes), static_cast<long long>(bad_crc),
                static_cast<long long>(issues), static_cast<long long>(dropped),
                static_cast<long long>(connects > 0 ? connects - 1 : 0),
                connected ? "connected" : "not connected");
  std::string out = url + buf;
  if (last_fix_age_s) {
    std::snprintf(buf, sizeof(buf), ", last fix %.1f s ago", *last_fix_age_s);
    out += buf;
  }
  return out;
}

TelemetrySource::TelemetrySource(std::string url, std::unique_ptr<TelemetryReader> reader,
                                 const TelemetrySourceOptions& options)
    : url_(std::move(url)),
      options_(options),
      reader_(std::move(reader)),
      local_port_(reader_->LocalPort()),
      queue_(options.queue_capacity) {
  stats_.url = url_;
}

TelemetrySource::~TelemetrySource() { Stop(); }

void TelemetrySource::Start(Callback callback) {
  CHECK(!thread_.joinable()) << "TelemetrySource::Start called twice";
  callback_ = std::move(callback);
  thread_ = std::thread([this] { Run(); });
}

void TelemetrySource::Stop() {
  {
    std::lock_guard<std::mutex> lock(stop_mutex_);
    stop_ = true;
  }
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  queue_.Close();
}

bool TelemetrySource::WaitOrStop(int ms) {
  std::unique_lock<std::mutex> lock(stop_mutex_);
  return !stop_cv_.wait_for(lock, std::chrono::milliseconds(ms), [&] { return stop_.load(); });
}

void TelemetrySource::Run() {
  int backoff_ms = options_.reconnect_min_ms;
  int64_t failures_in_row = 0;
  std::vector<TelemetryFix> fixes;
  while (!stop_) {
    std::string why;
    if (!reader_->Connect(stop_, &why)) {
      {
        std::lock_guard<std::mutex> lock(stats_mutex_);
        ++stats_.connect_failures;
        stats_.connected = false;
      }
      // The first failure and then one in 10: a peer that stays away must not flood the log.
      if (failures_in_row++ % 10 == 0) {
        LOG(WARNING) << url_ << ": " << why << "; retrying every " << backoff_ms << ".."
                     << options_.reconnect_max_ms << " ms";
      }
      if (!WaitOrStop(backoff_ms)) break;
      backoff_ms = std::min(2 * backoff_ms, options_.reconnect_max_ms);
      continue;
    }
    {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++stats_.connects;
      stats_.connected = true;
    }
    LOG(INFO) << url_ << ": connected";
    failures_in_row = 0;
    TelemetryReader::Status status = TelemetryReader::Status::kOk;
    const bool watch_idle = reader_->IsConnection() && options_.idle_reconnect_ms > 0;
    const int64_t bytes_at_connect = reader_->DecoderStats().bytes;
    int64_t last_bytes = bytes_at_connect;
    TimestampNs last_byte_ns = ArrivalStamp::Now().steady_ns;
    bool idle = false;
    while (!stop_ && status != TelemetryReader::Status::kLost && !idle) {
      fixes.clear();
      status = reader_->Poll(options_.poll_timeout_ms, &fixes);
      Deliver(&fixes);
      LogIssues();
      if (!watch_idle) continue;
      const int64_t bytes = reader_->DecoderStats().bytes;
      const TimestampNs now = ArrivalStamp::Now().steady_ns;
      if (bytes != last_bytes) {
        last_bytes = bytes;
        last_byte_ns = now;
      } else if (now - last_byte_ns > options_.idle_reconnect_ms * 1000000LL) {
        idle = true;
      }
    }
    const bool got_data = reader_->DecoderStats().bytes > bytes_at_connect;
    reader_->Disconnect();
    LogIssues();  // a partial packet of the lost connection
    {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      stats_.connected = false;
      if (idle) ++stats_.idle_reconnects;
      if (!idle && status == TelemetryReader::Status::kLost) ++stats_.connect_failures;
    }
    if (stop_) break;
    if (idle) {
      LOG(WARNING) << url_ << ": no data for " << options_.idle_reconnect_ms
                   << " ms; closing the connection and reconnecting";
    } else if (status == TelemetryReader::Status::kLost) {
      LOG(WARNING) << url_ << ": connection lost; reconnecting";
    }
    // A link that delivered data reconnects at once (after the shortest wait); one that
    // failed straight away (a device that hangs up on open) backs off like a refusal.
    if (got_data) backoff_ms = options_.reconnect_min_ms;
    if (!WaitOrStop(backoff_ms)) break;
    if (!got_data) backoff_ms = std::min(2 * backoff_ms, options_.reconnect_max_ms);
  }
}

void TelemetrySource::Deliver(std::vector<TelemetryFix>* fixes) {
  const TelemetryDecoderStats d = reader_->DecoderStats();
  {
    // Counters first, so that a consumer that got a fix sees it counted.
    std::lock_guard<std::mutex> lock(stats_mutex_);
    stats_.format = d.format;
    stats_.bytes = d.bytes;
    stats_.packets = d.packets;
    stats_.bad_crc = d.bad_crc;
    stats_.fixes += static_cast<int64_t>(fixes->size());
    if (!fixes->empty()) last_fix_steady_ns_ = fixes->back().arrival.steady_ns;
  }
  int64_t dropped = 0;
  for (TelemetryFix& f : *fixes) {
    if (callback_) {
      callback_(f);
      continue;
    }
    while (!queue_.TryPush(f)) {  // full: drop the oldest (the consumer is behind)
      if (queue_.TryPop()) ++dropped;
    }
  }
  if (dropped > 0) {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    stats_.dropped += dropped;
  }
}

void TelemetrySource::LogIssues() {
  std::vector<std::string> issues = reader_->TakeIssues();
  if (issues.empty()) return;
  int64_t first = 0;
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    first = stats_.issues;
    stats_.issues += static_cast<int64_t>(issues.size());
    stats_.last_issue = issues.back();
  }
  for (size_t i = 0; i < issues.size(); ++i) {
    const int64_t n = first + static_cast<int64_t>(i);  // 0-based number of this issue
    if (n < options_.max_logged_issues) {
      LOG(WARNING) << url_ << ": " << issues[i];
      if (n + 1 == options_.max_logged_issues) {
        LOG(WARNING) << url_ << ": further rejected packets/lines: one warning in 100";
      }
    } else if ((n - options_.max_logged_issues) % 100 == 99) {
      LOG(WARNING) << url_ << ": (issue " << n + 1 << ") " << issues[i];
    }
  }
}

TelemetryStats TelemetrySource::stats() const {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  TelemetryStats s = stats_;
  if (last_fix_steady_ns_ >= 0) {
    s.last_fix_age_s = NsToSeconds(ArrivalStamp::Now().steady_ns - last_fix_steady_ns_);
  }
  return s;
}

std::unique_ptr<TelemetrySource> OpenTelemetrySource(const std::string& url,
                                                     const TelemetrySourceOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw InputError(url, "telemetry options: " + why);
  const TelemetryUrl parsed = ParseTelemetryUrl(url);
  TelemetryDecoderOptions decoder = options.decoder;
  if (const auto it = parsed.query.find("format"); it != parsed.query.end()) {
    ParseTelemetryFormat(it->second, &decoder.format);
  }
  std::unique_ptr<TelemetryReader> reader;
  if (parsed.scheme == "udp") {
    reader = telemetry_internal::MakeUdpReader(url, parsed, decoder);
  } else if (parsed.scheme == "tcp") {
    reader = telemetry_internal::MakeTcpReader(parsed, decoder, options.connect_timeout_ms);
  } else if (parsed.scheme == "serial") {
    int baud = options.serial_baud;
    if (const auto it = parsed.query.find("baud"); it != parsed.query.end()) {
      int64_t b = 0;
      if (!gps_internal::ParseUnsigned(it->second, &b) || b > 4000000 ||
          !telemetry_internal::IsSerialBaud(static_cast<int>(b))) {
        throw InputError(url, "baud '" + it->second + "' is not a standard serial rate "
                              "(4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, ...)");
      }
      baud = static_cast<int>(b);
    }
    reader = telemetry_internal::MakeSerialReader(url, parsed, decoder, baud);
  } else {
    reader = telemetry_internal::MakeGpsdReader(parsed);
  }
  return std::make_unique<TelemetrySource>(url, std::move(reader), options);
}

}  // namespace orthofuse
