#include "gps_sync/telemetry_source.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <pty.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/base/input_error.h"
#include "gps_sync/gps_writers.h"
#include "gps_sync/mavlink.h"

namespace orthofuse {
namespace {

using Clock = std::chrono::steady_clock;

// Fixes delivered by a source's callback, waited for with a deadline.
class Collector {
 public:
  TelemetrySource::Callback Callback() {
    return [this](const TelemetryFix& f) {
      std::lock_guard<std::mutex> lock(mutex_);
      fixes_.push_back(f);
      cv_.notify_all();
    };
  }
  // The fixes once there are at least n, or what there is after `seconds`.
  std::vector<TelemetryFix> WaitFor(size_t n, double seconds = 5.0) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return fixes_.size() >= n; });
    return fixes_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<TelemetryFix> fixes_;
};

GpsFix Fix(int i) {
  GpsFix f;
  f.t_g_ns = UtcToUnixNs(2026, 5, 6, 7, 8, 9.0) + i * 200000000LL;
  f.lat_deg = 46.5 + i * 1e-5;
  f.lon_deg = 6.6 - i * 1e-5;
  f.alt_m = 400.0 + i;
  f.hacc_m = 1.5;
  f.vacc_m = 3.0;
  return f;
}

void SendUdp(int port, const std::string& bytes) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<sockaddr*>(&addr),
                     sizeof(addr)),
            static_cast<ssize_t>(bytes.size()));
  ::close(fd);
}

std::string AsString(const std::vector<uint8_t>& b) { return std::string(b.begin(), b.end()); }

// MAVLink for fix i: boot at 1700000000 s UTC, GLOBAL_POSITION_INT at 1000 + 200 i ms.
std::string MavlinkPosition(int i, int version = 2) {
  MavlinkGlobalPositionInt m;
  m.time_boot_ms = 1000 + 200 * i;
  m.lat = 465000000 + i * 100;
  m.lon = 66000000;
  m.alt = 400000;
  m.relative_alt = 30000 + i;
  return AsString(EncodeMavlinkPacket(version, static_cast<uint8_t>(i), 1, 1,
                                      kMavlinkGlobalPositionInt, PackGlobalPositionInt(m)));
}
std::string MavlinkSystemTime() {
  return AsString(EncodeMavlinkPacket(2, 0, 1, 1, kMavlinkSystemTime,
                                      PackSystemTime({1700000000500000ull, 500})));
}
constexpr TimestampNs kBootUtcNs = 1700000000LL * kNsPerSecond;

TEST(TelemetrySourceTest, UdpNmeaDatagramsBecomeStampedFixes) {
  auto source = OpenTelemetrySource("udp://127.0.0.1:0", TelemetrySourceOptions());
  ASSERT_GT(source->local_port(), 0);
  Collector got;
  source->Start(got.Callback());
  const TimestampNs before = ArrivalStamp::Now().steady_ns;
  for (int i = 0; i < 3; ++i) SendUdp(source->local_port(), FormatNmeaFix(Fix(i), true));
  const auto fixes = got.WaitFor(3);
  const TimestampNs after = ArrivalStamp::Now().steady_ns;
  ASSERT_EQ(fixes.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(fixes[i].fix.t_g_ns, Fix(i).t_g_ns);
    EXPECT_NEAR(fixes[i].fix.lat_deg, Fix(i).lat_deg, 1e-8);
    EXPECT_NEAR(*fixes[i].fix.hacc_m, 1.5, 1e-9);
    EXPECT_GE(fixes[i].arrival.steady_ns, before);
    EXPECT_LE(fixes[i].arrival.steady_ns, after);
    // The system stamp is the wall clock at the same moment (within 1 s of now).
    EXPECT_NEAR(NsToSeconds(fixes[i].arrival.system_ns), NsToSeconds(ArrivalStamp::Now().system_ns), 1.0);
  }
  const TelemetryStats stats = source->stats();
  EXPECT_EQ(stats.format, TelemetryFormat::kNmea);
  EXPECT_EQ(stats.fixes, 3);
  EXPECT_EQ(stats.packets, 9);  // RMC + GGA + GST each
  EXPECT_TRUE(stats.connected);
  ASSERT_TRUE(stats.last_fix_age_s);
  EXPECT_LT(*stats.last_fix_age_s, 5.0);
  const auto t0 = Clock::now();
  source->Stop();
  const double stop_s = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_LT(stop_s, 1.0);  // poll_timeout_ms is 50; generous for a loaded machine
  RecordProperty("stop_ms", std::to_string(static_cast<int>(stop_s * 1000)));
}

TEST(TelemetrySourceTest, UdpMavlinkWithSeveralPacketsPerDatagramAndJunk) {
  auto source = OpenTelemetrySource("udp://127.0.0.1:0?format=auto", TelemetrySourceOptions());
  Collector got;
  source->Start(got.Callback());
  const int port = source->local_port();
  SendUdp(port, MavlinkSystemTime() + MavlinkPosition(0) + MavlinkPosition(1, 1));
  SendUdp(port, std::string("\x00\xFD\x10junk", 7));  // a false start byte: truncated
  std::string corrupt = MavlinkPosition(2);
  corrupt[14] ^= 0x01;
  SendUdp(port, corrupt + MavlinkPosition(3));
  const auto fixes = got.WaitFor(3);
  ASSERT_EQ(fixes.size(), 3u);
  EXPECT_EQ(fixes[0].fix.t_g_ns, kBootUtcNs + 1000 * 1000000LL);
  EXPECT_EQ(fixes[1].fix.t_g_ns, kBootUtcNs + 1200 * 1000000LL);
  EXPECT_EQ(fixes[2].fix.t_g_ns, kBootUtcNs + 1600 * 1000000LL);
  EXPECT_NEAR(*fixes[2].fix.rel_alt_m, 30.003, 1e-9);
  source->Stop();
  const TelemetryStats stats = source->stats();
  EXPECT_EQ(stats.format, TelemetryFormat::kMavlink);
  EXPECT_EQ(stats.packets, 4);
  EXPECT_GE(stats.bad_crc, 1);
  // The warnings name the rejected packets: the truncated one and the corrupt one.
  EXPECT_GE(stats.issues, 2);
  EXPECT_NE(stats.last_issue.find("bad CRC: MAVLink v2 seq 2 sysid 1 compid 1 msgid 33"),
            std::string::npos) << stats.last_issue;
}

TEST(TelemetrySourceTest, RejectedNmeaLinesAreNamedByNumber) {
  auto source = OpenTelemetrySource("udp://127.0.0.1:0?format=nmea", TelemetrySourceOptions());
  Collector got;
  source->Start(got.Callback());
  std::string bad = FormatNmeaFix(Fix(1), false);
  bad[bad.find('*') + 1] ^= 0x01;  // the RMC's checksum
  SendUdp(source->local_port(), FormatNmeaFix(Fix(0), false));  // lines 1-2
  SendUdp(source->local_port(), bad);                            // lines 3-4
  ASSERT_EQ(got.WaitFor(1).size(), 1u);
  const auto deadline = Clock::now() + std::chrono::seconds(5);
  while (source->stats().issues < 1 && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  source->Stop();
  const TelemetryStats stats = source->stats();
  EXPECT_EQ(stats.issues, 1);
  EXPECT_EQ(stats.last_issue.rfind("line 3: checksum mismatch", 0), 0u) << stats.last_issue;
  EXPECT_NE(stats.last_issue.find("$GPRMC,"), std::string::npos) << stats.last_issue;
}

TEST(TelemetrySourceTest, SlowConsumerLosesTheOldestFixes) {
  TelemetrySourceOptions options;
  options.queue_capacity = 2;
  auto source = OpenTelemetrySource("udp://127.0.0.1:0?format=mavlink", options);
  source->Start();
  std::string burst = MavlinkSystemTime();
  for (int i = 0; i < 5; ++i) burst += MavlinkPosition(i);
  SendUdp(source->local_port(), burst);
  const auto deadline = Clock::now() + std::chrono::seconds(5);
  while (source->stats().fixes < 5 && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));  // the test waits, not the code
  }
  source->Stop();
  EXPECT_EQ(source->stats().dropped, 3);
  const auto a = source->Pop();
  const auto b = source->Pop();
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->fix.t_g_ns, kBootUtcNs + 1600 * 1000000LL);  // fixes 3 and 4 are left
  EXPECT_EQ(b->fix.t_g_ns, kBootUtcNs + 1800 * 1000000LL);
  EXPECT_FALSE(source->Pop());  // stopped and drained
}

// A TCP server on 127.0.0.1 that accepts one client, sends `text` and closes.
class OneShotServer {
 public:
  explicit OneShotServer(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    const int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ok_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0 && ::listen(fd_, 1) == 0;
    socklen_t len = sizeof(addr);
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len);
    port_ = ntohs(addr.sin_port);
  }
  ~OneShotServer() { ::close(fd_); }
  bool ok() const { return ok_; }
  int port() const { return port_; }
  // Accepts one connection within 5 s; -1 on timeout.
  int Accept() {
    timeval tv{5, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
    return ::accept(fd_, nullptr, nullptr);
  }
  // Accepts within 5 s, sends, closes the connection; false on timeout.
  bool Serve(const std::string& text) {
    const int client = Accept();
    if (client < 0) return false;
    const bool sent = ::send(client, text.data(), text.size(), MSG_NOSIGNAL) ==
                      static_cast<ssize_t>(text.size());
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // let the client read it
    ::close(client);
    return sent;
  }

 private:
  int fd_ = -1;
  int port_ = 0;
  bool ok_ = false;
};

TEST(TelemetrySourceTest, TcpClientReconnectsWhenTheServerRestarts) {
  auto server = std::make_unique<OneShotServer>(0);
  ASSERT_TRUE(server->ok());
  const int port = server->port();
  TelemetrySourceOptions options;
  options.reconnect_min_ms = 20;
  options.reconnect_max_ms = 100;
  auto source = OpenTelemetrySource("tcp://127.0.0.1:" + std::to_string(port), options);
  Collector got;
  source->Start(got.Callback());
  ASSERT_TRUE(server->Serve(FormatNmeaFix(Fix(0), true)));
  ASSERT_EQ(got.WaitFor(1).size(), 1u);
  // The server goes away for 300 ms (connections refused), then comes back on the same port.
  server.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  server = std::make_unique<OneShotServer>(port);
  ASSERT_TRUE(server->ok());
  ASSERT_TRUE(server->Serve(FormatNmeaFix(Fix(1), true)));
  const auto fixes = got.WaitFor(2);
  ASSERT_EQ(fixes.size(), 2u);
  EXPECT_EQ(fixes[0].fix.t_g_ns, Fix(0).t_g_ns);
  EXPECT_EQ(fixes[1].fix.t_g_ns, Fix(1).t_g_ns);
  source->Stop();
  const TelemetryStats stats = source->stats();
  EXPECT_GE(stats.connects, 2);
  EXPECT_GE(stats.connect_failures, 2);  // the lost connection + at least one refusal
}

// A TCP server that accepts one connection, sends `text` and then stays silent with the
// connection open (a peer that vanished without closing), until it is destroyed.
class SilentServer {
 public:
  SilentServer() : server_(0) {}
  bool ok() const { return server_.ok(); }
  int port() const { return server_.port(); }
  // Accepts within 5 s and sends; the connection stays open. False on timeout.
  bool AcceptAndSend(const std::string& text) {
    const int client = server_.Accept();
    if (client < 0) return false;
    clients_.push_back(client);
    return ::send(client, text.data(), text.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(text.size());
  }
  ~SilentServer() {
    for (int c : clients_) ::close(c);
  }

 private:
  OneShotServer server_;
  std::vector<int> clients_;
};

TEST(TelemetrySourceTest, SilentTcpConnectionIsReopened) {
  SilentServer server;
  ASSERT_TRUE(server.ok());
  TelemetrySourceOptions options;
  options.idle_reconnect_ms = 300;
  options.reconnect_min_ms = 20;
  auto source = OpenTelemetrySource("tcp://127.0.0.1:" + std::to_string(server.port()), options);
  Collector got;
  source->Start(got.Callback());
  ASSERT_TRUE(server.AcceptAndSend(FormatNmeaFix(Fix(0), true)));
  ASSERT_EQ(got.WaitFor(1).size(), 1u);
  // Silence: after 300 ms the source gives up on this connection and connects again.
  ASSERT_TRUE(server.AcceptAndSend(FormatNmeaFix(Fix(1), true)));
  ASSERT_EQ(got.WaitFor(2).size(), 2u);
  source->Stop();
  const TelemetryStats stats = source->stats();
  EXPECT_GE(stats.idle_reconnects, 1);
  EXPECT_GE(stats.connects, 2);
}

// gpsd's JSON protocol (https://gpsd.gitlab.io/gpsd/gpsd_json.html) spoken by a test server:
// libgps connects, sends ?WATCH and reads VERSION and TPV reports.
TEST(TelemetrySourceTest, GpsdTpvReportsBecomeFixes) {
  SilentServer server;
  ASSERT_TRUE(server.ok());
  auto source = OpenTelemetrySource("gpsd://127.0.0.1:" + std::to_string(server.port()),
                                    TelemetrySourceOptions());
  Collector got;
  source->Start(got.Callback());
  const std::string reports =
      "{\"class\":\"VERSION\",\"release\":\"3.22\",\"rev\":\"3.22\",\"proto_major\":3,"
      "\"proto_minor\":14}\r\n"
      "{\"class\":\"TPV\",\"device\":\"/dev/ttyUSB0\",\"mode\":1}\r\n"  // no fix: skipped
      "{\"class\":\"TPV\",\"device\":\"/dev/ttyUSB0\",\"mode\":3,"
      "\"time\":\"2026-05-06T07:08:09.200Z\",\"lat\":46.5000123,\"lon\":6.5999877,"
      "\"altHAE\":450.5,\"altMSL\":401.25,\"epx\":1.2,\"epy\":1.6,\"epv\":3.0}\r\n";
  ASSERT_TRUE(server.AcceptAndSend(reports));
  const auto fixes = got.WaitFor(1);
  source->Stop();
  ASSERT_EQ(fixes.size(), 1u);
  EXPECT_EQ(fixes[0].fix.t_g_ns, UtcToUnixNs(2026, 5, 6, 7, 8, 9.0) + 200000000);
  EXPECT_NEAR(fixes[0].fix.lat_deg, 46.5000123, 1e-9);
  EXPECT_NEAR(fixes[0].fix.lon_deg, 6.5999877, 1e-9);
  EXPECT_DOUBLE_EQ(fixes[0].fix.alt_m, 401.25);
  EXPECT_EQ(fixes[0].fix.alt_ref, AltitudeReference::kMeanSeaLevel);
  ASSERT_TRUE(fixes[0].fix.hacc_m && fixes[0].fix.vacc_m);
  EXPECT_NEAR(*fixes[0].fix.hacc_m, std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(*fixes[0].fix.vacc_m, 3.0, 1e-9);
}

TEST(TelemetrySourceTest, SerialPortThroughAPty) {
  int master = -1, slave = -1;
  char name[256] = {0};
  ASSERT_EQ(::openpty(&master, &slave, name, nullptr, nullptr), 0);
  auto source = OpenTelemetrySource(std::string("serial://") + name + "?baud=115200&format=mavlink",
                                    TelemetrySourceOptions());
  Collector got;
  source->Start(got.Callback());
  const std::string bytes = MavlinkSystemTime() + MavlinkPosition(0) + MavlinkPosition(1);
  for (size_t at = 0; at < bytes.size(); at += 16) {  // a slow link: 16-byte pieces
    const std::string piece = bytes.substr(at, 16);
    ASSERT_EQ(::write(master, piece.data(), piece.size()), static_cast<ssize_t>(piece.size()));
  }
  const auto fixes = got.WaitFor(2);
  source->Stop();
  ::close(slave);
  ::close(master);
  ASSERT_EQ(fixes.size(), 2u);
  EXPECT_EQ(fixes[1].fix.t_g_ns, kBootUtcNs + 1200 * 1000000LL);
  EXPECT_EQ(source->stats().packets, 3);
}

TEST(TelemetrySourceTest, BadUrlsNameTheUrl) {
  const TelemetrySourceOptions o;
  auto message = [&](const std::string& url) {
    try {
      OpenTelemetrySource(url, o);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("http://x").find("unknown scheme 'http'"), std::string::npos);
  EXPECT_NE(message("udp://127.0.0.1:99999").find("port '99999'"), std::string::npos);
  EXPECT_NE(message("tcp://127.0.0.1").find("needs a port"), std::string::npos);
  EXPECT_NE(message("serial:///dev/null?baud=12345").find("baud '12345'"), std::string::npos);
  EXPECT_NE(message("serial:///no/such/tty").find("cannot open /no/such/tty"), std::string::npos);
  EXPECT_NE(message("udp://127.0.0.1:0?speed=1").find("unknown query parameter 'speed'"),
            std::string::npos);
  EXPECT_NE(message("udp://127.0.0.1:0?format=ubx").find("format 'ubx'"), std::string::npos);
  EXPECT_NE(message("udp://localhost:0").find("udp://localhost:0"), std::string::npos);
  const TelemetryUrl u = ParseTelemetryUrl("udp://:14551");
  EXPECT_EQ(u.host, "127.0.0.1");
  EXPECT_EQ(ParseTelemetryUrl("udp://").port, 14551);
  EXPECT_EQ(ParseTelemetryUrl("gpsd://").port, 2947);
  EXPECT_EQ(ParseTelemetryUrl("serial:///dev/ttyACM0?baud=9600").path, "/dev/ttyACM0");
}

}  // namespace
}  // namespace orthofuse
