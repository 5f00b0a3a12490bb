#pragma once

#include <chrono>

#include "core/base/time.h"

namespace orthofuse {

// When data (a video frame, a telemetry packet) reached this computer, on both of its
// clocks. Live sources stamp what they hand on with this; see docs/live.md for what the
// arrival clock means for t_vg.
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

}  // namespace orthofuse
