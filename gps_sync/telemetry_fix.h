#pragma once

#include "core/base/time.h"
#include "core/sources/arrival_stamp.h"
#include "gps_sync/gps_fix.h"

namespace orthofuse {

// One live fix: the fix on its own (GPS) clock, t_g, and the arrival of the bytes that
// completed it (the NMEA GGA line, the MAVLink packet). The arrival lags t_g by the
// receiver's and the link's latency; see docs/live.md for what that means for t_vg.
struct TelemetryFix {
  GpsFix fix;
  ArrivalStamp arrival;
};

}  // namespace orthofuse
