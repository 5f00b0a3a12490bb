#pragma once

// The links behind OpenTelemetrySource (internal to gps_sync; not a public API).

#include <memory>
#include <string>

#include "gps_sync/telemetry_source.h"

namespace orthofuse::telemetry_internal {

// UDP: binds url.host:url.port now (throws InputError naming `text` when it cannot).
std::unique_ptr<TelemetryReader> MakeUdpReader(const std::string& text, const TelemetryUrl& url,
                                               const TelemetryDecoderOptions& decoder);
// TCP client: connects from the reader thread, within connect_timeout_ms.
std::unique_ptr<TelemetryReader> MakeTcpReader(const TelemetryUrl& url,
                                               const TelemetryDecoderOptions& decoder,
                                               int connect_timeout_ms);
// Serial port: opens url.path now at `baud`, raw 8N1 (throws InputError naming `text`).
std::unique_ptr<TelemetryReader> MakeSerialReader(const std::string& text,
                                                  const TelemetryUrl& url,
                                                  const TelemetryDecoderOptions& decoder,
                                                  int baud);
// gpsd through libgps: connects from the reader thread.
std::unique_ptr<TelemetryReader> MakeGpsdReader(const TelemetryUrl& url);

// True when `baud` is a rate termios can set (50 .. 4000000, the B* constants).
bool IsSerialBaud(int baud);

}  // namespace orthofuse::telemetry_internal
