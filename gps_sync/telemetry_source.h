#pragma once

// Live telemetry: GPS fixes from a UDP port, a TCP server, a serial port or gpsd, as they
// arrive, each stamped with its arrival time. For `orthofuse live` and `orthofuse listen`.
//
//   TelemetrySourceOptions options;
//   auto source = OpenTelemetrySource("udp://127.0.0.1:14551", options);  // binds now
//   source->Start();                       // the reader thread
//   while (auto fix = source->Pop()) {     // blocks; nullopt once Stop() was called
//     Use(fix->fix.t_g_ns, fix->arrival.steady_ns, ...);
//   }
//   source->Stop();                        // from any thread; returns within ~poll_timeout_ms
//
// URLs (query parameters after '?', joined by '&'):
//   udp://HOST:PORT      bind HOST:PORT and read datagrams (HOST default 127.0.0.1, PORT
//                        default 14551; 0.0.0.0 listens on every interface, PORT 0 picks one:
//                        see local_port()). Ground stations use 14550; route a copy with
//                        `mavlink-routerd -e 127.0.0.1:14551` or MAVProxy `--out udp:127.0.0.1:14551`.
//   tcp://HOST:PORT      connect as a client; reconnect with back-off when refused or closed.
//   serial:///dev/ttyUSB0?baud=57600   a serial port, raw 8N1 (termios), reopened on errors.
//   gpsd://HOST:PORT     gpsd through libgps (PORT default 2947); format does not apply.
//   ?format=nmea|mavlink|auto          overrides TelemetrySourceOptions::decoder.format.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/base/bounded_queue.h"
#include "gps_sync/telemetry_decoder.h"
#include "gps_sync/telemetry_fix.h"

namespace orthofuse {

// A telemetry URL taken apart. For serial, `path` is the device; for the others host/port.
struct TelemetryUrl {
  std::string scheme;  // "udp", "tcp", "serial", "gpsd"
  std::string host;    // udp/tcp/gpsd
  int port = 0;        // udp/tcp/gpsd
  std::string path;    // serial: the device path
  std::map<std::string, std::string> query;  // "baud", "format"
};

// Parses a URL of the forms above (defaults filled in). Throws InputError naming the URL
// and what is wrong (unknown scheme or parameter, bad port or baud rate).
TelemetryUrl ParseTelemetryUrl(const std::string& url);

// How a telemetry source reads. Plain data.
struct TelemetrySourceOptions {
  TelemetryDecoderOptions decoder;  // format (overridden by ?format=), NMEA and MAVLink rules
  // Fixes held for a consumer that pops (no callback); when full the oldest is dropped and
  // counted. 1024 fixes are > 100 s at 10 Hz: a consumer that far behind has lost the flight.
  size_t queue_capacity = 1024;
  // The reader thread's longest wait in poll(), ms (1..200): Stop() returns within about
  // this; also the idle time after which a held NMEA fix is emitted.
  int poll_timeout_ms = 50;
  int reconnect_min_ms = 100;   // first retry after a failed or lost connection, ms (>= 1)
  int reconnect_max_ms = 2000;  // retries back off by doubling up to this, ms (>= min)
  int connect_timeout_ms = 2000;  // a TCP connect that takes longer fails, ms (>= 1)
  // A connection (TCP, gpsd) that delivers no byte for this long is closed and reopened, ms
  // (>= 100; 0: never): a peer that vanished without closing (power loss, Wi-Fi out of
  // range) looks exactly like this. A UDP port or serial device just keeps waiting.
  int idle_reconnect_ms = 5000;
  // Warnings naming a rejected packet or line: this many per source are logged, after
  // that one in 100 (all are counted in TelemetryStats::issues).
  int max_logged_issues = 20;
  int serial_baud = 57600;      // serial rate when the URL has no ?baud=, a termios rate

  // True when every field is in range; otherwise false with "field: why" in *reason.
  bool Check(std::string* reason) const;
};

// Counters of a source, a snapshot (stats() copies them under a lock).
struct TelemetryStats {
  std::string url;
  TelemetryFormat format = TelemetryFormat::kAuto;  // detected format (kAuto: not yet known)
  int64_t bytes = 0;        // bytes received
  int64_t packets = 0;      // verified MAVLink packets / NMEA sentences / gpsd reports
  int64_t fixes = 0;        // fixes handed out (callback or queue)
  int64_t bad_crc = 0;      // MAVLink bad CRCs + NMEA bad checksums
  int64_t dropped = 0;      // fixes dropped because the queue was full
  int64_t connects = 0;     // successful (re)connections / opens
  int64_t connect_failures = 0;  // failed connection attempts and lost connections
  int64_t idle_reconnects = 0;   // connections closed for being silent (idle_reconnect_ms)
  int64_t issues = 0;       // rejected packets and lines (each named in a warning)
  std::string last_issue;   // the latest of them, "" when none
  bool connected = false;   // the link is up now
  // Seconds since the last fix arrived (steady clock), nullopt before the first.
  std::optional<double> last_fix_age_s;

  // "udp://127.0.0.1:14551 mavlink: 1200 fixes, 5400 packets, 0 bad CRC, 0 dropped, last 0.1 s ago".
  std::string BriefReport() const;
};

// What the reader thread needs from a link (internal; implemented in telemetry_links.cc and
// telemetry_gpsd.cc). Every call comes from the reader thread.
class TelemetryReader {
 public:
  enum class Status { kOk, kTimeout, kLost };
  virtual ~TelemetryReader() = default;
  // Opens the link (TCP connect, gpsd session, serial reopen); false with *why on failure.
  // Gives up early once `stop` is set. Links opened by their factory (UDP, serial) return
  // true at once the first time.
  virtual bool Connect(const std::atomic<bool>& stop, std::string* why) = 0;
  // Waits at most timeout_ms for data; appends the fixes it completes. kLost: the link went
  // down (Connect again after a back-off).
  virtual Status Poll(int timeout_ms, std::vector<TelemetryFix>* out) = 0;
  virtual void Disconnect() = 0;
  // Counters so far (bytes, packets, bad_crc, format).
  virtual TelemetryDecoderStats DecoderStats() const = 0;
  // The packets and lines rejected since the last call, each named (TelemetryDecoder::
  // TakeIssues).
  virtual std::vector<std::string> TakeIssues() { return {}; }
  // True for a connection that can go silent and should then be reopened (TCP, gpsd).
  virtual bool IsConnection() const { return false; }
  // The UDP port bound, else 0.
  virtual int LocalPort() const { return 0; }
};

// One live telemetry input with its reader thread. Thread-safe: Start/Stop/Pop/stats from
// any thread; the callback runs on the reader thread.
class TelemetrySource {
 public:
  using Callback = std::function<void(const TelemetryFix&)>;

  TelemetrySource(std::string url, std::unique_ptr<TelemetryReader> reader,
                  const TelemetrySourceOptions& options);
  ~TelemetrySource();  // Stop()
  TelemetrySource(const TelemetrySource&) = delete;
  TelemetrySource& operator=(const TelemetrySource&) = delete;

  // Starts the reader thread. With a callback, each fix goes to it (on the reader thread;
  // it must return quickly) instead of the queue. Call once.
  void Start(Callback callback = nullptr);
  // Stops the thread (returns within about poll_timeout_ms) and closes the queue: Pop()
  // returns what is left, then nullopt. Idempotent.
  void Stop();

  // The next fix, blocking until one arrives; nullopt once stopped and drained.
  std::optional<TelemetryFix> Pop() { return queue_.Pop(); }
  // The next fix if one is waiting.
  std::optional<TelemetryFix> TryPop() { return queue_.TryPop(); }

  TelemetryStats stats() const;
  const std::string& url() const { return url_; }
  // The local UDP port bound (the one picked when the URL says port 0); 0 for other links.
  int local_port() const { return local_port_; }

 private:
  void Run();
  void Deliver(std::vector<TelemetryFix>* fixes);
  void LogIssues();
  // Waits ms or until Stop(); false when stopping.
  bool WaitOrStop(int ms);

  const std::string url_;
  const TelemetrySourceOptions options_;
  std::unique_ptr<TelemetryReader> reader_;
  const int local_port_;
  BoundedQueue<TelemetryFix> queue_;
  Callback callback_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex stop_mutex_;
  std::condition_variable stop_cv_;

  mutable std::mutex stats_mutex_;
  TelemetryStats stats_;            // guarded by stats_mutex_
  TimestampNs last_fix_steady_ns_ = -1;  // guarded by stats_mutex_
};

// Opens a source for `url` (see the top of this file). UDP binds and serial opens here, so
// that a port in use or a missing device is reported at once; TCP and gpsd connect from the
// reader thread, retrying. Throws InputError naming the URL for a bad URL, bad options or a
// link that cannot be opened.
std::unique_ptr<TelemetrySource> OpenTelemetrySource(const std::string& url,
                                                     const TelemetrySourceOptions& options);

}  // namespace orthofuse
