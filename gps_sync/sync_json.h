#pragma once

#include <string>

#include "gps_sync/time_sync.h"

namespace orthofuse {

// sync.json of the session folder: the published georeference (t_vg, its 1-sigma or null
// when not observable, observability, per-map Sim3 enu_from_local as scale, rotation
// quaternion (w, x, y, z) and yaw/pitch/roll in degrees (intrinsic Z-Y'-X'' of the rotation
// ENU <- local: R = Rz(yaw) Ry(pitch) Rx(roll)), translation in ENU metres), residual RMS,
// fixes used and rejected, heights used, the ENU origin, and the history of every
// estimate. Written by nlohmann-json (strings escaped, non-finite numbers null). Pure
// function; thread-safe for a TimeSync not being modified.
std::string SyncJson(const TimeSync& sync);

}  // namespace orthofuse
