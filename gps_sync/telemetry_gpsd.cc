// gpsd as a telemetry source, through libgps (gps_open / gps_stream / gps_waiting /
// gps_read, GPSD_API_MAJOR_VERSION 11 on Debian 12's libgps 3.22).
#include <gps.h>

#include <glog/logging.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "gps_sync/telemetry_links.h"

namespace orthofuse::telemetry_internal {
namespace {

static_assert(GPSD_API_MAJOR_VERSION >= 9, "needs libgps with timespec_t fix times (API 9+)");

class GpsdReader : public TelemetryReader {
 public:
  explicit GpsdReader(const TelemetryUrl& url) : url_(url) {}
  ~GpsdReader() override { Disconnect(); }

  bool Connect(const std::atomic<bool>&, std::string* why) override {
    Disconnect();
    std::memset(&data_, 0, sizeof(data_));
    const std::string port = std::to_string(url_.port);
    if (::gps_open(url_.host.c_str(), port.c_str(), &data_) != 0) {
      *why = "cannot connect to gpsd at " + url_.host + ":" + port + ": " +
             ::gps_errstr(errno);
      return false;
    }
    open_ = true;
    if (::gps_stream(&data_, WATCH_ENABLE | WATCH_JSON, nullptr) != 0) {
      *why = "gpsd at " + url_.host + ":" + port + " refused WATCH";
      Disconnect();
      return false;
    }
    return true;
  }

  Status Poll(int timeout_ms, std::vector<TelemetryFix>* out) override {
    if (!open_) return Status::kLost;
    errno = 0;  // gps_waiting reports a select() failure only through errno
    if (!::gps_waiting(&data_, timeout_ms * 1000)) {
      return errno != 0 && errno != EINTR && errno != EAGAIN ? Status::kLost : Status::kTimeout;
    }
    const ArrivalStamp arrival = ArrivalStamp::Now();
    char message[4096];
    const int got = ::gps_read(&data_, message, sizeof(message));
    if (got <= 0) return got < 0 ? Status::kLost : Status::kTimeout;
    stats_.bytes += got;
    ++stats_.packets;
    if (auto fix = FromData(); fix) {
      ++stats_.fixes;
      out->push_back(TelemetryFix{*fix, arrival});
    }
    return Status::kOk;
  }

  void Disconnect() override {
    if (!open_) return;
    ::gps_stream(&data_, WATCH_DISABLE, nullptr);
    ::gps_close(&data_);
    open_ = false;
  }

  TelemetryDecoderStats DecoderStats() const override { return stats_; }
  bool IsConnection() const override { return true; }

 private:
  // The TPV report just read as a fix: mode 2D/3D with a position and a time; altitude MSL
  // when gpsd has it, else ellipsoidal; hacc = sqrt((epx² + epy²) / 2), vacc = epv (gpsd
  // documents their confidence as unknown; taken as 1-sigma).
  std::optional<GpsFix> FromData() {
    const gps_fix_t& f = data_.fix;
    if (!(data_.set & LATLON_SET) || !(data_.set & TIME_SET) || f.mode < MODE_2D ||
        !std::isfinite(f.latitude) || !std::isfinite(f.longitude)) {
      return std::nullopt;
    }
    const TimestampNs t_ns = static_cast<TimestampNs>(f.time.tv_sec) * kNsPerSecond + f.time.tv_nsec;
    if (t_ns == last_t_ns_) return std::nullopt;  // the same TPV reported again
    last_t_ns_ = t_ns;
    GpsFix fix;
    fix.t_g_ns = t_ns;
    fix.lat_deg = f.latitude;
    fix.lon_deg = f.longitude;
    fix.alt_m = std::nan("");
    if (f.mode >= MODE_3D && std::isfinite(f.altMSL)) {
      fix.alt_m = f.altMSL;
      fix.alt_ref = AltitudeReference::kMeanSeaLevel;
    } else if (f.mode >= MODE_3D && std::isfinite(f.altHAE)) {
      fix.alt_m = f.altHAE;
      fix.alt_ref = AltitudeReference::kEllipsoid;
    }
    if (std::isfinite(f.epx) && std::isfinite(f.epy)) {
      fix.hacc_m = std::sqrt((f.epx * f.epx + f.epy * f.epy) / 2.0);
    }
    if (std::isfinite(f.epv)) fix.vacc_m = f.epv;
    fix.source_line = stats_.packets;
    return fix;
  }

  TelemetryUrl url_;
  gps_data_t data_{};
  bool open_ = false;
  TimestampNs last_t_ns_ = -1;
  TelemetryDecoderStats stats_;
};

}  // namespace

std::unique_ptr<TelemetryReader> MakeGpsdReader(const TelemetryUrl& url) {
  return std::make_unique<GpsdReader>(url);
}

}  // namespace orthofuse::telemetry_internal
