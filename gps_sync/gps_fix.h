#pragma once

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

#include "core/base/input_error.h"
#include "core/base/time.h"

namespace orthofuse {

// What a fix's altitude is measured from. Readers say what the format states; they never
// guess a geoid model. kRelative is height above the take-off point (DJI's "rel_alt").
enum class AltitudeReference { kEllipsoid, kMeanSeaLevel, kRelative, kUnknown };

const char* ToString(AltitudeReference ref);

// One position fix on the GPS clock (t_g). Every GPS reader produces these.
struct GpsFix {
  TimestampNs t_g_ns = 0;    // GPS clock, ns since the Unix epoch where the log has dates
  double lat_deg = 0.0;      // WGS84 latitude, degrees, north positive
  double lon_deg = 0.0;      // WGS84 longitude, degrees, east positive
  // Altitude, metres, above `alt_ref`. NaN (with alt_ref kUnknown) when the log gives no
  // height at all (some DJI SRT formats have only latitude and longitude): test with
  // std::isfinite before using it.
  double alt_m = 0.0;
  AltitudeReference alt_ref = AltitudeReference::kUnknown;
  std::optional<double> hacc_m;     // horizontal 1-sigma accuracy, metres, when reported
  std::optional<double> vacc_m;     // vertical 1-sigma accuracy, metres, when reported
  std::optional<double> rel_alt_m;  // height above take-off, metres (DJI), when reported
  // Attitude when the log has it (DJI SRT / XMP): yaw, pitch, roll in degrees, DJI's
  // convention (yaw clockwise from north, pitch up positive, roll right positive).
  std::optional<Eigen::Vector3d> gimbal_ypr_deg;
  std::optional<Eigen::Vector3d> flight_ypr_deg;
  // The same instant on the video clock when the log carries one (DJI SRT: the subtitle's
  // start time, ns since the start of the video), so that a later stage can seed or check
  // t_vg; nullopt for logs that are not tied to a video.
  std::optional<TimestampNs> t_v_ns;
  int64_t source_line = 0;   // line (or record number) of the fix in its file, for messages
  std::string source_name;   // for per-image fixes: the image's file name; empty otherwise
};

// The fixes of one GPS log in time order, and what the reader skipped and why.
struct GpsLog {
  std::string format;           // "csv", "nmea", "srt", "gpx", "exif"
  std::vector<GpsFix> fixes;    // sorted by t_g_ns, duplicates of the same time removed
  InputReport report;           // records used / skipped, with file and line of each

  // Duration covered by the fixes, seconds (0 with fewer than two fixes).
  double DurationSeconds() const;
  // Median fix rate, Hz, from the median spacing of consecutive fixes (0 if unknown).
  double MedianRateHz() const;
};

// Sorts fixes by time and removes exact duplicates in time (keeping the first), counting
// each removal as a skipped record in `report`, and sets report->records_used to the number
// of fixes kept. Every reader calls this last.
void SortAndDeduplicate(std::vector<GpsFix>* fixes, InputReport* report);

}  // namespace orthofuse
