#pragma once

#include <optional>
#include <string>

#include "core/sources/video_container.h"  // ParseIsoDateTime
#include "gps_sync/gps_fix.h"
#include "gps_sync/gps_reader_options.h"

namespace orthofuse {

// GPS telemetry stored inside a video file, read through libavformat:
//   - GoPro: a data track whose codec tag is `gpmd` (GPMF, gpmf_reader.h);
//   - DJI (and anything else): a subtitle track (mov_text, subrip, text, ass, webvtt) that
//     carries the telemetry text DJI otherwise writes to a .SRT file (srt_reader.h).
// Every fix gets t_v_ns from its packet's presentation time, on the same clock as the
// video's frames (VideoSource: PTS relative to the video stream's start time).

// Which telemetry a video holds.
enum class VideoTelemetryKind { kNone, kGpmf, kSubtitle };

// What a container says about itself, without reading its packets.
struct VideoTelemetryProbe {
  VideoTelemetryKind kind = VideoTelemetryKind::kNone;  // a gpmd track wins over subtitles
  int stream_index = -1;   // the telemetry stream; -1 with kNone
  std::string codec;       // "gpmd", or the subtitle codec's name ("mov_text", "subrip")
  // The container's "creation_time" tag (ISO 8601), ns since the Unix epoch when present
  // and readable. Cameras write their own clock: GoPro and DJI write local time marked as
  // UTC ("Z"), so treat it as a prior for the coarse time sync, good to the time zone.
  std::optional<TimestampNs> creation_time_ns;
  std::string creation_time_text;  // the tag as written; empty when absent
};

// The telemetry of a video: its fixes and what the container said.
struct VideoTelemetry {
  GpsLog log;                 // format "gpmf" or "srt-track"
  VideoTelemetryProbe probe;
};

// Looks at the streams of `path` (header only, a few ms). Never throws: a file libavformat
// cannot open gives kind kNone. Thread-safe.
VideoTelemetryProbe ProbeVideoTelemetry(const std::string& path);

// Reads the telemetry track of `path` into fixes (GpmfPayloads → ReadGpmfPayloads, subtitle
// packets decoded by libavcodec → ReadSrtCues). A packet that cannot be decoded is skipped
// and reported. Throws InputError naming the file when it cannot be opened, has no
// telemetry track, or the track gives no fix. Thread-safe.
//
//   VideoTelemetry t = ReadVideoTelemetry("DJI_0001.MP4", GpsReaderOptions());
//   if (t.probe.creation_time_ns) ...
VideoTelemetry ReadVideoTelemetry(const std::string& path, const GpsReaderOptions& options);

// The plain text of a subtitle in libavcodec's ASS form ("0,0,Default,,0,0,0,,text"):
// after the 8 leading fields, "\N" as a line break, "{...}" override tags removed.
std::string AssDialogueToText(const std::string& ass);

}  // namespace orthofuse
