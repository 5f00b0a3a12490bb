#pragma once

#include <chrono>

#include "core/time.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// When bytes reached this computer, on both of its clocks.
struct ArrivalStamp {
  TimestampNs steady_ns = 0;  // std::chrono::steady_clock, ns (monotonic; for ages and rates)
  TimestampNs system_ns = 0;  // std::chrono::system_clock, ns since the Unix epoch (wall time)

  // Both clocks read now.
  static ArrivalStamp Now() {
    using namespace std::chrono;
    return {duration_cast<nanoseconds>(steady_clock::now().time_since_epoch()).count(),
            duration_cast<nanoseconds>(system_clock::now().time_since_epoch()).count()};
  }
};

// One live fix: the fix on its own (GPS) clock, t_g, and the arrival of the bytes that
// completed it (the NMEA GGA line, the MAVLink packet). The arrival lags t_g by the
// receiver's and the link's latency; see docs/live.md for what that means for t_vg.
struct TelemetryFix {
  GpsFix fix;
  ArrivalStamp arrival;
};

}  // namespace orthofuse
