#pragma once

#include <string>
#include <vector>

#include "gps_sync/gps_fix.h"
#include "gps_sync/gps_reader_options.h"

namespace orthofuse {

// Reads the telemetry subtitles (.SRT) DJI drones write beside their videos. Each subtitle
// block gives at most one fix. Every DJI layout seen in the wild is recognised by its keys,
// not by model name:
//   - Phantom 3/4, Mavic Pro (old):   "HOME(lon,lat) 2017.8.5 14:11:51" +
//                                      "GPS(lon,lat,n) BAROMETER:1.9" or "... Hb:1.9 Hs:1.9"
//   - Mavic Mini, Phantom 4 Pro / RTK: "F/2.8, SS 30.15, ..., GPS (lon, lat, n), D 221.2m,
//                                      H 200.7m, ..., F.PRY (p°, r°, y°), G.PRY (p°, r°, y°)"
//   - Mavic 2 / Air and newer:         "2020-04-02 15:19:58,720,764" + "[latitude : 31.45]
//                                      [longtitude : 74.39] [altitude: 213.98]" (DJI's
//                                      spelling; "longitude" also accepted), or
//                                      "[rel_alt: 1.3 abs_alt: 132.8]", "[gb_yaw: ..]" etc.
// The third value of GPS(lon,lat,n) is the satellite count, not a height (it stays at
// 13-18 while BAROMETER climbs from 2 m to 119 m, and lat/lon are N/A when it is 3-8), so
// it is ignored. Heights: "altitude"/"abs_alt" are absolute (DJI documents them as above
// mean sea level: alt_ref kMeanSeaLevel); BAROMETER, Hb, H and rel_alt are above the
// take-off point (rel_alt_m, kRelative). options.dji_altitude picks which one is alt_m;
// the other is used when the preferred one is absent; alt_m is NaN when neither exists.
// F.PRY/G.PRY (pitch, roll, yaw) fill flight_ypr_deg/gimbal_ypr_deg.
//
// Time: t_v_ns is the subtitle start time (video clock) when the block has one. t_g_ns is,
// with options.srt_clock kDateTime, the block's date-time line: DJI writes the local
// wall-clock time without a zone; it is read as if UTC and then options.local_utc_offset_min
// is subtracted. Files without any date-time (Mavic Mini, P4 RTK) fall back to the subtitle
// start time, with a warning in the report. Date-times have whole-second resolution in the
// old layouts, so two blocks may share one: the later is dropped as a duplicate.
//
// Bad input: blocks without coordinates (truncated files, no GPS in the format), with
// "N/A" or 0,0 coordinates (no GPS lock), out-of-range values or without the clock asked
// for are skipped and reported with their first line. Throws InputError when the file
// cannot be opened, is empty, has no subtitle block, or gives no fix. Thread-safe.
GpsLog ReadSrtLog(const std::string& path, const GpsReaderOptions& options);

// The same parser on SRT text in memory; `name` stands for the file in messages.
GpsLog ReadSrtText(const std::string& text, const std::string& name,
                   const GpsReaderOptions& options);

// One subtitle of a subtitle track inside a video (DJI writes the same telemetry text as a
// mov_text track): its text without timing lines, and its start on the video clock.
struct SrtCue {
  TimestampNs t_v_ns = 0;  // the subtitle packet's PTS, ns on the video clock
  std::string text;        // the subtitle text, lines separated by "\n"
  int64_t record = 0;      // 1-based number of the subtitle in the track, for messages
  std::string error;       // non-empty: the packet could not be decoded, and why
};

// Each cue parsed as one SRT block whose subtitle start is the cue's t_v_ns (so the clock
// choice and every layout work as for a .SRT file); GpsLog::format is "srt-track". Cues
// that give no fix are skipped and reported as "name:<record>: subtitle <record> at <t> s:
// <why>" (a dropped duplicate time: "name:<record>: duplicate timestamp <t> (same time as
// subtitle <k>), dropped"). Throws InputError when there is no cue or no fix.
GpsLog ReadSrtCues(const std::vector<SrtCue>& cues, const std::string& name,
                   const GpsReaderOptions& options);

}  // namespace orthofuse
