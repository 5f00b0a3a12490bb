#pragma once

// The map viewer of a session (internal to app/report, called by WriteReport): SESSION/index.html,
// a Leaflet map (assets/leaflet/, copied by the report) with the session's layers as overlays:
// the mosaic as XYZ tiles (xyz/{z}/{x}/{y}.png from `orthofuse export --xyz-...`, or rendered on
// demand by `orthofuse serve`; opened from file:// without xyz/, the overview picture instead),
// the camera track, keyframe positions, GPS fixes (used / rejected) and keyframe footprints,
// and a metric scale bar. The layers go into SESSION/report/layers.js (browsers refuse fetch()
// of file:// GeoJSON). Served over http, the page polls `tiles-version` (orthofuse serve) every
// 2 s and reloads the tiles when the mosaic changed (live). For headless checks the page sets
// data-ready, data-tiles-loaded and data-tile-errors on <body>. Thread-safety: none.

#include <string>

#include "app/report/session_data.h"
#include "blender/session_products.h"

namespace orthofuse {

// Writes index.html and report/layers.js into s.dir; returns the path of index.html. `overview`
// (when has_overview) is report/overview.png's extent. Throws InputError when a file cannot
// be written.
std::string WriteViewer(const SessionData& s, const OverviewPng& overview, bool has_overview);

}  // namespace orthofuse
