#include "gps_sync/telemetry_links.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <glog/logging.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include "core/base/input_error.h"

namespace orthofuse::telemetry_internal {
namespace {

constexpr size_t kReadBytes = 65536;  // a UDP datagram's maximum; plenty for a stream read

std::string Errno(const std::string& what) { return what + ": " + std::strerror(errno); }

// Poll-read-decode for a file descriptor; subclasses own how the fd is opened.
class FdReader : public TelemetryReader {
 public:
  // datagrams: each read is one UDP datagram. socket: recv() (else read(), for ttys).
  FdReader(const TelemetryDecoderOptions& decoder, bool datagrams, bool socket)
      : decoder_(decoder), datagrams_(datagrams), socket_(socket), buffer_(kReadBytes) {}
  ~FdReader() override { CloseFd(); }

  Status Poll(int timeout_ms, std::vector<TelemetryFix>* out) override {
    if (fd_ < 0) return Status::kLost;
    pollfd p{fd_, POLLIN, 0};
    const int n = ::poll(&p, 1, timeout_ms);
    if (n < 0) return errno == EINTR ? Status::kTimeout : Status::kLost;
    if (n == 0) {
      decoder_.Flush(out);  // idle: the epoch is over
      return Status::kTimeout;
    }
    if (p.revents & POLLNVAL) return Status::kLost;
    if (!socket_) return ReadFile(out);
    // Drain what is there without blocking (several datagrams may be queued).
    for (int reads = 0; reads < 64; ++reads) {
      const ssize_t got = ::recv(fd_, buffer_.data(), buffer_.size(), MSG_DONTWAIT);
      if (got < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return Status::kOk;
        LOG(WARNING) << "telemetry: " << Errno("recv");
        return datagrams_ ? Status::kOk : Status::kLost;
      }
      if (got == 0 && !datagrams_) return Status::kLost;  // the peer closed
      Use(static_cast<size_t>(got), out);
    }
    return Status::kOk;
  }

  void Disconnect() override {
    // A partial line or packet of a lost connection is dropped (counted by the decoder).
    std::vector<TelemetryFix> partial;
    decoder_.EndOfDatagram(ArrivalStamp::Now(), &partial);
    CloseFd();
  }

  TelemetryDecoderStats DecoderStats() const override { return decoder_.stats(); }
  std::vector<std::string> TakeIssues() override { return decoder_.TakeIssues(); }

 protected:
  void CloseFd() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

  TelemetryDecoder decoder_;
  const bool datagrams_;
  const bool socket_;
  int fd_ = -1;

 private:
  void Use(size_t size, std::vector<TelemetryFix>* out) {
    const ArrivalStamp now = ArrivalStamp::Now();
    decoder_.Feed(buffer_.data(), size, now, out);
    if (datagrams_) decoder_.EndOfDatagram(now, out);
  }

  // Serial ports and ptys are not sockets: read() instead of recv().
  Status ReadFile(std::vector<TelemetryFix>* out) {
    const ssize_t got = ::read(fd_, buffer_.data(), buffer_.size());
    if (got < 0) {
      if (errno == EAGAIN || errno == EINTR) return Status::kOk;
      LOG(WARNING) << "telemetry: " << Errno("read");
      return Status::kLost;
    }
    if (got == 0) return Status::kLost;  // hang-up (device unplugged, pty closed)
    Use(static_cast<size_t>(got), out);
    return Status::kOk;
  }

  std::vector<uint8_t> buffer_;
};

class UdpReader : public FdReader {
 public:
  UdpReader(const std::string& text, const TelemetryUrl& url,
            const TelemetryDecoderOptions& decoder)
      : FdReader(decoder, /*datagrams=*/true, /*socket=*/true) {
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(url.port));
    if (::inet_pton(AF_INET, url.host.c_str(), &addr.sin_addr) != 1) {
      throw InputError(text, "UDP host '" + url.host + "' is not an IPv4 address (e.g. 127.0.0.1)");
    }
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw InputError(text, Errno("socket"));
    const int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
    const int rcvbuf = 1 << 20;  // 1 MiB: seconds of telemetry if the thread is late
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
      const std::string why = Errno("cannot bind " + url.host + ":" + std::to_string(url.port));
      CloseFd();
      throw InputError(text, why);
    }
    socklen_t len = sizeof(addr);
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len);
    port_ = ntohs(addr.sin_port);
  }
  bool Connect(const std::atomic<bool>&, std::string* why) override {
    if (fd_ < 0) *why = "the UDP socket is closed";
    return fd_ >= 0;
  }
  void Disconnect() override {}  // a bound UDP socket has nothing to lose
  int LocalPort() const override { return port_; }

 private:
  int port_ = 0;
};

class TcpReader : public FdReader {
 public:
  TcpReader(const TelemetryUrl& url, const TelemetryDecoderOptions& decoder, int timeout_ms)
      : FdReader(decoder, /*datagrams=*/false, /*socket=*/true), url_(url), timeout_ms_(timeout_ms) {}
  bool IsConnection() const override { return true; }

  bool Connect(const std::atomic<bool>& stop, std::string* why) override {
    CloseFd();
    addrinfo hints{};
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    const std::string port = std::to_string(url_.port);
    if (const int rc = ::getaddrinfo(url_.host.c_str(), port.c_str(), &hints, &found); rc != 0) {
      *why = "cannot resolve '" + url_.host + "': " + ::gai_strerror(rc);
      return false;
    }
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    const int rc = fd_ < 0 ? -1 : ::connect(fd_, found->ai_addr, found->ai_addrlen);
    ::freeaddrinfo(found);
    if (rc == 0) return true;
    if (fd_ < 0 || errno != EINPROGRESS) return Fail(why);
    // Wait for the connection in short slices so that Stop() is not held up.
    for (int waited = 0; waited < timeout_ms_ && !stop; waited += 50) {
      pollfd p{fd_, POLLOUT, 0};
      if (::poll(&p, 1, 50) > 0) {
        int err = 0;
        socklen_t len = sizeof(err);
        ::getsockopt(fd_, SOL_SOCKET, SO_ERROR, &err, &len);
        if (err == 0) return true;
        errno = err;
        return Fail(why);
      }
    }
    errno = ETIMEDOUT;
    return Fail(why);
  }

 private:
  bool Fail(std::string* why) {
    *why = Errno("cannot connect to " + url_.host + ":" + std::to_string(url_.port));
    CloseFd();
    return false;
  }

  TelemetryUrl url_;
  int timeout_ms_;
};

speed_t BaudConstant(int baud) {
  switch (baud) {
    case 4800: return B4800;
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 500000: return B500000;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 1500000: return B1500000;
    case 2000000: return B2000000;
    default: return B0;
  }
}

class SerialReader : public FdReader {
 public:
  SerialReader(const std::string& text, const TelemetryUrl& url,
               const TelemetryDecoderOptions& decoder, int baud)
      : FdReader(decoder, /*datagrams=*/false, /*socket=*/false), path_(url.path), baud_(baud) {
    std::string why;
    if (!Open(&why)) throw InputError(text, why);
  }

  bool Connect(const std::atomic<bool>&, std::string* why) override {
    return fd_ >= 0 || Open(why);
  }

 private:
  // Opens the device raw 8N1 at baud_, non-blocking (the reader polls).
  bool Open(std::string* why) {
    fd_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) {
      *why = Errno("cannot open " + path_);
      return false;
    }
    termios tio{};
    if (::tcgetattr(fd_, &tio) != 0) {
      *why = Errno(path_ + " is not a serial port (tcgetattr)");
      CloseFd();
      return false;
    }
    ::cfmakeraw(&tio);
    tio.c_cflag |= CLOCAL | CREAD;
    tio.c_cflag &= ~(CSTOPB | PARENB | CRTSCTS);
    tio.c_cc[VMIN] = 0;
    tio.c_cc[VTIME] = 0;
    ::cfsetispeed(&tio, BaudConstant(baud_));
    ::cfsetospeed(&tio, BaudConstant(baud_));
    if (::tcsetattr(fd_, TCSANOW, &tio) != 0) {
      *why = Errno("cannot set " + path_ + " to " + std::to_string(baud_) + " baud raw");
      CloseFd();
      return false;
    }
    ::tcflush(fd_, TCIFLUSH);
    return true;
  }

  std::string path_;
  int baud_;
};

}  // namespace

bool IsSerialBaud(int baud) { return BaudConstant(baud) != B0; }

std::unique_ptr<TelemetryReader> MakeUdpReader(const std::string& text, const TelemetryUrl& url,
                                               const TelemetryDecoderOptions& decoder) {
  return std::make_unique<UdpReader>(text, url, decoder);
}

std::unique_ptr<TelemetryReader> MakeTcpReader(const TelemetryUrl& url,
                                               const TelemetryDecoderOptions& decoder,
                                               int connect_timeout_ms) {
  return std::make_unique<TcpReader>(url, decoder, connect_timeout_ms);
}

std::unique_ptr<TelemetryReader> MakeSerialReader(const std::string& text,
                                                  const TelemetryUrl& url,
                                                  const TelemetryDecoderOptions& decoder,
                                                  int baud) {
  return std::make_unique<SerialReader>(text, url, decoder, baud);
}

}  // namespace orthofuse::telemetry_internal
